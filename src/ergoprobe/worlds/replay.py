"""A recorded log replayed as a :class:`~ergoprobe.worlds.base.World`: the readings a robot
recorded, one per tick, whatever the controls. This is how data from a lab's own robot
enters the estimator (``ergoprobe estimate LOG``).

Depends on :mod:`ergoprobe.logs`.
"""

from __future__ import annotations

import numpy as np

from ergoprobe._types import Array, Vector
from ergoprobe.dynamics import DoubleIntegrator
from ergoprobe.errors import ConfigError
from ergoprobe.grid import as_bounds
from ergoprobe.logs import ContactLog
from ergoprobe.worlds.base import Reading, check_control


class ReplayWorld:
    """The readings of a :class:`~ergoprobe.logs.ContactLog`, in order.

    The measured state is the logged position with a backward-difference velocity. A log
    without a ``blocked`` column counts every contact reading as taken on a surface (a probe
    that stops when it touches). Controls are checked and ignored.

    Parameters
    ----------
    log
        The recorded readings.
    bounds
        ``(n, 2)`` workspace box; ``None``: the data's box grown by ``margin`` on each side.
        Every logged position must lie in it.
    margin
        Growth of the data's box, as a fraction of its size.
    """

    def __init__(self, log: ContactLog, bounds: Array | None = None, margin: float = 0.05):
        self.log = log
        self.bounds = log.bounds(margin) if bounds is None else as_bounds(bounds)
        self.dim = log.dim
        if self.bounds.shape != (self.dim, 2):
            raise ConfigError(
                f"must be {self.dim} pairs for a {self.dim}D log, got {self.bounds.tolist()}", key="bounds"
            )
        out = np.any((log.points < self.bounds[:, 0]) | (log.points > self.bounds[:, 1]), axis=1)
        if out.any():
            i = int(np.flatnonzero(out)[0])
            raise ConfigError(
                f"reading {i} at {log.points[i].tolist()} lies outside the bounds {self.bounds.tolist()}",
                source=log.source,
                key="bounds",
            )
        self.dynamics = DoubleIntegrator(self.dim)
        self.n_u = self.dynamics.n_u
        self.dt = float(np.median(np.diff(log.t))) if len(log) > 1 else 0.01
        self._blocked = log.blocked if log.blocked is not None else log.contact == 1
        self._i = -1

    def __len__(self) -> int:
        return len(self.log)

    def reset(self, seed: int | None = None) -> Reading:
        """Back to the first reading (a log has no randomness: ``seed`` is ignored)."""
        self._i = 0
        return self._reading(0)

    def step(self, u: Vector | None = None) -> Reading:
        """The next reading; ``u`` is ignored. :class:`IndexError` past the end of the log."""
        if u is not None:
            check_control(u, self.n_u)
        if self._i < 0:
            raise RuntimeError("ReplayWorld.step before reset()")
        if self._i + 1 >= len(self.log):
            raise IndexError(f"the log {self.log.source} has {len(self.log)} readings")
        self._i += 1
        return self._reading(self._i)

    def _reading(self, i: int) -> Reading:
        log = self.log
        p = log.points[i]
        v = (p - log.points[i - 1]) / (log.t[i] - log.t[i - 1]) if i > 0 else np.zeros(self.dim)
        return Reading(
            t=float(log.t[i]),
            x=np.concatenate([p, v]),
            points=p[None].copy(),
            labels=log.contact[i : i + 1].copy(),
            blocked=self._blocked[i : i + 1].copy(),
        )
