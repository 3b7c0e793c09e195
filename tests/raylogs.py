"""Contact logs that ergoprobe did not write, recorded the way a lab's robot would: straight probing rays.

Plain numpy and the csv module only (no ergoprobe simulator), so the tests of
:mod:`ergoprobe.logs` read data from an independent writer.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

SDF = Callable[[NDArray[np.float64]], NDArray[np.float64]]
AXES = ("x", "y", "z")


def _surface(sdf: SDF, a: NDArray[np.float64], b: NDArray[np.float64], iters: int = 80) -> NDArray[np.float64]:
    """Bisection on the segment ``a -> b`` (``sdf(a) > 0 >= sdf(b)``) for the surface point, ``(n,)``."""
    lo, hi = 0.0, 1.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if sdf((a + mid * (b - a))[None])[0] > 0:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-15:
            break
    return a + 0.5 * (lo + hi) * (b - a)


def _box_exit(start: NDArray[np.float64], d: NDArray[np.float64], bounds: NDArray[np.float64]) -> float:
    """Distance along the unit direction ``d`` from ``start`` (in the box) to where the ray leaves it."""
    with np.errstate(divide="ignore"):
        far = np.where(d > 0, (bounds[:, 1] - start) / d, np.where(d < 0, (bounds[:, 0] - start) / d, np.inf))
    return float(np.min(far))


def _start_on_box(rng: np.random.Generator, bounds: NDArray[np.float64]) -> NDArray[np.float64]:
    n = bounds.shape[0]
    p = rng.uniform(bounds[:, 0], bounds[:, 1])
    axis = rng.integers(n)
    p[axis] = bounds[axis, rng.integers(2)]
    return p


def ray_log_rows(
    sdf: SDF,
    bounds: Sequence[Sequence[float]] | NDArray[np.float64],
    n_rays: int,
    rate: float = 100.0,
    speed: float = 0.2,
    seed: int = 0,
    *,
    start: str = "box",
    hold: tuple[int, int] = (3, 5),
    aim: float = 0.1,
) -> list[dict[str, float]]:
    """Readings of a probe moving along straight rays until it touches the surface.

    Each ray starts at a random point on the border of the box (``start="box"``) or on the circle
    (sphere in 3D) of radius 0.45 times the box's smallest side around its centre (``"circle"``),
    heads at constant ``speed`` toward a random point within ``aim`` times the box size of the
    centre, and is sampled at ``rate`` Hz: ``contact=0`` while free; at the first sample that
    would be inside an object the probe is stopped exactly on the surface (bisection on the ray)
    and records ``hold`` (a random count in that closed range) readings there with ``contact=1,
    blocked=1``. A ray that misses every object ends at the far side of the box (or circle). ``t``
    keeps increasing across rays, one sample period between them.

    Parameters
    ----------
    sdf
        Signed distance ``(m, n) -> (m,)``, negative inside the objects.
    bounds
        ``(n, 2)`` workspace box.
    n_rays
        Number of rays.

    Returns
    -------
    list of dict
        One dict per reading with keys ``t, x, y[, z], contact, blocked`` (floats and ints).
    """
    b = np.asarray(bounds, dtype=float)
    n = b.shape[0]
    rng = np.random.default_rng(seed)
    centre = b.mean(axis=1)
    size = b[:, 1] - b[:, 0]
    radius = 0.45 * float(size.min())
    dt = 1.0 / rate
    rows: list[dict[str, float]] = []
    t = 0.0

    def emit(p: NDArray[np.float64], contact: int) -> None:
        nonlocal t
        row: dict[str, float] = {"t": t}
        row.update({AXES[j]: float(p[j]) for j in range(n)})
        row["contact"] = contact
        row["blocked"] = contact
        rows.append(row)
        t = t + dt

    for _ in range(n_rays):
        while True:  # a start outside every object
            if start == "box":
                p0 = _start_on_box(rng, b)
            elif start == "circle":
                u = rng.normal(size=n)
                p0 = centre + radius * u / np.linalg.norm(u)
            else:
                raise ValueError(f"start must be 'box' or 'circle', got {start!r}")
            if sdf(p0[None])[0] > 0:
                break
        target = centre + rng.uniform(-aim, aim, size=n) * size
        d = (target - p0) / np.linalg.norm(target - p0)
        length = _box_exit(p0, d, b) if start == "box" else float(-2.0 * d @ (p0 - centre))
        s = np.arange(0.0, length + 1e-12, speed * dt)
        pts = p0 + s[:, None] * d
        inside = np.flatnonzero(sdf(pts) <= 0)
        if inside.size == 0:
            for p in pts:
                emit(p, 0)
            continue
        k = int(inside[0])  # k >= 1 since sdf(p0) > 0
        for p in pts[:k]:
            emit(p, 0)
        stop = _surface(sdf, pts[k - 1], pts[k])
        for _ in range(int(rng.integers(hold[0], hold[1] + 1))):
            emit(stop, 1)
    return rows


def write_ray_log(
    path: str | Path,
    rows: Sequence[dict[str, float]],
    *,
    blocked: bool = True,
    words: bool = False,
    comment: str | None = None,
) -> Path:
    """Write ``rows`` as a CSV with the header ``t,x,y[,z],contact[,blocked]``, using the csv module.

    Parameters
    ----------
    blocked
        Write the ``blocked`` column (``False``: omit it, as a robot with no force sensing would).
    words
        Write ``blocked`` as ``true``/``false`` instead of ``1``/``0``.
    comment
        A ``#`` comment line put above the header, as some loggers do.
    """
    p = Path(path)
    dim = 3 if rows and "z" in rows[0] else 2
    names = ["t", *AXES[:dim], "contact"] + (["blocked"] if blocked else [])
    with p.open("w", newline="", encoding="utf-8") as fh:
        if comment is not None:
            fh.write(f"# {comment}\n")
        writer = csv.writer(fh)  # default dialect: \r\n line ends, as Excel-like tools write
        writer.writerow(names)
        for r in rows:
            cells = [repr(float(r[c])) for c in ("t", *AXES[:dim])] + [str(int(r["contact"]))]
            if blocked:
                cells.append(("true" if r["blocked"] else "false") if words else str(int(r["blocked"])))
            writer.writerow(cells)
    return p
