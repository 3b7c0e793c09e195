"""Fig. 1 (B): the final posterior of the square run beside the expected information density
(EID) of the known square under a binary measurement model.

EID of a known shape (after Miller et al. 2016, the paper's eq. of the Fisher information).
The square is a box with parameters ``theta = (c_x, c_y, r alpha, a)``: centre, rotation
``alpha`` times the half-diagonal ``r`` (so that a unit change moves a corner by one unit),
and half side ``a`` (a unit change moves every edge by one unit); all four are lengths in
workspace units, so their informations can be summed. The noisy binary sensor reads 1 with

    P(y=1 | x; theta) = 1 / (1 + exp(phi(x; theta) / s)),

``phi`` the square's signed distance (negative inside) and ``s`` the sensor's transition
width. One Bernoulli reading at ``x`` carries the Fisher information

    I_j(x) = (dP/dtheta_j)^2 / (P (1 - P))

about ``theta_j``; the EID is the trace ``I(x) = sum_j I_j(x)`` (the belief on ``theta`` is
a point mass: the shape is known), normalised to a density over the workspace. The
derivatives are central finite differences of ``P``. It equals ``P(1-P)/s^2 sum_j
(dphi/dtheta_j)^2``: a band along the boundary, strongest at the corners, where rotation
and size both move the boundary most.
Depends on numpy, scipy and :mod:`ergoprobe.experiments.fig1_square`'s run.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from scipy.special import expit

from ergoprobe.estimate.base import normalize_density
from ergoprobe.estimate.target import TargetConfig, posterior_target
from ergoprobe.experiments.claims import Claim
from ergoprobe.experiments.config import ExperimentConfig
from ergoprobe.experiments.runs import RunSpec
from ergoprobe.experiments.sweeps import figure_result, figure_run
from ergoprobe.grid import Grid
from ergoprobe.world.shapes import Box, Polygon

TITLE = "Fig. 1B: posterior and expected information density"
#: Sensor transition width of the EID, workspace units (the target band's depth scale).
S_DEFAULT = 0.02
#: Widths over which the correlation is also reported.
S_ALTERNATIVES = (0.01, 0.04)
#: Exterior band of the corner / mid-edge comparison, workspace units, and its shells.
BAND = 0.04
BINS = 4
#: Pearson r needed for "resembles".
R_MIN = 0.5
#: Why the corner claim fails (measured on the full run; docs/experiments.md).
CORNER_WHY = (
    "loop differs: the paper explains its high corners by corners 'not previously searched'; our probe searches "
    "them, and an SVM posterior fitted to evenly spread samples of the known square is lower outside the corners "
    "than outside the edges (0.07-0.46: the kernel rounds the corners). The ratio of the one figure run moves with "
    "every change of the loop, above and below 1 (docs/experiments.md); the paper's target and level 0.5 "
    "(examples/paper-settings.yaml) gave a median of 0.37 over 10 starts"
)


def box_theta(box: Box) -> tuple[np.ndarray, float, np.ndarray]:
    """``theta`` of :func:`eid_box`, the half-diagonal ``r`` and the side proportions.

    Returns
    -------
    theta : numpy.ndarray
        ``(4,)`` ``(c_x, c_y, r alpha, a)`` with ``a`` the largest half side.
    r : float
        Half-diagonal.
    prop : numpy.ndarray
        ``(2,)`` sides divided by the largest side.
    """
    size = np.asarray(box.size, dtype=float)
    r = 0.5 * float(np.linalg.norm(size))
    a = 0.5 * float(size.max())
    theta = np.array([box.center[0], box.center[1], r * np.deg2rad(box.angle), a])
    return theta, r, size / size.max()


def _box_of(theta: np.ndarray, r: float, prop: np.ndarray) -> Box:
    return Box(np.array(theta[:2]), 2.0 * theta[3] * prop, float(np.rad2deg(theta[2] / r)))


def contact_probability(box: Box, X: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    """``P(y=1|x)`` of the binary sensor and ``1 - P``, both computed without cancellation.

    Parameters
    ----------
    box
        The shape.
    X
        ``(m, 2)`` points.
    s
        Transition width.

    Returns
    -------
    P, Q : numpy.ndarray
        ``(m,)`` each, ``Q = 1 - P``.
    """
    phi = box.sdf(X)
    return expit(-phi / s), expit(phi / s)


def fisher_information(box: Box, X: np.ndarray, s: float = S_DEFAULT, h: float = 1e-6) -> np.ndarray:
    """Per-parameter Fisher information of one reading, ``I_j(x) = (dP/dtheta_j)^2 / (P(1-P))``.

    Parameters
    ----------
    box
        The known shape.
    X
        ``(m, 2)`` points.
    s
        Sensor transition width.
    h
        Finite-difference step of ``theta`` (workspace units).

    Returns
    -------
    numpy.ndarray
        ``(4, m)`` rows for ``c_x, c_y, r alpha, a``.
    """
    theta, r, prop = box_theta(box)
    P, Q = contact_probability(box, X, s)
    small_p = P <= 0.5
    out = np.empty((4, X.shape[0]))
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        Pp, Qp = contact_probability(_box_of(theta + e, r, prop), X, s)
        Pm, Qm = contact_probability(_box_of(theta - e, r, prop), X, s)
        # differentiate whichever of P and 1-P is small: no cancellation against 1
        dP = np.where(small_p, (Pp - Pm) / (2 * h), -(Qp - Qm) / (2 * h))
        PQ = P * Q
        out[j] = np.divide(dP**2, PQ, out=np.zeros_like(PQ), where=PQ > 0)
    return out


def eid_box(box: Box, grid: Grid, s: float = S_DEFAULT) -> np.ndarray:
    """EID of a known box on ``grid``: ``sum_j I_j(x)`` normalised to a density, ``grid.shape``."""
    info = fisher_information(box, grid.points, s).sum(axis=0).reshape(grid.shape)
    return normalize_density(info, grid)


def corner_edge_ratio(values: np.ndarray, box: Box, grid: Grid, band: float = BAND, bins: int = BINS) -> float:
    """How much higher ``values`` are just outside the corners than outside the edge midpoints.

    Both zones lie in the exterior band ``0 < phi <= band``: the corner zone where the
    nearest point of the box is a corner, the edge zone where it lies on the middle third
    of an edge. The band is cut into ``bins`` shells of equal distance ``phi`` and the
    zones are compared shell by shell (the corner zone's area grows with the distance, the
    edge zone's does not): the ratio of the shell-averaged means.
    """
    half = 0.5 * np.asarray(box.size, dtype=float)
    a = np.deg2rad(box.angle)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    local = np.abs((grid.points - box.center) @ R)  # R^T (x - c) row by row: the box frame
    q = local - half
    phi = box.sdf(grid.points)
    cz = (q[:, 0] > 0) & (q[:, 1] > 0)
    ez = ((q[:, 0] > 0) & (local[:, 1] <= half[1] / 3)) | ((q[:, 1] > 0) & (local[:, 0] <= half[0] / 3))
    return _shell_ratio(np.asarray(values, dtype=float).ravel(), phi, cz, ez, band, bins)


def polygon_corner_edge_ratio(
    values: np.ndarray, vertices: np.ndarray, grid: Grid, band: float = BAND, bins: int = BINS
) -> float:
    """:func:`corner_edge_ratio` for a convex polygon with ``(V, 2)`` ``vertices`` (in order).

    Outside the polygon, a point's nearest boundary point lies on its nearest edge at the
    parameter ``t`` in ``[0, 1]`` along it: the corner zone is where ``t`` is clipped to an end
    (the nearest point is a vertex), the edge zone where ``t`` is in ``[1/3, 2/3]``. For a box
    this is :func:`corner_edge_ratio`'s partition.
    """
    X = grid.points
    a = np.asarray(vertices, dtype=float)
    e = np.roll(a, -1, axis=0) - a
    w = X[:, None, :] - a[None, :, :]  # (m, V, 2)
    t_raw = np.einsum("mvi,vi->mv", w, e) / np.einsum("vi,vi->v", e, e)
    t = np.clip(t_raw, 0.0, 1.0)
    d = np.linalg.norm(w - t[..., None] * e, axis=2)
    nearest = d.argmin(axis=1)
    tn = t_raw[np.arange(len(X)), nearest]
    phi = Polygon(a).sdf(X)
    cz = (tn < 0.0) | (tn > 1.0)
    ez = (tn >= 1.0 / 3.0) & (tn <= 2.0 / 3.0)
    return _shell_ratio(np.asarray(values, dtype=float).ravel(), phi, cz, ez, band, bins)


def _shell_ratio(v: np.ndarray, phi: np.ndarray, cz: np.ndarray, ez: np.ndarray, band: float, bins: int) -> float:
    """Ratio of the shell-averaged means of ``v`` over the corner zone ``cz`` and the edge zone ``ez``
    in the exterior band ``0 < phi <= band`` cut into ``bins`` shells."""
    edges = np.linspace(0.0, band, bins + 1)
    mc, me = [], []
    for lo, hi in itertools.pairwise(edges):
        shell = (phi > lo) & (phi <= hi)
        if (shell & cz).any() and (shell & ez).any():
            mc.append(v[shell & cz].mean())
            me.append(v[shell & ez].mean())
    if not mc or np.mean(me) <= 0:
        return float("nan")
    return float(np.mean(mc) / np.mean(me))


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of two fields over all cells."""
    a, b = np.ravel(a).astype(float), np.ravel(b).astype(float)
    if a.std() == 0 or b.std() == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def plan(config: ExperimentConfig) -> list[RunSpec]:
    """The runs this experiment reads (the square's figure run)."""
    return [figure_run(config, "square")]


def _other_s(numbers: dict[str, Any]) -> str:
    """The target's correlation with the EID at the other widths, in words."""
    return ", ".join(f"s = {k}: {v:.2f}" for k, v in numbers["r_target_other_s"].items())


def _claims(numbers: dict[str, Any]) -> list[Claim]:
    """The resemblance and corner claims judged on ``numbers``."""
    other = _other_s(numbers)
    return [
        Claim(
            "The final posterior resembles the EID of the known square (Fig. 1B)",
            "resembles (visual)",
            f"Pearson r(EID, final target density) = {numbers['r_target']:.2f} at s = {S_DEFAULT:g} ({other}); "
            f"r(EID, posterior) = {numbers['r_posterior']:.2f}",
            numbers["r_target"],
            ">=",
            R_MIN,
            f"r >= {R_MIN}",
        ),
        Claim(
            "The posterior is high near the square's corners (Fig. 1)",
            "high likelihood near the corners",
            f"mean posterior just outside the corners / outside the edge midpoints = "
            f"{numbers['corner_ratio_posterior']:.2f} (EID: {numbers['corner_ratio_eid']:.2f})",
            numbers["corner_ratio_posterior"],
            ">",
            1.0,
            "ratio > 1",
            why=CORNER_WHY,
        ),
    ]


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Compare the square run's final posterior with the EID; draw ``fig1b_eid.png``."""
    from ergoprobe.plot.common import scene_of
    from ergoprobe.plot.eid import plot_eid

    res = figure_result(config, "square")
    scene = scene_of(res.config)
    box = scene.objects[0]
    if not isinstance(box, Box):  # pragma: no cover - the built-in square is a box
        raise TypeError("the square scene must hold a box")
    grid = Grid(scene.bounds, tuple(res.config["target_grid"]))
    P = res.arrays["snap_P"][-1].astype(float)
    mask = res.arrays["snap_mask"][-1]
    tcfg = TargetConfig(**res.config["run"]["target"])
    target = posterior_target(P, mask, grid, tcfg)
    eid = eid_box(box, grid, S_DEFAULT)
    numbers: dict[str, Any] = {
        "s": S_DEFAULT,
        "r_posterior": pearson(eid, P),
        "r_target": pearson(eid, target),
        "corner_ratio_eid": corner_edge_ratio(eid, box, grid),
        "corner_ratio_posterior": corner_edge_ratio(P, box, grid),
        "r_target_other_s": {f"{s:g}": pearson(eid_box(box, grid, s), target) for s in S_ALTERNATIVES},
        "r_posterior_other_s": {f"{s:g}": pearson(eid_box(box, grid, s), P) for s in S_ALTERNATIVES},
    }
    path = config.out / "fig1b_eid.png"
    plot_eid(scene, grid, P, mask, target, eid, numbers, path)
    print(
        f"fig1b: Pearson r(EID, final target) = {numbers['r_target']:.3f}, "
        f"r(EID, final posterior) = {numbers['r_posterior']:.3f}"
    )
    other = _other_s(numbers)
    claims = _claims(numbers)
    return {
        "title": TITLE,
        "numbers": numbers,
        "files": [
            {
                "path": path.name,
                "caption": (
                    "Left: the square run's final posterior P(contact | x) and estimate (white); middle: the final "
                    "target density eSAC spreads its time over (the posterior kept on the reachable side and in a "
                    "thin band inside the estimate, touched surface yielding to untouched, 15 % uniform); right: the "
                    "expected information density of the "
                    f"known square, the trace of the Fisher information of one reading of a sensor with "
                    f"P(y=1|x) = 1/(1+exp(phi(x)/s)), s = {S_DEFAULT:g}, about the square's centre, rotation and "
                    "size. True square dashed green."
                ),
            }
        ],
        "claims": [c.to_dict() for c in claims],
        "notes": [
            "The EID is computed for a known square with a smooth sensor model of width s (the paper cites "
            "Miller et al. 2016 and does not give its parameters); its correlation with our posterior depends "
            f"on s ({other} for the target). The corner / mid-edge ratio compares means in the exterior band "
            f"0 < phi <= {BAND:g}, shell by shell of equal distance: where the square's nearest point is a corner, "
            "and where it lies on the middle third of an edge."
        ],
    }
