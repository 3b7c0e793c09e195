"""Estimation and exploration metrics: the paper's Gamma and area error, plus IoU,
boundary distances, detection times, coverage and time outside the workspace.

All shape metrics compare boolean masks on one evaluation grid. Depends on numpy, scipy.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import binary_erosion, distance_transform_edt

from ergoprobe._types import Array, Points
from ergoprobe.grid import Grid


def gamma(est: np.ndarray, true: np.ndarray, grid: Grid) -> float:
    """``Gamma = int_X (1_est(x) - 1_true(x))^2 dx`` (paper Fig. 1), the symmetric-difference volume."""
    return float(np.count_nonzero(est != true)) * grid.cell_volume


def area_error(est: np.ndarray, true: np.ndarray) -> float:
    """``|A_est - A_true| / A_true`` (paper, Baxter table; after Matsubara & Shibata 2016)."""
    a_true = np.count_nonzero(true)
    return float(abs(np.count_nonzero(est) - a_true) / a_true) if a_true else float("nan")


def iou(est: np.ndarray, true: np.ndarray) -> float:
    """Intersection over union of two masks (1.0 when both are empty)."""
    union = np.count_nonzero(est | true)
    return float(np.count_nonzero(est & true) / union) if union else 1.0


def _boundary(mask: np.ndarray) -> np.ndarray:
    return mask & ~binary_erosion(mask, border_value=0)


def boundary_distances(est: np.ndarray, true: np.ndarray, grid: Grid) -> tuple[float, float]:
    """Symmetric mean boundary distance and Hausdorff distance between two masks.

    Returns
    -------
    mean, hausdorff : float
        In workspace units; ``inf`` when one mask is empty and the other is not.
    """
    be, bt = _boundary(est), _boundary(true)
    if not be.any() and not bt.any():
        return 0.0, 0.0
    if not be.any() or not bt.any():
        return float("inf"), float("inf")
    # distance from every cell to the nearest boundary cell of the other mask
    dt_true = distance_transform_edt(~bt, sampling=grid.spacing)
    dt_est = distance_transform_edt(~be, sampling=grid.spacing)
    d_et = dt_true[be]
    d_te = dt_est[bt]
    mean = 0.5 * (float(d_et.mean()) + float(d_te.mean()))
    return mean, float(max(d_et.max(), d_te.max()))


def shape_metrics(est: np.ndarray, true: np.ndarray, grid: Grid) -> dict[str, float]:
    """Gamma, area error, IoU and boundary distances of one estimate."""
    mean_d, haus = boundary_distances(est, true, grid)
    return {
        "iou": iou(est, true),
        "area_error": area_error(est, true),
        "gamma": gamma(est, true, grid),
        "hausdorff": haus,
        "mean_boundary_distance": mean_d,
    }


def per_object_metrics(est: np.ndarray, sdf_each: Array, grid: Grid) -> list[dict[str, float]]:
    """Shape metrics per object, each in the region of the workspace nearest to it.

    Parameters
    ----------
    est
        ``grid.shape`` estimated mask.
    sdf_each
        ``(n_objects, grid.size)`` per-object boundary functions at the grid points.
    """
    owner = np.argmin(sdf_each, axis=0).reshape(grid.shape)
    out = []
    for j in range(sdf_each.shape[0]):
        region = owner == j
        true_j = (sdf_each[j] <= 0).reshape(grid.shape)
        out.append(shape_metrics(est & region, true_j, grid))
    return out


def coverage(positions: Points, bounds: Array, cells: int = 50) -> float:
    """Fraction of the cells of a ``cells``-per-axis grid that the trajectory visited."""
    g = Grid.regular(bounds, cells)
    seen = np.zeros(g.size, dtype=bool)
    for j in range(0, len(positions), 65536):  # an hour's positions without their temporaries whole
        seen[g.cell_index(positions[j : j + 65536])] = True
    return float(np.count_nonzero(seen) / g.size)


def fraction_outside(positions: Points, bounds: Array, tol: float = 1e-12) -> float:
    """Fraction of samples outside the workspace box."""
    out = np.any(positions < bounds[:, 0] - tol, axis=1) | np.any(positions > bounds[:, 1] + tol, axis=1)
    return float(np.mean(out)) if len(out) else 0.0
