"""Coverage baselines that ignore the estimate: a boustrophedon (lawnmower) sweep and random
waypoints, both tracked with the saturated waypoint law under eSAC's actuator limits.

A waypoint the probe cannot reach (behind an object) is given up after its timeout.
Depends on :mod:`ergoprobe.control.tracking`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ergoprobe._types import Array, Points, Vector
from ergoprobe.basis import FourierBasis
from ergoprobe.control.base import Observation
from ergoprobe.control.tracking import BaselineConfig, WaypointController, actuator_limits
from ergoprobe.dynamics import ControlAffine
from ergoprobe.registry import register_controller

if TYPE_CHECKING:
    from ergoprobe.config import RunConfig


def boustrophedon(box: Array, spacing: float) -> Points:
    """Waypoints of a lawnmower sweep of ``box``: lanes along axis 0, ``spacing`` apart.

    Lanes step along axis 1 (and, in 3D, the sweep of axis 1 is repeated on layers along
    axis 2, alternating direction), so consecutive waypoints are always joined by a straight
    lane or a short step.

    Parameters
    ----------
    box
        ``(n, 2)`` the region to sweep (the workspace moved in by the margin).
    spacing
        Distance between lanes (and layers).

    Returns
    -------
    numpy.ndarray
        ``(m, n)`` waypoints in sweep order.
    """
    n = box.shape[0]

    def levels(i: int) -> Array:
        lo, hi = box[i]
        k = max(1, int(np.ceil((hi - lo) / spacing - 1e-9)))
        return np.linspace(lo, hi, k + 1)

    ys = levels(1)
    zs = levels(2) if n == 3 else np.array([0.0])
    pts = []
    lane = 0
    for iz, z in enumerate(zs):
        for y in ys if iz % 2 == 0 else ys[::-1]:
            xs = (box[0, 0], box[0, 1]) if lane % 2 == 0 else (box[0, 1], box[0, 0])
            for x in xs:
                pts.append([x, y, z][:n])
            lane += 1
    return np.array(pts, dtype=float)


class Lawnmower(WaypointController):
    """Boustrophedon sweep of the workspace, back and forth for ever.

    The sweep starts at the waypoint nearest to the probe, runs to the end of the sequence,
    then back.
    """

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self.waypoints_ = boustrophedon(self.box, self.config.lawn_spacing)
        self._i: int | None = None
        self._step = 1

    def next_goal(self, obs: Observation) -> tuple[Vector, float]:
        p = obs.x[: self.n]
        W = self.waypoints_
        if self._i is None:
            self._i = int(np.argmin(np.linalg.norm(W - p, axis=1)))
            self._step = 1 if self._i < len(W) - 1 else -1
        else:
            if not 0 <= self._i + self._step < len(W):
                self._step = -self._step
            self._i = min(max(self._i + self._step, 0), len(W) - 1)
        goal = W[self._i]
        return goal, self.travel_timeout(p, goal)


class RandomWaypoints(WaypointController):
    """Uniformly random waypoints in the workspace, one after the other."""

    def next_goal(self, obs: Observation) -> tuple[Vector, float]:
        p = obs.x[: self.n]
        goal = self.box[:, 0] + self.rng.random(self.n) * (self.box[:, 1] - self.box[:, 0])
        return goal, self.travel_timeout(p, goal)


@register_controller("lawnmower", settings=BaselineConfig, key="baselines")
def make_lawnmower(dynamics: ControlAffine, basis: FourierBasis, config: RunConfig) -> Lawnmower:
    """A boustrophedon sweep of the workspace."""
    return Lawnmower(dynamics, basis.bounds, config.settings("baselines"), **actuator_limits(config))


@register_controller("random", settings=BaselineConfig, key="baselines")
def make_random(dynamics: ControlAffine, basis: FourierBasis, config: RunConfig) -> RandomWaypoints:
    """Uniformly random waypoints."""
    return RandomWaypoints(dynamics, basis.bounds, config.settings("baselines"), **actuator_limits(config))
