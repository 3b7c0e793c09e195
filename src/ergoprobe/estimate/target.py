"""From a shape estimate to the target density ``Phi`` that eSAC spreads its time over.

The paper's target is the posterior ``P(y=1|x)`` normalised over the workspace (section
IV-B). A probe cannot enter a solid, so mass deep inside the estimated solid can never be
visited: the ergodic drive then pushes into the surface at one spot for ever. The default
target keeps the posterior on the reachable side and in a band of width ``band`` inside the
estimated surface, decaying like ``exp(-(d / band)^2)`` with the depth ``d``; ``band=None``
gives the paper's target unchanged. The posterior is further divided by ``1 + rho / novelty``,
with ``rho`` the kernel-weighted count of contact samples near each point: surface already
touched many times (a probe bouncing in a concave corner touches it over and over) yields its
share of the target to estimated surface not touched yet, such as a convex tip. An optional
uniform share keeps some coverage of unexplored space. Depends on numpy and scipy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt

from ergoprobe._types import GridValues
from ergoprobe.estimate.base import bounding_box, normalize_density
from ergoprobe.grid import Grid


@dataclass(frozen=True)
class TargetConfig:
    """How the posterior becomes the target density.

    Attributes
    ----------
    band
        Depth scale inside the estimated solid over which the posterior is kept (workspace
        units); ``None`` for the paper's unmasked posterior.
    uniform
        Share of uniform density mixed in, in ``[0, 1)``: coverage of space not explored yet,
        where objects not found yet may be.
    uniform_3d
        The share in 3D; ``None`` for ``uniform``. Smaller, because a solid fills a smaller
        part of a volume than of a plane: the uniform share spread over the unit cube kept
        the probe away from the surface it was estimating (docs/3d.md).
    score
        ``"posterior"``: ``P(y=1|x)`` (the paper); ``"uncertainty"``: ``4 P (1 - P)``, the
        variance of the binary measurement, highest on the estimated boundary;
        ``"mix"``: their mean.
    novelty
        Contact count that halves the target: the score is divided by ``1 + rho / novelty``
        with ``rho(x) = sum_k exp(-|x - x_k|^2 / sigma^2)`` over the contact samples ``x_k``
        the estimator received and the SVM kernel width ``sigma`` (``svm.sigma``, in 3D
        ``svm.sigma_3d``; :class:`ContactDensity`); ``None`` for the paper's target.
    """

    band: float | None = 0.05
    uniform: float = 0.15
    uniform_3d: float | None = 0.1
    score: str = "posterior"
    novelty: float | None = 10.0

    def __post_init__(self) -> None:
        from ergoprobe.validate import check_instance

        check_instance(self, "target.")  # types, finite numbers of bounded size
        from ergoprobe.errors import ConfigError

        if self.band is not None and not (isinstance(self.band, int | float) and self.band > 0):
            raise ConfigError(f"must be a positive number or null, got {self.band!r}", key="target.band")
        for key in ("uniform", "uniform_3d"):
            v = getattr(self, key)
            if v is None and key == "uniform_3d":
                continue
            if not (isinstance(v, int | float) and 0.0 <= v < 1.0):
                null = " or null" if key == "uniform_3d" else ""
                raise ConfigError(f"must be in [0, 1){null}, got {v!r}", key=f"target.{key}")
        if self.novelty is not None and (
            isinstance(self.novelty, bool) or not (isinstance(self.novelty, int | float) and self.novelty > 0)
        ):
            raise ConfigError(f"must be a positive number or null, got {self.novelty!r}", key="target.novelty")
        if self.score not in SCORES:
            raise ConfigError(f"must be one of {', '.join(SCORES)}, got {self.score!r}", key="target.score")

    def uniform_for(self, dim: int) -> float:
        """The uniform share of a ``dim``-dimensional workspace."""
        return self.uniform if dim != 3 or self.uniform_3d is None else self.uniform_3d


SCORES = ("posterior", "uncertainty", "mix")


class ContactDensity:
    """``rho(x) = sum_k exp(-|x - x_k|^2 / width^2)`` over the contact samples ``x_k``, on a grid.

    The Gaussian is separable, so a batch of ``m`` samples adds ``sum_k prod_i g_i(k)`` with
    one ``(m, N_i)`` factor per axis: one small matrix product per update, exact at the
    samples' own positions, whatever the number of samples already counted.

    Parameters
    ----------
    grid
        The grid whose cell centres ``rho`` is evaluated at.
    width
        Kernel width in workspace units.
    """

    def __init__(self, grid: Grid, width: float):
        if not (np.isfinite(width) and width > 0):
            raise ValueError(f"width must be a positive number, got {width!r}")
        self.grid = grid
        self.width = float(width)
        self.rho = np.zeros(grid.shape)

    def add(self, X: np.ndarray) -> None:
        """Count the samples ``X`` ``(m, n)``."""
        X = np.asarray(X, dtype=float).reshape(-1, self.grid.n)
        if X.shape[0] == 0:
            return
        g = [np.exp(-(((ax[None, :] - X[:, i : i + 1]) / self.width) ** 2)) for i, ax in enumerate(self.grid.axes)]
        if self.grid.n == 2:
            self.rho += g[0].T @ g[1]
        else:
            self.rho += np.einsum("mi,mj,mk->ijk", *g, optimize=True)


def posterior_target(
    P: GridValues,
    solid: np.ndarray | None,
    grid: Grid,
    config: TargetConfig,
    contacts: GridValues | None = None,
) -> GridValues:
    """Target density on ``grid`` from a posterior and the estimated solid.

    Parameters
    ----------
    P
        ``grid.shape`` posterior (or any non-negative score).
    solid
        ``grid.shape`` boolean estimated solid, or ``None``.
    grid
        The target grid.
    config
        Masking and mixing.
    contacts
        ``grid.shape`` kernel-weighted contact count ``rho`` (:class:`ContactDensity`) for
        ``config.novelty``; ignored when ``None``.

    Returns
    -------
    numpy.ndarray
        ``grid.shape`` density integrating to 1.
    """
    P = np.clip(P, 0.0, 1.0)
    if config.score == "posterior":
        score = P
    elif config.score == "uncertainty":
        score = 4.0 * P * (1.0 - P)
    else:
        score = 0.5 * (P + 4.0 * P * (1.0 - P))
    # score is a fresh array from here on (the clip's copy or a product): updated in place
    if config.novelty is not None and contacts is not None:
        damp = np.divide(contacts, config.novelty)
        damp += 1.0
        score /= damp  # score / (1 + rho / novelty)
    if config.band is not None and solid is not None and solid.any():
        # depth inside the solid; the free ring of the grown box around it holds the nearest
        # free cell of every solid cell, so the transform on the box is exact, and outside
        # the box the depth is 0 and the factor 1
        box = bounding_box(solid)
        depth = distance_transform_edt(solid[box], sampling=grid.spacing)
        score[box] *= np.exp(-((depth / config.band) ** 2))
    Phi = normalize_density(score, grid)
    uniform = config.uniform_for(len(grid.shape))
    if uniform > 0:
        Phi = (1.0 - uniform) * Phi + uniform / (grid.size * grid.cell_volume)
    return Phi
