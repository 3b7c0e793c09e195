"""What the reported estimate keeps and fills where the readings say nothing.

A kernel estimator trained on noisy readings puts positive mass about a kernel width
around each contact. Where the probe has not been (a pocket between an object and the
path's next loop) nothing free cancels it, and the posterior's level set grows a detached
blob beside the object, holding a few of that object's own contacts, scattered outward by
the position error. A real second object is touched on its own surface, farther than the
kernel's reach from any other piece. :func:`without_unsupported_pieces` keeps the pieces
that hold such a contact.

Inside an object nothing is ever sampled: far from every contact the posterior falls, and
where a side was never touched the low interior can open to the outside as a narrow
channel into the solid. :func:`closed_where_unvisited` fills the channels and notches
narrower than a disk that no free reading came near. Depends on numpy, scipy,
:mod:`ergoprobe.grid` and :mod:`ergoprobe.estimate.base`.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import binary_closing, distance_transform_edt, label
from scipy.spatial import cKDTree

from ergoprobe._types import Array, Points
from ergoprobe.estimate.base import bounding_box
from ergoprobe.grid import Grid


def without_unsupported_pieces(mask: np.ndarray, grid: Grid, points: Points, reach: float) -> np.ndarray:
    """``mask`` without its connected pieces that hold no surface contact of their own.

    Each contact belongs to the piece whose nearest cell is nearest to it. A piece is
    supported by a contact of its own that lies farther than ``reach`` from every other
    kept piece; the pieces are judged from the smallest up, so that of two blobs beside an
    object the second is judged without the first. The largest piece is always kept.

    Parameters
    ----------
    mask
        ``grid.shape`` bool estimated solid.
    grid
        Its grid.
    points
        ``(m, n)`` surface contacts (readings taken while the motion was blocked).
    reach
        Workspace units: how far from a piece its own contacts may lie and still be
        explained by it (the estimator's kernel width).

    Returns
    -------
    numpy.ndarray
        ``grid.shape`` bool: ``mask`` with whole pieces removed, never a cell added.
    """
    parts, count = label(mask)
    if count <= 1:
        return mask
    flat = parts.reshape(-1)
    cells, owner_of_cell = grid.points[flat > 0], flat[flat > 0]
    X = np.asarray(points, dtype=float).reshape(-1, grid.n)
    dist = _piece_distances(cells, owner_of_cell, count, X)  # (count, m)
    owner = np.argmin(dist, axis=0) if len(X) else np.zeros(0, dtype=int)
    sizes = np.bincount(owner_of_cell, minlength=count + 1)[1:]
    kept = np.ones(count, dtype=bool)
    for i in np.argsort(sizes, kind="stable")[:-1]:  # the largest stays
        others = np.delete(np.where(kept[:, None], dist, np.inf), i, axis=0)
        own = owner == i
        kept[i] = bool((others[:, own].min(axis=0) > reach).any()) if own.any() else False
    return np.concatenate([[False], kept])[parts]


def _piece_distances(cells: Points, owner: np.ndarray, count: int, X: Points) -> np.ndarray:
    """``(count, m)`` distance from each of the ``m`` contacts ``X`` to the nearest cell centre
    of each piece ``1..count`` (``cells`` ``(k, n)``, their pieces ``owner`` ``(k,)``)."""
    out = np.empty((count, len(X)))
    for j in range(count):
        out[j] = cKDTree(cells[owner == j + 1]).query(X)[0] if len(X) else 0.0
    return out


def closed_where_unvisited(
    mask: np.ndarray, grid: Grid, free_counts: Array, radius: float, clearance: float
) -> np.ndarray:
    """``mask`` closed by a disk (ball) of ``radius`` wherever no free reading lies within
    ``clearance``.

    The closing fills the channels and notches of the estimated free space narrower than
    ``2 radius``; a cell the probe came near (a free reading within ``clearance``) keeps its
    label, so a gap the probe did enter stays open.

    Parameters
    ----------
    mask
        ``grid.shape`` bool estimated solid.
    grid
        Its grid (equal spacing along the axes).
    free_counts
        ``(grid.size,)`` or ``grid.shape`` free readings per cell.
    radius
        Of the closing's disk, workspace units.
    clearance
        Workspace units: a cell within this distance of a cell holding a free reading is
        never filled.

    Returns
    -------
    numpy.ndarray
        ``grid.shape`` bool: ``mask`` with cells added, never one removed.
    """
    h = float(grid.spacing.min())
    k = int(np.ceil(radius / h))
    # the closing changes cells within k of the solid only, and a free reading within the
    # clearance of those lies within k + clearance: work on the solid's box grown by that
    box = bounding_box(mask, k + int(np.ceil(clearance / h)) + 1)
    if box is None:
        return mask
    offsets = np.indices((2 * k + 1,) * grid.n).reshape(grid.n, -1).T - k
    disk = (np.sum((offsets * h) ** 2, axis=1) <= radius**2 + 1e-12).reshape((2 * k + 1,) * grid.n)
    pad = 2 * k + 1  # the closing treats the grid's outside as free
    added = binary_closing(np.pad(mask[box], pad), disk)[(slice(pad, -pad),) * grid.n] & ~mask[box]
    if not added.any():  # most estimates: no channel, no notch, nothing to ask the readings
        return mask
    free = (np.asarray(free_counts).reshape(grid.shape) > 0)[box]
    far = distance_transform_edt(~free, sampling=grid.spacing) > clearance if free.any() else True
    out = mask.copy()
    out[box] |= added & far
    return out
