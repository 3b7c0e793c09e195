"""Fixed-lag smoothing of measured positions: independent jitter averaged out along the path.

A probe's path is smooth between contacts, while independent position jitter (encoder noise,
the noisy sweep's ``position_noise``) is not: fitting a line through the ``2h + 1`` readings
around one and reading the line at it divides the jitter's standard deviation by about
``sqrt(2h + 1)``. At a reading whose motion was stopped (``blocked``: a bounce, a push) the
velocity jumps, so the line bends there: the fit is continuous and piecewise linear with a
knot at every blocked reading of the window. A reading leaves the smoother ``h`` readings
after it came in, with its positions replaced and everything else (time, state, labels,
blocked flags, normals) as it was; the last ``h`` readings of a run stay in it. The path's
slow bias (drift, a calibration offset) is shared by neighbouring readings and stays.
Depends on numpy.
"""

from __future__ import annotations

from collections import deque
from functools import lru_cache

import numpy as np

from ergoprobe._types import Vector
from ergoprobe.worlds.base import Reading


@lru_cache(maxsize=64)
def jitter_factor(half: int, knot: bool = False) -> float:
    """The factor the jitter's standard deviation is multiplied by at ``half`` readings on
    each side: the length of the fit's weight row at the smoothed reading.

    Without a knot the fit is one line through ``2 half + 1`` points (``1 / sqrt(2 half +
    1)``); at a blocked reading (``knot``), which every surface contact is, it is the joint
    end of two one-sided lines and the factor is larger (0.60 at ``half = 5``). A reading
    blocked with its neighbours (a slide) is not smoothed at all (factor 1). Cached: the
    rules ask for it at every reported estimate.
    """
    w = 2 * half + 1
    blocked = np.zeros(w, dtype=bool)
    blocked[half] = knot
    A = _design(np.arange(w, dtype=float) - half, blocked)
    row = _row(np.arange(w, dtype=float) - half, blocked, half)
    return float(np.linalg.norm(row @ np.linalg.pinv(A)))


def _knots(tau: np.ndarray, blocked: np.ndarray) -> list[float]:
    """The knots of a window: its blocked readings but the two at its ends (redundant there)."""
    w = len(tau)
    return [float(tau[j]) for j in np.flatnonzero(blocked) if 0 < j < w - 1]


def _design(tau: np.ndarray, blocked: np.ndarray) -> np.ndarray:
    """``(w, 2 + knots)`` basis: a line and a hinge at each knot (continuous, piecewise linear)."""
    return np.column_stack([np.ones(len(tau)), tau, *(np.maximum(tau - t, 0.0) for t in _knots(tau, blocked))])


def _row(tau: np.ndarray, blocked: np.ndarray, m: int) -> np.ndarray:
    """The basis at reading ``m``."""
    return np.concatenate([[1.0, tau[m]], [max(tau[m] - t, 0.0) for t in _knots(tau, blocked)]])


def smoothed_at(P: np.ndarray, blocked: np.ndarray, m: int) -> np.ndarray:
    """The continuous piecewise-linear least-squares fit of a window of positions, at ``m``.

    Parameters
    ----------
    P
        ``(w, k, n)`` positions of ``k`` sensing points at ``w`` successive readings.
    blocked
        ``(w,)`` bool: the motion stopped at that reading (a knot of the fit).
    m
        The reading to evaluate the fit at.

    Returns
    -------
    numpy.ndarray
        ``(k, n)`` smoothed positions at reading ``m``.
    """
    w = P.shape[0]
    tau = np.arange(w, dtype=float) - m
    coef, *_ = np.linalg.lstsq(_design(tau, blocked), P.reshape(w, -1), rcond=None)
    return (_row(tau, blocked, m) @ coef).reshape(P.shape[1:])


class PositionSmoother:
    """Readings in, the reading ``half`` readings earlier out, its positions smoothed
    (:func:`smoothed_at` over the window around it; one-sided at the start of a run).

    Parameters
    ----------
    half
        Readings on each side of the smoothed one (``h``); at least 1.
    """

    def __init__(self, half: int):
        if int(half) < 1:
            raise ValueError(f"half must be at least 1, got {half!r}")
        self.half = int(half)
        self._window: deque[tuple[Reading, Vector | None]] = deque(maxlen=2 * self.half + 1)

    def push(self, item: tuple[Reading, Vector | None]) -> tuple[Reading, Vector | None] | None:
        """Add a reading (with the control that led to it); the one ``half`` readings older,
        smoothed, once there is one."""
        self._window.append(item)
        m = len(self._window) - 1 - self.half  # the reading half a window back
        if m < 0:
            return None
        readings = [r for r, _ in self._window]
        P = np.stack([r.points for r in readings])
        blocked = np.array([bool(r.blocked.any()) for r in readings])
        old, u = self._window[m]
        pts = smoothed_at(P, blocked, m)
        return Reading(old.t, old.x, pts, old.labels, old.blocked, old.normal), u
