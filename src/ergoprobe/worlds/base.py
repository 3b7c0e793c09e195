"""The boundary between a world and the algorithm: a :class:`World` produces
:class:`Reading` objects, which hold only what a robot can measure; ground truth travels in
``Reading.info`` for the evaluator alone.

A World is whatever produces readings: the simulated point probe, an arm, a team of probes,
a tactile array, a replay of a recorded log, a real robot's driver. Depends on numpy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ergoprobe._types import Array, Points, Vector
from ergoprobe.dynamics import ControlAffine

#: ``Reading.labels`` value of a sensing point that gave no reading this tick (a dropped sample).
NO_READING = -1


@dataclass(frozen=True, eq=False)
class Reading:
    """What a robot knows after one control tick.

    Attributes
    ----------
    t : float
        Time of the reading, seconds.
    x : numpy.ndarray
        ``(n_x,)`` measured state of the controlled body (position first).
    points : numpy.ndarray
        ``(k, n)`` measured positions of its ``k`` sensing points.
    labels : numpy.ndarray
        ``(k,)`` int8: 1 contact, 0 free, :data:`NO_READING` (-1) no reading.
    blocked : numpy.ndarray
        ``(k,)`` bool: the motion was stopped at that point during the tick that led here (a
        robot knows it from commanded against measured motion, or from its joints).
    normal : numpy.ndarray or None
        ``(k, n)`` outward unit surface normals where the world can measure one (e.g. from a
        force or torque residual; rows of zeros where it has none), or ``None``.

    The arrays are validated and stored as read-only copies.
    info : Mapping
        Ground truth for the evaluator (true state, true contact, the object hit). The
        algorithm never reads it.
    """

    t: float
    x: Vector
    points: Points
    labels: np.ndarray
    blocked: np.ndarray
    normal: Points | None = None
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        x = _frozen(self.x, float)
        points = _frozen(self.points, float)
        if points.ndim != 2 or points.shape[0] < 1:
            raise ValueError(f"Reading.points must be (k, n) with k >= 1, got shape {points.shape}")
        k, n = points.shape
        labels, blocked = np.asarray(self.labels), np.asarray(self.blocked)
        if labels.shape != (k,) or blocked.shape != (k,):
            raise ValueError(f"Reading.labels and .blocked must be ({k},), got {labels.shape} and {blocked.shape}")
        if labels.dtype.kind not in "iu" or not _VALID_LABELS.issuperset(labels.tolist()):
            raise ValueError(f"Reading.labels must be integers in {{-1, 0, 1}}, got {labels}")
        if blocked.dtype != np.bool_:
            raise ValueError(f"Reading.blocked must be bool, got {blocked.dtype}")
        if not (math.isfinite(self.t) and _all_finite(x) and _all_finite(points)):
            raise ValueError(f"Reading at t={self.t} holds a non-finite time, state or position")
        object.__setattr__(self, "t", float(self.t))
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "labels", _frozen(labels, np.int8))
        object.__setattr__(self, "blocked", _frozen(blocked, np.bool_))
        if self.normal is not None:
            object.__setattr__(self, "normal", _check_normal(self.normal, k, n))

    @property
    def k(self) -> int:
        """Number of sensing points."""
        return int(self.points.shape[0])

    def without_info(self) -> Reading:
        """The same reading with the ground truth removed (what the algorithm may see)."""
        out = object.__new__(Reading)  # a shallow copy: the arrays are read only, sharing them is safe
        out.__dict__.update(self.__dict__)
        out.__dict__["info"] = {}
        return out


def _frozen(a: Any, dtype: type) -> np.ndarray:
    """A read-only copy of ``a`` as ``dtype`` (a driver may reuse its buffers)."""
    out = np.array(a, dtype=dtype)
    out.setflags(write=False)
    return out


#: The values ``Reading.labels`` may hold.
_VALID_LABELS = frozenset((NO_READING, 0, 1))

#: Readings with at most this many numbers are checked in plain Python: a reading is made
#: every control tick, and for a handful of numbers that is several times cheaper than
#: numpy's reductions.
_SMALL = 64


def _all_finite(a: np.ndarray) -> bool:
    """Whether every entry of the float array ``a`` is finite."""
    if a.size <= _SMALL:
        return all(map(math.isfinite, a.ravel().tolist()))
    return bool(np.isfinite(a).all())


def _check_normal(normal: Any, k: int, n: int) -> np.ndarray:
    """``(k, n)`` rows of unit length or zero (no normal at that point), read only."""
    nrm = _frozen(normal, float)
    if nrm.shape != (k, n) or not _all_finite(nrm):
        raise ValueError(f"Reading.normal must be finite ({k}, {n}) or None, got shape {nrm.shape}")
    if nrm.size <= _SMALL:
        length = [math.sqrt(sum(v * v for v in row)) for row in nrm.tolist()]
        ok = all(v == 0.0 or abs(v - 1.0) <= 1e-6 for v in length)
    else:
        length = np.sqrt((nrm * nrm).sum(axis=1))
        ok = bool(((length == 0.0) | (np.abs(length - 1.0) <= 1e-6)).all())
    if not ok:
        raise ValueError(f"Reading.normal rows must have unit length (or be zero), got lengths {np.round(length, 6)}")
    return nrm


@runtime_checkable
class World(Protocol):
    """Whatever produces readings, in the spirit of Gymnasium's ``Env``.

    Attributes
    ----------
    bounds : numpy.ndarray
        ``(n, 2)`` workspace box.
    dim : int
        ``n``, 2 or 3.
    n_u : int
        Size of a control.
    dt : float
        Control period, seconds.
    dynamics : ControlAffine
        The model of the controlled body that a controller plans with.
    """

    bounds: Array
    dim: int
    n_u: int
    dt: float
    dynamics: ControlAffine

    def reset(self, seed: int | None = None) -> Reading:
        """Start a new run (the only way to seed a world); the reading at ``t = 0``."""
        ...

    def step(self, u: Vector) -> Reading:
        """Hold the control ``u`` ``(n_u,)`` for one period; the reading after it. A
        non-finite or wrongly shaped ``u`` is a :class:`ValueError`."""
        ...

    # Optional: ``probe_radius: float``, the radius of a sensing tip whose centre the
    # readings give (workspace units; 0 if absent); ``evaluation() -> dict``, truth
    # metrics a world keeps of its last run (e.g. the arm's contact detection against the
    # simulator's contacts), merged into ``metrics.json`` by :func:`ergoprobe.simulate`;
    # ``arrays() -> dict`` of arrays it adds to the result file (the arm's joint angles);
    # ``exact_positions: bool``, False when the measured positions carry an error the
    # configuration does not state (the arm's encoder bias; True if absent).


def check_control(u: Any, n_u: int) -> Vector:
    """``u`` as a finite ``(n_u,)`` float array, else :class:`ValueError` saying what is wrong."""
    u = np.asarray(u, dtype=float)
    if u.shape != (n_u,):
        raise ValueError(f"a control must have shape ({n_u},), got {u.shape}")
    if not _all_finite(u):
        raise ValueError(f"a control must be finite, got {u}")
    return u
