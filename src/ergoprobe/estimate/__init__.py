"""Shape estimators: the fast SVM + Platt estimate, the paper-faithful reference, the GP
estimate with its uncertainty target, and the target density built from them."""

from ergoprobe.estimate.base import Estimator, contact_level, estimate_mask, normalize_density, shape_mask
from ergoprobe.estimate.gp import GPConfig, GPShape
from ergoprobe.estimate.svm import CellStore, FastSVM
from ergoprobe.estimate.svm_paper import PaperSVM

__all__ = [
    "CellStore",
    "Estimator",
    "FastSVM",
    "GPConfig",
    "GPShape",
    "PaperSVM",
    "contact_level",
    "estimate_mask",
    "make_estimator",
    "normalize_density",
    "shape_mask",
]


def make_estimator(name: str, bounds, **kwargs) -> Estimator:
    """Build an estimator by its command-line name (``svm``, ``svm-paper``, ``gp``)."""
    from ergoprobe.errors import ConfigError

    if name == "svm":
        return FastSVM(bounds=bounds, **kwargs)
    if name == "gp":
        return GPShape(bounds=bounds, **kwargs)
    if name == "svm-paper":
        return PaperSVM(**kwargs)
    raise ConfigError(f"unknown estimator {name!r}; allowed: svm, svm-paper, gp")
