"""The estimator interface and what every estimator shares.

Scikit-learn style: ``fit(X, y) -> self`` on all samples, ``partial_fit(X_new, y_new) ->
self`` on the samples since the last call (the closed loop uses it), then
``decision_function``, ``predict_proba`` and ``target`` on a grid. Until both classes are
seen there is nothing to classify and the target is uniform (the paper starts from uniform).

Parameters and fitted state follow scikit-learn's rule: the constructor stores its
parameters and nothing ever changes them; what a fit computes ends in ``_`` (``bounds_``,
``fitted_``); ``fit`` forgets every earlier fit, ``partial_fit`` builds on it.
Depends on numpy and :mod:`ergoprobe.grid`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from scipy.ndimage import distance_transform_edt, label

from ergoprobe._types import Array, GridValues, Points
from ergoprobe.grid import Grid


@runtime_checkable
class Estimator(Protocol):
    """What the closed loop needs from a shape estimator.

    Attributes
    ----------
    fitted_ : bool
        True once both classes were seen and a boundary was fitted.
    auto_level : str or float
        What the run setting ``estimate_level = "auto"`` resolves to for this estimator:
        ``"contacts"`` (the posterior level through the surface contacts,
        :func:`contact_level`), ``"surface"`` (that level set moved onto the contacts,
        :func:`through_contacts`) or a posterior level in (0, 1). A class attribute.

    ``auto_level`` and :meth:`reach` describe how the loop reports the estimate; an
    estimator may leave them out (``isinstance(obj, Estimator)`` is then False, but the
    loop and :func:`ergoprobe.testing.check_estimator` accept it): read them with
    :func:`auto_level_of` and :func:`reach_of`, which supply the defaults.
    """

    fitted_: bool
    auto_level: str | float

    def fit(self, X: Points, y: Array) -> Estimator:
        """Fit on all samples ``X`` ``(m, n)``, labels ``y`` ``(m,)`` in {0, 1}."""
        ...

    def partial_fit(self, X: Points, y: Array) -> Estimator:
        """Add new samples and refit."""
        ...

    def decision_function(self, X: Points) -> Array:
        """``(m,)`` shape estimate ``phi_hat``: positive on the contact side."""
        ...

    def predict_proba(self, X: Points) -> Array:
        """``(m,)`` ``P(y = 1 | x)``."""
        ...

    def grid_decision(self, grid: Grid) -> GridValues:
        """``phi_hat`` at the grid's cell centres, ``grid.shape``."""
        ...

    def grid_proba(self, grid: Grid) -> GridValues:
        """``P(y = 1 | x)`` at the grid's cell centres, ``grid.shape``."""
        ...

    def target(self, grid: Grid, proba: GridValues | None = None) -> GridValues:
        """Unnormalised target density on ``grid`` (the posterior for the SVM).

        ``proba`` is this estimator's ``grid_proba(grid)`` when the caller already has it,
        so that an estimator whose target is the posterior does not evaluate it twice.
        """
        ...

    def reach(self, level: float) -> float | None:
        """Radius (workspace units) around the samples to which the reported solid
        ``{P >= level}`` is restricted (:func:`within_reach`), or ``None`` for no restriction.

        Not ``None`` when this estimator's posterior far from all data reaches ``level``:
        the unexplored workspace would then be reported solid without any evidence there.
        """
        ...


#: ``auto_level`` of an estimator that does not say: the paper's ``P = 0.5``.
DEFAULT_AUTO_LEVEL = 0.5


def auto_level_of(estimator: object) -> str | float:
    """``estimator.auto_level``, or :data:`DEFAULT_AUTO_LEVEL` for an estimator without it."""
    return getattr(estimator, "auto_level", DEFAULT_AUTO_LEVEL)


def reach_of(estimator: object, level: float) -> float | None:
    """``estimator.reach(level)``, or ``None`` (no restriction) for an estimator without it."""
    reach = getattr(estimator, "reach", None)
    return None if reach is None else reach(level)


def forget_fit(estimator: object) -> None:
    """Delete what earlier fits computed: every instance attribute whose name ends in ``_``
    (fitted state) or starts with ``_`` (caches, private state). The constructor parameters,
    public names without a trailing ``_``, stay. ``fit`` calls it first and then sets the
    initial state again, so that it forgets everything from earlier fits."""
    for key in [k for k in vars(estimator) if k.startswith("_") or k.endswith("_")]:
        delattr(estimator, key)


def check_samples(X: Points, y: Array, n: int | None = None) -> tuple[Points, Array]:
    """Validate a batch of samples: finite ``(m, n)`` positions, labels in {0, 1}.

    Raises
    ------
    ValueError
        With what is wrong.
    """
    X = np.asarray(X, dtype=float)
    y = np.asarray(y)
    if X.ndim != 2:
        raise ValueError(f"X must be (m, n), got shape {X.shape}")
    if n is not None and X.shape[1] != n:
        raise ValueError(f"X must have {n} columns, got {X.shape[1]}")
    if y.shape != (X.shape[0],):
        raise ValueError(f"y must be ({X.shape[0]},), got {y.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("X contains NaN or infinite positions")
    if y.size and not np.all((y == 0) | (y == 1)):
        raise ValueError("y must hold only 0 and 1")
    return X, y.astype(np.int8)


def bounds_from_samples(X: Points, pad: float = 0.05) -> Array:
    """``(n, 2)`` box around samples ``X`` ``(m, n)``, grown by ``pad`` of its size on each side."""
    lo, hi = X.min(0), X.max(0)
    margin = np.maximum(hi - lo, 1e-3) * pad
    return np.stack([lo - margin, hi + margin], 1)


def normalize_density(values: GridValues, grid: Grid) -> GridValues:
    """``Phi = values / int values`` on the grid (a density over the workspace)."""
    v = np.clip(np.asarray(values, dtype=float), 0.0, None)
    mass = float(v.sum()) * grid.cell_volume
    if not np.isfinite(mass) or mass <= 0:
        return np.full(grid.shape, 1.0 / (grid.size * grid.cell_volume))
    return v / mass


def shape_mask(values: GridValues, level: float = 0.5, fill: bool = True) -> np.ndarray:
    """Estimated solid ``{x : values(x) >= level}`` on a grid, enclosed holes filled.

    A probe cannot reach the inside of a solid, so a free region the estimate encloses
    completely is object: filling it is exact reasoning, not smoothing. With a posterior
    and ``level=0.5`` this is the paper's ``{P(y=1|x) >= 0.5}``.
    """
    m = np.asarray(values) >= level
    if not fill:
        return m
    box = bounding_box(m)
    if box is not None:  # an enclosed hole lies inside the solid's box: fill only there
        m[box] = fill_holes(m[box])
    return m


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """``scipy.ndimage.binary_fill_holes(mask)`` (face connectivity) in one labelling pass.

    The free cells fall into face-connected components; those with no cell on the array's
    faces cannot reach the outside and are holes. The same set as the iterated dilation of
    ``binary_fill_holes`` (tested), at a fraction of its cost on a 3D solid.
    """
    lab, n = label(~mask)
    if n == 0:
        return mask.copy()
    outside = np.zeros(n + 1, dtype=bool)
    for ax in range(mask.ndim):
        outside[np.take(lab, 0, axis=ax)] = True
        outside[np.take(lab, -1, axis=ax)] = True
    outside[0] = False  # label 0: the cells of the mask
    return ~outside[lab]


def bounding_box(mask: np.ndarray, pad: int = 1) -> tuple[slice, ...] | None:
    """Slices of the smallest box holding every ``True`` of ``mask``, grown by ``pad`` cells
    (clipped to the array); ``None`` for an empty mask."""
    out = []
    for ax in range(mask.ndim):
        other = tuple(i for i in range(mask.ndim) if i != ax)
        idx = np.flatnonzero(mask.any(axis=other))
        if idx.size == 0:
            return None
        out.append(slice(max(0, int(idx[0]) - pad), min(mask.shape[ax], int(idx[-1]) + pad + 1)))
    return tuple(out)


def estimate_mask(estimator: Estimator, grid: Grid) -> np.ndarray:
    """The estimator's solid on ``grid``: ``{P(y=1|x) >= 0.5}``, holes filled; empty if unfitted."""
    if not estimator.fitted_:
        return np.zeros(grid.shape, dtype=bool)
    return shape_mask(estimator.grid_proba(grid), 0.5)


#: Range the contact-anchored level is kept in. The sliding bias only lowers the posterior
#: at the surface, so the level never rises above the paper's 0.5 (a median above it comes
#: from one spot hit over and over, which the posterior rates as deep solid); the floor
#: keeps a surface that was slid along for a long time from inflating the rest of the
#: shape, whose posterior at the surface is higher. A lower floor lets slanted edges
#: bulge, a higher one gives back part of the shrinkage the anchoring removes.
LEVEL_RANGE = (0.15, 0.5)


def contact_level(proba: GridValues, counts: Array, default: float = 0.5) -> float:
    """Posterior level whose set passes through the surface contacts.

    A contact reading taken while the probe is stopped by a surface lies on that surface,
    so the estimated boundary should pass through such points. The posterior there is not
    0.5: a probe sliding along a surface also reads "no contact" a hair outside it, many
    times for each contact, so Platt's ``P = 0.5`` lies inside the solid and the estimate
    comes out small (more so with position noise). The level is the
    count-weighted median of the posterior over the cells that hold surface contacts, kept
    in :data:`LEVEL_RANGE`. Cost: one pass over the grid, whatever the number of contacts.

    Parameters
    ----------
    proba
        ``grid.shape`` posterior ``P(y=1|x)`` at the cell centres.
    counts
        ``(grid.size,)`` or ``grid.shape`` surface-contact counts per cell (flat C order).
    default
        Level when there is no surface contact yet.

    Returns
    -------
    float
        The level, in ``LEVEL_RANGE``.
    """
    c = np.asarray(counts, dtype=float).ravel()
    hit = np.flatnonzero(c)
    if hit.size == 0:
        return float(default)
    vals = np.asarray(proba, dtype=float).ravel()[hit]
    order = np.argsort(vals, kind="stable")
    cw = np.cumsum(c[hit][order])
    med = vals[order][int(np.searchsorted(cw, 0.5 * cw[-1]))]
    return float(np.clip(med, *LEVEL_RANGE))


def within_reach(mask: np.ndarray, seen: np.ndarray, grid: Grid, radius: float) -> np.ndarray:
    """``mask`` restricted to the cells within ``radius`` of a cell holding a sample, holes
    filled again.

    Where an estimator's posterior far from all data is above the level (a probe that
    pushed against one object for a long time gathers more contact than free samples, and
    the SVM's intercept turns positive), the unexplored workspace would be estimated solid;
    there is no evidence for it. Solid enclosed by the estimate stays solid.

    Parameters
    ----------
    mask
        ``grid.shape`` estimated solid.
    seen
        ``(grid.size,)`` or ``grid.shape`` samples per cell.
    grid
        The grid of both.
    radius
        Reach of a sample, workspace units.
    """
    occupied = np.asarray(seen).reshape(grid.shape) > 0
    if not occupied.any():
        return np.zeros(grid.shape, dtype=bool)
    near = distance_transform_edt(~occupied, sampling=grid.spacing) <= radius
    return shape_mask((mask & near).astype(float), 0.5)


def smooth_sum(values: GridValues, grid: Grid, width: float) -> GridValues:
    """``s(x) = sum_c values_c exp(-|x - x_c|^2 / width^2)`` over the cells ``c``, at every cell.

    The Gaussian is separable: one ``(N_i, N_i)`` matrix product per axis, whatever the
    number of nonzero cells.

    Parameters
    ----------
    values
        ``grid.shape`` weights per cell.
    grid
        The grid.
    width
        Kernel width, workspace units.
    """
    out = np.asarray(values, dtype=float).reshape(grid.shape)
    for i, ax in enumerate(grid.axes):
        G = np.exp(-(((ax[:, None] - ax[None, :]) / width) ** 2))
        out = np.moveaxis(np.tensordot(G, out, axes=([1], [i])), 0, i)
    return out


def box_grid(grid: Grid, box: tuple[slice, ...]) -> Grid:
    """The cells ``grid[box]`` (``box``: one ``slice(start, stop)`` per axis) as a grid of their own."""
    lo = grid.bounds[:, 0] + np.array([sl.start for sl in box]) * grid.spacing
    shape = tuple(sl.stop - sl.start for sl in box)
    return Grid(np.stack([lo, lo + np.array(shape) * grid.spacing], 1), shape)


def signed_distance(solid: np.ndarray, grid: Grid) -> GridValues:
    """``grid.shape`` distance from each cell centre to the boundary of ``solid``, positive
    outside and negative inside (workspace units, to the nearest cell of the other side)."""
    if not solid.any():
        return np.full(grid.shape, np.inf)
    outside = distance_transform_edt(~solid, sampling=grid.spacing)
    inside = distance_transform_edt(solid, sampling=grid.spacing)
    return outside - inside


def through_contacts(
    solid: np.ndarray,
    counts: Array,
    grid: Grid,
    width: float,
    clip: float,
    far: float = 0.0,
    prior: float = 1.0,
) -> np.ndarray:
    """The estimated solid with its boundary moved to pass through the surface contacts.

    A contact reading taken while the probe was stopped lies on the surface, up to the
    position error, which is as often outward as inward; the kernel-weighted mean signed
    distance of the contacts ``x_k`` to the estimated boundary, ``d_k = sd(x_k)``, is then
    the boundary's offset there, whatever the posterior's shape across the surface (which
    position noise and the count of free samples near a surface bias inward). The boundary
    is moved outward by ``b(x) = (sum_k w_k(x) d_k + prior far) / (sum_k w_k(x) + prior)``,
    ``w_k(x) = exp(-|x - x_k|^2 / width^2)``: the solid is ``{sd(x) <= b(x)}``, enclosed
    holes filled. Far from every contact the move is ``far``: where only free readings
    delimit a surface, position noise puts some of them inside it, and the boundary
    recedes by a multiple of the noise (see :data:`ergoprobe.explorer.FAR_SHIFT`).

    Parameters
    ----------
    solid
        ``grid.shape`` bool estimated solid (a level set of the posterior).
    counts
        ``(grid.size,)`` or ``grid.shape`` surface-contact counts per cell.
    grid
        The grid of both.
    width
        Kernel width of the weights, workspace units.
    clip
        Each ``d_k`` is clipped to ``[-clip, clip]``: a contact far from the estimate moves
        it by at most that much.
    far
        The move far from every contact, workspace units.
    prior
        Weight of ``far``, in contacts at zero distance.

    Returns
    -------
    numpy.ndarray
        ``grid.shape`` bool.
    """
    c = np.asarray(counts, dtype=float).reshape(grid.shape)
    if not solid.any() or (far == 0.0 and not c.any()):
        return solid
    # only cells within max(clip, far) of the solid can change (|b| is at most that): work
    # on the box around the solid and the contacts grown by that much, which holds every
    # term of the sums and the nearest cell of the other side of every distance
    pad = int(np.ceil(max(clip, far) / float(grid.spacing.min()))) + 1
    box = bounding_box(solid | (c > 0), pad)
    assert box is not None
    sub = box_grid(grid, box)
    sd = signed_distance(solid[box], sub)
    d = np.clip(sd, -clip, clip)
    cb = c[box]
    b = (smooth_sum(cb * d, sub, width) + prior * far) / (smooth_sum(cb, sub, width) + prior)
    out = np.zeros(grid.shape, dtype=bool)
    out[box] = b - sd >= 0.0
    return shape_mask(out.astype(float), 0.5)


def through_tangents(
    solid: np.ndarray,
    grid: Grid,
    points: Points,
    normals: Points,
    width: float,
    prior: float,
) -> np.ndarray:
    """The estimated solid with its boundary laid on the tangent lines (planes) of the surface
    contacts, where their positions are exact.

    A contact reading taken while the probe was stopped, with the surface's outward normal
    ``n_k`` measured at it (a force direction, or the contact impulse), says more than a
    cell: near ``x_k`` the surface is the line ``(x - x_k) . n_k = 0``. The boundary is the
    zero level of the blend of those lines with the estimate's own signed distance
    ``sd(x)`` (the implicit moving least squares of oriented points, with the estimate as
    its prior):

        f(x) = (sum_k w_k(x) (x - x_k) . n_k + prior sd(x)) / (sum_k w_k(x) + prior),
        w_k(x) = exp(-|x - x_k|^2 / width^2),

    and the solid is ``{f <= 0}``, enclosed holes filled. Within about a width of the
    contacts the lines decide, at sub-cell resolution; farther away the estimate does. With
    position noise the lines are as noisy as the positions: use it on exact positions only.

    Parameters
    ----------
    solid
        ``grid.shape`` bool estimated solid.
    grid
        Its grid.
    points
        ``(m, n)`` surface contacts ``x_k``.
    normals
        ``(m, n)`` unit outward normals ``n_k`` at them.
    width
        Kernel width of the weights, workspace units.
    prior
        Weight of the estimate's own signed distance, in contacts at zero distance.

    Returns
    -------
    numpy.ndarray
        ``grid.shape`` bool.
    """
    if not solid.any() or len(points) == 0:
        return solid
    reach = 4.0 * width  # a contact's weight beyond is below exp(-16) of the prior's
    # the cells within reach of a contact: candidates in the contacts' box, then the sums
    # over every (contact, cell) pair closer than reach
    lo, hi = points.min(axis=0) - reach, points.max(axis=0) + reach
    cand = np.nonzero(np.all((grid.points >= lo) & (grid.points <= hi), axis=1))[0]
    num, den = _plane_sums(points, normals, grid.points[cand], reach, width)
    near = np.flatnonzero(den > 0.0)
    if near.size == 0:
        return solid
    idx = cand[near]
    sd = clipped_distance(solid, grid, idx, reach)
    f = (num[near] + prior * sd) / (den[near] + prior)
    out = solid.reshape(-1).copy()
    out[idx] = f <= 0.0
    return _overlapping(shape_mask(out.reshape(grid.shape).astype(float), 0.5), solid)


#: Contacts per block of :func:`_plane_sums`: a block's (contact, cell) pairs, about 800 a
#: contact on the 200 x 200 evaluation grid, and their temporaries then take some 25 MB,
#: whatever the run's length.
PAIR_BLOCK = 512


def _plane_sums(points: Points, normals: Points, cells: Points, reach: float, width: float) -> tuple[Array, Array]:
    """``sum_k w_k(x) (x - x_k) . n_k`` and ``sum_k w_k(x)`` ``(len(cells),)`` at the cell centres
    ``cells`` ``(c, n)`` over the contacts ``points`` ``(m, n)`` closer than ``reach``.

    The (contact, cell) pairs are found in C and summed a block of :data:`PAIR_BLOCK` contacts
    at a time: all of them at once would take memory in proportion to the run's contacts (an
    hour of the square: about 23,000 contacts, 18 million pairs, half a gigabyte).
    """
    from scipy.spatial import cKDTree

    num, den = np.zeros(len(cells)), np.zeros(len(cells))
    tree = cKDTree(cells)
    for start in range(0, len(points), PAIR_BLOCK):
        X, N = points[start : start + PAIR_BLOCK], normals[start : start + PAIR_BLOCK]
        pairs = cKDTree(X).sparse_distance_matrix(tree, reach, output_type="ndarray")
        if len(pairs) == 0:
            continue
        k, j = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
        w = np.exp(-(pairs["v"] ** 2) / width**2)
        plane = np.einsum("ij,ij->i", cells[j] - X[k], N[k])  # (x - x_k) . n_k
        num += np.bincount(j, w * plane, minlength=len(cells))
        den += np.bincount(j, w, minlength=len(cells))
    return num, den


def through_contact_levels(
    proba: GridValues,
    grid: Grid,
    points: Points,
    width: float,
    level: float,
    prior: float,
) -> np.ndarray:
    """The level set of the posterior at a level of its own near each surface contact.

    A contact reading taken while the probe was stopped lies on the surface, so the
    posterior's value there, ``p_k = P(x_k)`` (interpolated at the exact position, not at a
    cell centre), is the level whose set passes through ``x_k``. One global level
    (:func:`contact_level`) cannot pass through every contact: where the probe slid along a
    surface the posterior at it is low, where it pushed into a spot high. The local level
    is the kernel-weighted mean of the contacts' values, with the global level as its prior
    far from them,

        L(x) = (sum_k w_k(x) p_k + prior level) / (sum_k w_k(x) + prior),
        w_k(x) = exp(-|x - c_k|^2 / width^2),

    with ``c_k`` the centre of the cell holding ``x_k`` (the weights are summed per cell; the
    values ``p_k`` are read at the exact positions), and the solid is ``{P(x) >= L(x)}``,
    enclosed holes filled. The boundary then passes
    through the contacts at the resolution of the posterior's interpolation rather than of
    the grid's cells (:func:`through_contacts` moves a boundary by whole cells). With
    position noise ``p_k`` is read at the wrong place: use it on exact positions.

    Parameters
    ----------
    proba
        ``grid.shape`` posterior ``P(y=1|x)`` at the cell centres.
    grid
        Its grid.
    points
        ``(m, n)`` surface contacts ``x_k``.
    width
        Kernel width of the weights, workspace units.
    level
        The level far from every contact.
    prior
        Weight of ``level``, in contacts at zero distance.

    Returns
    -------
    numpy.ndarray
        ``grid.shape`` bool.
    """
    from scipy.ndimage import map_coordinates

    P = np.asarray(proba, dtype=float).reshape(grid.shape)
    pts = np.asarray(points, dtype=float).reshape(-1, grid.n)
    if len(pts) == 0:
        return shape_mask(P, level)
    coords = ((pts - grid.bounds[:, 0]) / grid.spacing - 0.5).T  # cell-centre index coordinates
    p_k = np.clip(map_coordinates(P, coords, order=1, mode="nearest"), *_LOCAL_RANGE)
    cells = grid.cell_index(pts)
    count = np.bincount(cells, minlength=grid.size).reshape(grid.shape).astype(float)
    # beyond 4 widths of every contact a weight is below exp(-16) of the prior's: L is the
    # prior's level there, so the sums are taken on the contacts' box grown by that much
    box = bounding_box(count > 0, int(np.ceil(4.0 * width / float(grid.spacing.min()))))
    assert box is not None
    sub = box_grid(grid, box)
    total = np.bincount(cells, p_k, minlength=grid.size).reshape(grid.shape)
    L = np.full(grid.shape, float(level))
    L[box] = (smooth_sum(total[box], sub, width) + prior * level) / (smooth_sum(count[box], sub, width) + prior)
    return shape_mask(P - L, 0.0)


#: Range the posterior at a contact is kept in as a local level (:func:`through_contact_levels`):
#: a contact where the posterior is 0 or 1 would make every cell near it free or solid.
_LOCAL_RANGE = (0.02, 0.98)


def clipped_distance(solid: np.ndarray, grid: Grid, idx: np.ndarray, reach: float) -> Array:
    """``(len(idx),)`` signed distance of ``solid`` (:func:`signed_distance`) at the flat cells
    ``idx``, clipped to ``+-(reach + 2 cells)``, computed on the box around them grown by that
    much (a whole 64^3 grid's distance transform costs about 80 ms; beyond the clip only the
    sign, which is exact, matters to :func:`through_tangents`)."""
    h = grid.spacing
    pad = np.ceil(reach / h).astype(int) + 2
    cells = np.stack(np.unravel_index(idx, grid.shape), -1)
    a, b = np.maximum(cells.min(axis=0) - pad, 0), np.minimum(cells.max(axis=0) + pad + 1, grid.shape)
    box = tuple(slice(int(i), int(j)) for i, j in zip(a, b, strict=True))
    sub = box_grid(grid, box)
    part = solid[box]
    cap = reach + 2.0 * float(h.max())
    if part.all() or not part.any():
        return np.where(solid.reshape(-1)[idx], -cap, cap)
    sd = np.clip(signed_distance(part, sub), -cap, cap)
    return sd[tuple((cells - a).T)]


def _overlapping(mask: np.ndarray, solid: np.ndarray) -> np.ndarray:
    """The connected parts of ``mask`` that meet ``solid`` (both ``grid.shape`` bool): a step
    that moves a boundary creates no new objects (a line's far side can dip below zero in a
    cell or two away from the solid)."""
    parts, count = label(mask)
    if count <= 1:
        return mask
    keep = np.zeros(count + 1, dtype=bool)
    keep[np.unique(parts[solid & mask])] = True
    keep[0] = False
    return keep[parts]
