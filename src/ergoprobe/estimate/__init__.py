"""Shape estimators: the fast SVM + Platt estimate, the paper-faithful reference, the GP
estimate with its uncertainty target, and the target density built from them. Each is
registered by name (:data:`ergoprobe.registry.ESTIMATORS`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ergoprobe._types import Array
from ergoprobe.errors import ConfigError
from ergoprobe.estimate.base import Estimator, contact_level, estimate_mask, normalize_density, shape_mask
from ergoprobe.estimate.gp import GPConfig, GPShape
from ergoprobe.estimate.svm import CellStore, FastSVM
from ergoprobe.estimate.svm_paper import PaperSVM
from ergoprobe.registry import register_estimator

__all__ = [
    "CellStore",
    "Estimator",
    "EstimatorConfig",
    "FastSVM",
    "GPConfig",
    "GPShape",
    "PaperSVM",
    "contact_level",
    "estimate_mask",
    "normalize_density",
    "shape_mask",
]

if TYPE_CHECKING:
    from ergoprobe.config import RunConfig


@dataclass(frozen=True)
class EstimatorConfig:
    """Shape-estimator parameters.

    Attributes
    ----------
    sigma
        RBF kernel width of eq. 11 in workspace units.
    C
        SVM box constraint.
    cell
        Training-grid cell side of the fast estimator (workspace units).
    weight
        How the fast estimator weighs a cell's samples: ``count``, ``balanced``, ``sqrt`` or ``one``
        (see :class:`ergoprobe.estimate.svm.FastSVM`).
    sigma_3d, cell_3d
        The same in 3D scenes (``None``: as in 2D). 3D gets fewer samples per unit of
        surface in the same time, so a wider kernel spreads each contact further along it.
    """

    sigma: float = 0.07
    C: float = 10.0
    cell: float = 0.0075
    weight: str = "count"
    sigma_3d: float | None = 0.12
    cell_3d: float | None = 0.02

    def __post_init__(self) -> None:
        for name in ("sigma", "C", "cell", "sigma_3d", "cell_3d"):
            v = getattr(self, name)
            if v is None and name.endswith("_3d"):
                continue
            if isinstance(v, bool) or not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
                raise ConfigError(f"must be a positive number, got {v!r}", key=f"svm.{name}")
        from ergoprobe.estimate.svm import WEIGHTS

        if self.weight not in WEIGHTS:
            raise ConfigError(f"must be one of {', '.join(WEIGHTS)}, got {self.weight!r}", key="svm.weight")

    def sigma_for(self, dim: int) -> float:
        """Kernel width in a ``dim``-dimensional scene."""
        return self.sigma_3d if dim == 3 and self.sigma_3d is not None else self.sigma

    def cell_for(self, dim: int) -> float:
        """Deduplication cell side in a ``dim``-dimensional scene."""
        return self.cell_3d if dim == 3 and self.cell_3d is not None else self.cell


@register_estimator("svm", settings=EstimatorConfig)
def make_fast_svm(bounds: Array, config: RunConfig) -> FastSVM:
    """The bounded-cost grid SVM + Platt estimate."""
    s, dim = config.settings("svm"), bounds.shape[0]
    return FastSVM(sigma=s.sigma_for(dim), C=s.C, cell=s.cell_for(dim), weight=s.weight, bounds=bounds)


@register_estimator("svm-paper", settings=EstimatorConfig, key="svm")
def make_paper_svm(bounds: Array, config: RunConfig) -> PaperSVM:
    """The paper-faithful reference: scikit-learn's SVC refitted on every sample, 5-fold Platt."""
    s = config.settings("svm")
    return PaperSVM(sigma=s.sigma_for(bounds.shape[0]), C=s.C)


@register_estimator("gp", settings=GPConfig)
def make_gp(bounds: Array, config: RunConfig) -> GPShape:
    """The GP estimate, whose target is its own uncertainty (paper Fig. gp_svm)."""
    # the target leaves out the wall strip that the controller's barrier keeps the probe from
    kw = config.settings("gp").estimator_kwargs(bounds.shape[0])
    return GPShape(bounds=bounds, margin=config.settings("esac").barrier_margin, **kw)
