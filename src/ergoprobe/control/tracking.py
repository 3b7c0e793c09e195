"""What the baseline controllers share: their parameters, a saturated waypoint-tracking law
for the probe, a workspace guard, and the waypoint loop (pick a goal, track it, pick the
next on arrival or timeout).

Every baseline obeys the same actuator limits as eSAC (``esac.u_max`` and
``esac.saturation``). The cosine basis cannot see the walls and a waypoint tracker can
overshoot, so the guard brakes an axis at full authority once its stopping distance reaches
the wall (minus a margin). Depends on :mod:`ergoprobe.control.esac` (``saturate``) and
:mod:`ergoprobe.dynamics`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ergoprobe._types import Array, Vector
from ergoprobe.control.base import Observation
from ergoprobe.control.esac import saturate
from ergoprobe.dynamics import ControlAffine
from ergoprobe.errors import ConfigError
from ergoprobe.grid import as_bounds

if TYPE_CHECKING:
    from ergoprobe.config import RunConfig


@dataclass(frozen=True)
class BaselineConfig:
    """Parameters of the baseline controllers (``geer``, ``smc``, ``lawnmower``, ``random``).

    The actuator limits are not here: every controller uses ``esac.u_max`` and
    ``esac.saturation``, so the comparison holds the control authority fixed.

    Attributes
    ----------
    v_max
        Cruise speed of the waypoint tracker (workspace units per second).
    k_v
        Velocity-loop gain of the tracker (1/s).
    arrive_tol
        A waypoint is reached within this distance.
    margin
        Waypoints are kept this far inside the walls; the guard brakes before the probe gets
        closer than about this to a wall.
    geer_candidates
        Candidate states gEER samples around the probe at each decision.
    geer_radius
        Radius of the ball around the probe that gEER samples.
    geer_criterion
        ``"probability"``: the largest ``P(y=1|x)`` (the paper's description);
        ``"entropy"``: the largest expected binary-entropy reduction ``H(P(y=1|x))``.
    geer_timeout
        Seconds gEER tracks one candidate before it samples again.
    smc_c
        Velocity feedback (damping) of the second-order SMC law,
        ``u = -u_max (c v + B) / |c v + B|``.
    lawn_spacing
        Distance between the lanes of the lawnmower sweep.
    waypoint_timeout
        Extra seconds, beyond the nominal travel time ``2 d / v_max``, that the lawnmower and
        random-waypoint controllers allow per waypoint (a waypoint behind an object is skipped).
    """

    v_max: float = 0.5
    k_v: float = 20.0
    arrive_tol: float = 0.02
    margin: float = 0.02
    geer_candidates: int = 50
    geer_radius: float = 0.2
    geer_criterion: str = "probability"
    geer_timeout: float = 1.0
    smc_c: float = 1.0
    lawn_spacing: float = 0.1
    waypoint_timeout: float = 1.0

    def __post_init__(self) -> None:
        from ergoprobe.validate import check_instance

        check_instance(self, "baselines.")  # types, finite numbers of bounded size
        for name in ("v_max", "k_v", "arrive_tol", "geer_radius", "geer_timeout", "lawn_spacing"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v <= 0:
                raise ConfigError(f"must be a positive number, got {v!r}", key=f"baselines.{name}")
        for name in ("margin", "smc_c", "waypoint_timeout"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v < 0:
                raise ConfigError(f"must be a number >= 0, got {v!r}", key=f"baselines.{name}")
        n = self.geer_candidates
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(f"must be an integer >= 1, got {n!r}", key="baselines.geer_candidates")
        if self.geer_criterion not in ("probability", "entropy"):
            raise ConfigError(
                f"unknown criterion {self.geer_criterion!r}; allowed: probability, entropy",
                key="baselines.geer_criterion",
            )


def limit(u: Vector, u_max: float, saturation: str) -> Vector:
    """The actuator limits of eSAC (:func:`ergoprobe.control.esac.saturate`)."""
    return saturate(np.asarray(u, dtype=float), u_max, saturation)


def track(x: Vector, goal: Vector, n: int, config: BaselineConfig, u_max: float, saturation: str) -> Vector:
    """Saturated control that drives the probe to ``goal`` and stops there.

    Double integrator (``x = [p, v]``): the desired velocity points at the goal with speed
    ``min(v_max, sqrt(a d))`` (``a = u_max / 2``, so the probe can brake in time) and
    ``u = k_v (v_des - v)``. Single integrator (``x = p``): ``u = v_des``.

    Parameters
    ----------
    x
        ``(n_x,)`` state; the first ``n`` entries are the position.
    goal
        ``(n,)`` waypoint.
    """
    p = x[:n]
    e = goal - p
    d = float(np.linalg.norm(e))
    speed = min(config.v_max, np.sqrt(0.5 * u_max * d)) if d > 0 else 0.0
    v_des = e * (speed / d) if d > 0 else np.zeros(n)
    if x.shape[0] == n:
        return limit(v_des, u_max, saturation)
    return limit(config.k_v * (v_des - x[n : 2 * n]), u_max, saturation)


def guard(x: Vector, u: Vector, bounds: Array, margin: float, dt: float, u_max: float, saturation: str) -> Vector:
    """Brake the axes whose stopping distance would reach a wall; keep ``|u|`` within the limits.

    One step ahead: if holding ``u`` for ``dt`` takes axis ``i`` of a double integrator to
    ``(p_1, v_1)`` from which braking at ``a`` cannot stop it before the wall moved in by
    ``margin`` (``v_1^2 / (2 a) > d_1``), the axis brakes now. ``a = u_max`` for box
    saturation and ``u_max / sqrt(n)`` for norm saturation (every axis can brake at once);
    braking axes get ``u_max / sqrt(#braking)`` and the others share what is left of the norm.

    Parameters
    ----------
    x
        ``(2 n,)`` state ``[p, v]`` (a single-integrator state ``(n,)`` gets its velocity
        components clipped instead).
    u
        ``(n,)`` control before the guard.
    bounds
        ``(n, 2)`` workspace box.
    """
    n = bounds.shape[0]
    p = x[:n]
    lo, hi = bounds[:, 0] + margin, bounds[:, 1] - margin
    if x.shape[0] == n:
        # velocity control: never step past the inset walls
        u = np.where((u > 0) & (p + u * dt > hi), np.maximum(hi - p, 0.0) / dt, u)
        u = np.where((u < 0) & (p + u * dt < lo), np.minimum(lo - p, 0.0) / dt, u)
        return limit(u, u_max, saturation)
    v = x[n : 2 * n]
    a = u_max if saturation == "box" else u_max / np.sqrt(n)
    # the state after holding u for dt (exact for the double integrator)
    v1 = v + u * dt
    p1 = p + v * dt + 0.5 * u * dt * dt
    stop = v1 * v1 / (2.0 * a)
    brake = ((v1 > 0) & (stop > hi - p1)) | ((v1 < 0) & (stop > p1 - lo))
    if not brake.any():
        return u
    out = np.array(u, dtype=float)
    a_brake = u_max if saturation == "box" else u_max / np.sqrt(np.count_nonzero(brake))
    out[brake] = -np.sign(v1[brake]) * a_brake
    free = ~brake
    if saturation == "box":
        out[free] = np.clip(out[free], -u_max, u_max)
    else:
        room = np.sqrt(max(u_max**2 - float(np.sum(out[brake] ** 2)), 0.0))
        norm = float(np.linalg.norm(out[free]))
        if norm > room:
            out[free] *= room / norm
    return out


def inset_box(bounds: Array, margin: float) -> Array:
    """``(n, 2)`` the box moved in by ``margin`` on every side (never inverted)."""
    b = as_bounds(bounds)
    mid = b.mean(axis=1)
    lo = np.minimum(b[:, 0] + margin, mid)
    hi = np.maximum(b[:, 1] - margin, mid)
    return np.stack([lo, hi], axis=1)


class WaypointController(ABC):
    """Track one waypoint at a time; ask :meth:`next_goal` for another on arrival or timeout.

    Subclasses implement ``next_goal(obs) -> (goal (n,), timeout_s)``.

    Parameters
    ----------
    dynamics
        The probe model (double or single integrator; position first).
    bounds
        ``(n, 2)`` workspace box.
    config
        Baseline parameters.
    u_max, saturation
        Actuator limits (those of eSAC).
    dt
        Control period (the guard's look-ahead).

    Attributes
    ----------
    goal_ : numpy.ndarray or None
        ``(n,)`` the waypoint being tracked.
    deadline_ : float
        Time at which the waypoint is given up.
    n_goals_ : int
        Waypoints chosen since :meth:`reset`.
    """

    def __init__(
        self,
        dynamics: ControlAffine,
        bounds: Array,
        config: BaselineConfig | None = None,
        *,
        u_max: float,
        saturation: str,
        dt: float,
    ):
        self.dynamics = dynamics
        self.bounds = as_bounds(bounds)
        self.n = self.bounds.shape[0]
        self.config = config or BaselineConfig()
        if not u_max > 0:
            raise ConfigError(f"must be positive, got {u_max}", key="esac.u_max")
        self.u_max = float(u_max)
        self.saturation = saturation
        self.dt = float(dt)
        self.box = inset_box(self.bounds, self.config.margin)
        self.reset(np.random.default_rng(0))

    def reset(self, rng: np.random.Generator) -> None:
        """Forget the waypoint; take the run's generator."""
        self.rng = rng
        self.goal_: Vector | None = None
        self.deadline_ = -np.inf
        self.n_goals_ = 0

    @abstractmethod
    def next_goal(self, obs: Observation) -> tuple[Vector, float]:
        """The next waypoint ``(n,)`` and how many seconds to pursue it."""

    def travel_timeout(self, p: Vector, goal: Vector) -> float:
        """Nominal travel time ``2 d / v_max`` plus ``waypoint_timeout``."""
        return 2.0 * float(np.linalg.norm(goal - p)) / self.config.v_max + self.config.waypoint_timeout

    def act(self, obs: Observation) -> Vector:
        """Track the current waypoint; choose the next one on arrival or timeout."""
        p = obs.x[: self.n]
        arrived = self.goal_ is not None and float(np.linalg.norm(self.goal_ - p)) <= self.config.arrive_tol
        if self.goal_ is None or arrived or obs.t >= self.deadline_:
            goal, timeout = self.next_goal(obs)
            self.goal_ = np.clip(np.asarray(goal, dtype=float), self.box[:, 0], self.box[:, 1])
            self.deadline_ = obs.t + timeout
            self.n_goals_ += 1
        u = track(obs.x, self.goal_, self.n, self.config, self.u_max, self.saturation)
        return guard(obs.x, u, self.bounds, self.config.margin, self.dt, self.u_max, self.saturation)


def actuator_limits(config: RunConfig) -> dict[str, Any]:
    """The keyword arguments every baseline takes from a run configuration: eSAC's actuator
    limits (``esac.u_max``, ``esac.saturation``) and the control period ``dt``."""
    e = config.settings("esac")
    return {"u_max": e.u_max, "saturation": e.saturation, "dt": config.dt}
