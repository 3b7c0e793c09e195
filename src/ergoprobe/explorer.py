"""The paper's algorithm with explicit state, apart from any world: an :class:`Explorer`
observes :class:`~ergoprobe.worlds.base.Reading` objects, keeps the estimator, the ergodic
memory, the contact level, the contact density and the target, and acts with its
controller. It reads only what a robot can measure, never ``Reading.info``.

Depends on the estimator, the target and the controller registries; nothing here knows
the simulator.
"""

from __future__ import annotations

import threading
import time
from array import array
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from ergoprobe._rows import Rows
from ergoprobe._threads import call_beside
from ergoprobe._types import Array, GridValues, Points, Vector
from ergoprobe.basis import FourierBasis
from ergoprobe.config import RunConfig
from ergoprobe.control.base import Controller, Observation
from ergoprobe.dynamics import ControlAffine, DoubleIntegrator
from ergoprobe.ergodic import ErgodicMemory
from ergoprobe.estimate.base import (
    Estimator,
    auto_level_of,
    contact_level,
    normalize_density,
    reach_of,
    shape_mask,
    through_contact_levels,
    through_contacts,
    through_tangents,
    within_reach,
)
from ergoprobe.estimate.pieces import closed_where_unvisited, without_unsupported_pieces
from ergoprobe.estimate.target import ContactDensity, posterior_target
from ergoprobe.grid import Grid, as_bounds
from ergoprobe.registry import CONTROLLERS, ESTIMATORS
from ergoprobe.smoothing import PositionSmoother
from ergoprobe.worlds.base import Reading


@dataclass(frozen=True, eq=False)
class Estimate:
    """The shape estimate on one grid.

    Attributes
    ----------
    grid : Grid
        Where it is evaluated.
    P : numpy.ndarray
        ``grid.shape`` posterior ``P(y=1|x)`` (zeros before the estimator is fitted).
    level : float
        The posterior level of the solid (see :func:`level_mode`).
    solid : numpy.ndarray
        ``grid.shape`` bool ``{P >= level}``, enclosed holes filled: what the target uses.
    mask : numpy.ndarray
        ``grid.shape`` bool reported estimate: ``solid`` (under ``estimate_level =
        "surface"`` moved onto the surface contacts), kept near the samples where the
        estimator's posterior far from all data reaches the level.
    fitted : bool
        Whether the estimator has seen both classes.
    """

    grid: Grid
    P: GridValues
    level: float
    solid: np.ndarray
    mask: np.ndarray
    fitted: bool


#: Largest move of the estimated boundary by one contact (``estimate_level = "surface"``), or
#: three times the position error the algorithm is told if that is larger.
SURFACE_CLIP = 0.05
#: ``estimate_level = "surface"``: weight of the move far from every contact against the
#: contacts' offsets (:func:`~ergoprobe.estimate.base.through_contacts`), in contacts at zero
#: distance.
SURFACE_PRIOR = 1.0
#: ``estimate_level = "surface"``: far from the surface contacts the boundary moves outward
#: by this many standard deviations of the position error the algorithm is told
#: (``RunConfig.position_sd``): with position noise, free readings that delimit a surface
#: lie inside it as often as outside, and the posterior's boundary recedes behind them. On
#: smoothed positions (``RunConfig.smoothing_half > 0``), whose residual error is not
#: independent, :data:`SMOOTHED_FAR_SHIFT` instead. Measured on the noisy sweep's circle,
#: square and triangle (docs/estimation.md).
FAR_SHIFT = 1.5
#: :data:`FAR_SHIFT` on positions smoothed along the path where :data:`NOISY_LEVEL` applies:
#: their residual error moves neighbouring free readings together, so fewer of those that
#: delimit a surface fall inside it than on raw positions, but the innermost of the many
#: passes beside a surface still does, and ``{P >= NOISY_LEVEL}`` recedes behind it
#: (docs/tuning.md).
SMOOTHED_FAR_SHIFT = 1.0
#: ``tangent_width > 0``: weight of the estimate's own boundary against the surface contacts'
#: tangent lines (:func:`~ergoprobe.estimate.base.through_tangents`), in contacts at zero
#: distance: a hundredth, so that within about two widths of a contact its line decides.
TANGENT_PRIOR = 0.01
#: ``tangent_width > 0``: the estimate the tangent lines are blended with is the level set at
#: this posterior level where the level through the contacts is lower, moved onto the contacts.
#: Near a contact its line decides whatever the level; away from every contact the paper's
#: ``{P >= 0.5}`` does not bulge into surface the probe has not touched, as a level lowered by
#: the free readings beside the contacts does (docs/tuning.md).
TANGENT_LEVEL = 0.5
#: 2D, positions with an error (noise the algorithm is told, smoothed positions, an arm's
#: unknown bias) that blurs the posterior little (:data:`NOISY_BLUR`): the estimate the
#: surface rule moves onto the contacts is the level set at this posterior level where the
#: level through the contacts is lower. Position noise scatters the contacts across the
#: surface and the free readings beside them pull the posterior there down, so the level
#: through the contacts sinks to the floor of :data:`~ergoprobe.estimate.base.LEVEL_RANGE`,
#: where the kernel expansion's overshoot into unexplored pockets beside a solid reaches it
#: (detached blobs, bulges over untouched sides); near a contact the move onto it decides
#: whatever the level (docs/tuning.md).
NOISY_LEVEL = 0.5
#: :data:`NOISY_LEVEL` applies where the independent error left in a free reading
#: (``RunConfig.free_jitter``) is at most this share of the kernel width: a larger one blurs
#: the posterior so much that ``{P >= 0.5}`` lies deep inside the object, beyond the move onto
#: the contacts (raw positions with a jitter of 0.02: 0.29 of the width; smoothed: 0.09).
NOISY_BLUR = 0.15
#: Where :data:`NOISY_LEVEL` applies, a detached piece of the reported solid is kept only if
#: it holds a surface contact farther than this many kernel widths from every other piece
#: (:func:`~ergoprobe.estimate.pieces.without_unsupported_pieces`): the kernel expansion of
#: one object's scattered contacts grows blobs into the unexplored pockets beside it; a
#: second object is touched on its own surface. 0 keeps every piece.
PIECE_REACH = 1.0
#: 2D, ``estimate_level = "surface"``: the reported solid is closed by a disk of this many
#: kernel widths wherever no free reading lies within :data:`UNVISITED_CLEARANCE` kernel
#: widths (:func:`~ergoprobe.estimate.pieces.closed_where_unvisited`). Nothing is sampled
#: inside an object, and far from every contact its posterior falls: where a side was never
#: touched the low interior opens to the outside as a narrow channel into the solid, which no
#: free reading entered (docs/tuning.md). 0 turns it off.
UNVISITED_CLOSING = 0.4
#: See :data:`UNVISITED_CLOSING`: a gap the probe came this near (kernel widths) stays open.
UNVISITED_CLEARANCE = 0.3
#: ``contact_level_width_3d > 0``: weight of the global contact level against the posterior at
#: the surface contacts (:func:`~ergoprobe.estimate.base.through_contact_levels`), in contacts
#: at zero distance: a tenth, so that within about a width of a contact its own level decides.
LOCAL_PRIOR = 0.1


def level_mode(config: RunConfig, estimator: Estimator) -> str | float:
    """``RunConfig.estimate_level`` with ``"auto"`` resolved by the estimator's
    ``auto_level`` (``"surface"`` for the grid SVM, 0.5 for the others)."""
    if config.estimate_level == "auto":
        return auto_level_of(estimator)
    return config.estimate_level


def level_set_at_least(proba: GridValues, solid: np.ndarray, level: float, floor: float) -> np.ndarray:
    """The solid the surface rule moves onto the contacts: the level set of ``proba`` at
    ``floor`` where the run's ``level`` is lower (:data:`TANGENT_LEVEL`, :data:`NOISY_LEVEL`),
    else ``solid``, the level set at ``level`` (both ``grid.shape``)."""
    return shape_mask(proba, floor) if level < floor else solid


def erode(mask: np.ndarray, grid: Grid, radius: float) -> np.ndarray:
    """``mask`` ``grid.shape`` without the cells within ``radius`` of its outside: the
    objects from their configuration-space obstacles for a tip of that radius.

    A cell centre's distance to the nearest outside cell centre overstates its distance to
    the boundary, which runs between the two: 0.3 of a cell is taken off. Eroding discs of
    radius 0.1-0.25 by 0.01-0.03 on a 200-cell grid, the area is then within 4 % of the
    exact one (the cells quantize the boundary), median -0.5 %; taking nothing off leaves
    the area up to 4 % too large, median +2 %.
    """
    from scipy.ndimage import distance_transform_edt

    if not mask.any():
        return mask
    inside = distance_transform_edt(np.pad(mask, 1), sampling=grid.spacing)[(slice(1, -1),) * mask.ndim]
    return inside - 0.3 * float(np.min(grid.spacing)) > radius


#: Points binned at a time (a long run's samples, an hour's 360,000, without their temporaries whole).
CHUNK = 65536


def cell_counts(grid: Grid, X: Points) -> Array:
    """``(grid.size,)`` number of the points ``X`` ``(m, n)`` in each cell."""
    counts = np.zeros(grid.size, dtype=np.int64)
    for j in range(0, len(X), CHUNK):
        counts += np.bincount(grid.cell_index(X[j : j + CHUNK]), minlength=grid.size)
    return counts.astype(float)


def grids_for(bounds: Array, config: RunConfig) -> tuple[FourierBasis, Grid]:
    """The Fourier basis and the target grid of a workspace ``bounds`` ``(n, 2)``."""
    three = bounds.shape[0] == 3
    basis = FourierBasis(bounds, config.K_3d if three else config.K)
    grid = Grid.regular(bounds, config.target_cells_3d if three else config.target_cells)
    return basis, grid


def controller_rng(seed: int | None) -> np.random.Generator:
    """The controller's generator of run ``seed``: a stream apart from the world's."""
    return np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])


@dataclass(frozen=True, eq=False)
class _Refresh:
    """What one estimator update recomputes: posterior (``None`` before both classes are
    seen), level, solid, target density and its coefficients ``phi_k``."""

    proba: GridValues | None
    level: float
    solid: np.ndarray
    target: GridValues
    phi_k: Array


class Explorer:
    """Ergodic exploration with binary contact: the estimator, its target and a controller.

    Parameters
    ----------
    bounds
        ``(n, 2)`` workspace box.
    config
        The run configuration; defaults if ``None``.
    dynamics
        The model the controller plans with; a double integrator if ``None``.
    estimator, controller, basis, grid
        Replace the ones the configuration names (``None``: built from it).
    dt
        Control period of the readings (the ergodic memory's time step); ``config.dt`` if ``None``.
    seed
        Seed of the controller's generator (apart from any world's).
    controlled
        ``False`` builds no controller (offline estimation: :meth:`act` is unavailable).
    probe_radius
        Radius of the sensing tip whose centre the readings give (workspace units).
    exact_positions
        Whether the measured positions carry no error beyond ``config.position_sd`` (a
        world's ``exact_positions``; the arm's encoders have a bias it does not know): the
        tangent-line step of the reported estimate (``config.tangent_width``) needs them.
    """

    def __init__(
        self,
        bounds: Array,
        config: RunConfig | None = None,
        *,
        dynamics: ControlAffine | None = None,
        estimator: Estimator | None = None,
        controller: Controller | None = None,
        basis: FourierBasis | None = None,
        grid: Grid | None = None,
        dt: float | None = None,
        seed: int | None = 0,
        controlled: bool = True,
        probe_radius: float = 0.0,
        exact_positions: bool = True,
    ):
        self.bounds = as_bounds(bounds)
        #: radius of the sensing tip (workspace units): readings are taken at the tip's
        #: centre, so the posterior describes the objects grown by it, and the reported
        #: solid is shrunk by it (:func:`erode`)
        self.probe_radius = float(probe_radius)
        self.exact_positions = bool(exact_positions)
        self.config = config = config or RunConfig()
        self.dim = n = self.bounds.shape[0]
        self.dt = float(dt if dt is not None else config.dt)
        #: readings between estimator updates (``config.estimator_rate`` at this ``dt``)
        self.update_every = max(1, int(round(1.0 / (config.estimator_rate * self.dt))))
        #: readings from the start of an update to the first control it steers (0: at once;
        #: else the update runs in a thread meanwhile, see ``RunConfig.estimator_lag``)
        self.lag = min(self.update_every - 1, max(0, int(round(float(config.estimator_lag) / self.dt))))
        default_basis, default_grid = grids_for(self.bounds, config)
        self.basis = basis or default_basis
        self.grid = grid or default_grid
        self.dynamics = dynamics or DoubleIntegrator(n)
        self.estimator = estimator or ESTIMATORS.get(config.estimator).factory(self.bounds, config)
        self.controller = controller
        if controller is None and controlled:
            # the controller samples at the readings' period
            ctrl_cfg = config if self.dt == config.dt else config.replace(dt=self.dt)
            self.controller = CONTROLLERS.get(config.controller).factory(self.dynamics, self.basis, ctrl_cfg)
        if self.controller is not None:
            self.controller.reset(controller_rng(seed))
        self._init_state()

    def _init_state(self) -> None:
        """Nothing observed yet: the target is uniform (the paper starts from uniform)."""
        cfg, tg, n = self.config, self.grid, self.dim
        self.memory = ErgodicMemory(self.basis)
        self._uniform = normalize_density(np.ones(tg.shape), tg)
        self.target: GridValues = self._uniform
        self.proba: GridValues | None = None
        self.solid = np.zeros(tg.shape, dtype=bool)
        self.phi_k = self.basis.coefficients(self.target, tg)
        self.level = 0.5
        self.mode = level_mode(cfg, self.estimator)
        self.blocked_depth = cfg.blocked_depth_for(n)
        self.hits = ContactDensity(tg, cfg.svm.sigma_for(n)) if cfg.target.novelty is not None else None
        self._pending_X: list[Vector] = []
        self._pending_y: list[int] = []
        # what a run accumulates, in contiguous rows (not one small array per update)
        self._fed_X, self._fed_y = Rows((n,)), Rows((), np.int8)
        self._surface = Rows((n,))
        self._surface_n = Rows((n,))  # outward normal at each surface contact (NaN: unknown)
        self._surface_tg = np.zeros(tg.size)  # surface contacts per target cell
        self._seen_tg = np.zeros(tg.size)  # every sample the estimator received, per target cell
        self.n_gated = 0
        self.n_observed = 0
        self.update_t: array[float] = array("d")
        self.update_ms: array[float] = array("d")
        self._reading: Reading | None = None
        self._job: tuple[threading.Thread, dict[str, Any], float] | None = None
        self._apply_at = 0
        self._unsteered: _Refresh | None = None
        self.steer_proba: GridValues | None = None  # the posterior the controller sees
        self._last_u: Vector | None = None
        self._prev_x: Vector | None = None
        self._motion: Vector | None = None
        self._anchor: Vector | None = None
        self._impulse: Vector | None = None
        lag = cfg.sensing.latency if cfg.sensing.compensate_latency else 0
        self._past: deque[tuple[Reading, Vector | None]] = deque(maxlen=lag + 1)
        self._smoother = PositionSmoother(cfg.smoothing_half) if cfg.smoothing_half > 0 else None

    # -- observing -------------------------------------------------------------------------
    def observe(self, reading: Reading) -> None:
        """Take one reading: samples to the estimator (refitted at ``config.estimator_rate``),
        the measured position to the ergodic memory."""
        n = self.dim
        if reading.points.shape[1] != n:
            raise ValueError(f"a reading of a {n}D explorer must have (k, {n}) points, got {reading.points.shape}")
        if (self._job is not None or self._unsteered is not None) and self.n_observed >= self._apply_at:
            self._apply()  # an update that ran beside the loop steers from this tick
        sensed = self._aligned(reading)
        if sensed is not None and self._smoother is not None:
            sensed = self._smoother.push(sensed)  # the reading h ticks back, its positions smoothed
        if sensed is not None:
            self._track_motion(*sensed)
            for i in range(sensed[0].k):
                self._take_point(sensed[0], i)
        # a team or an array: the time average runs over every sensing point
        points = getattr(self.dynamics, "sensing_points", None)
        self.memory.add(reading.x[:n] if points is None else points(reading.x), self.dt)
        self._reading = reading
        if self.n_observed % self.update_every == 0 and self._pending_X:
            self.update(reading.t)
        self.n_observed += 1

    def _aligned(self, reading: Reading) -> tuple[Reading, Vector | None] | None:
        """The contact signal of ``reading`` with the positions it was sensed at, and the
        control that led there.

        A world whose contact signal lags by ``sensing.latency`` ticks (and
        ``sensing.compensate_latency``) has it paired with the positions and state of that
        many readings earlier; ``None`` until that many readings have come.
        """
        self._past.append((reading, self._last_u))
        if self._past.maxlen == 1:
            return reading, self._last_u
        if len(self._past) < (self._past.maxlen or 1):
            return None
        old, u = self._past[0]
        late = Reading(old.t, old.x, old.points, reading.labels, reading.blocked, reading.normal)
        return late, u

    def _track_motion(self, reading: Reading, last_u: Vector | None) -> None:
        """What the motion says about a surface that stopped it.

        When this explorer acts: the attempted displacement (the planned step under the
        last control) and the contact impulse, the planned minus the measured velocity
        change (a surface can only push outward, so the impulse's opposite points into it;
        for a model without velocity states, the planned minus the measured position).
        Else (a replayed log): the measured motion since the body was last a blocked-motion
        depth away, so that a probe resting on a surface keeps the direction it arrived
        from rather than that of its position noise."""
        n, x = self.dim, reading.x
        self._impulse = None
        if self._prev_x is not None and last_u is not None:
            if not reading.blocked.any():  # only a blocked step needs the plan
                self._prev_x = x  # a reading's arrays are read only: no copy needed
                return
            planned = self.dynamics.step(self._prev_x, last_u, self.dt)
            self._motion = planned[:n] - self._prev_x[:n]
            self._impulse = planned[n : 2 * n] - x[n : 2 * n] if len(x) >= 2 * n else planned[:n] - x[:n]
            bodies = getattr(self.dynamics, "bodies", 1)
            if bodies > 1:  # a team: (bodies, n), each body's own motion and impulse
                pl, now, before = planned.reshape(bodies, -1), x.reshape(bodies, -1), self._prev_x.reshape(bodies, -1)
                self._motion, self._impulse = pl[:, :n] - before[:, :n], pl[:, n : 2 * n] - now[:, n : 2 * n]
        elif self._anchor is None:
            self._anchor = x[:n]
        else:
            d = x[:n] - self._anchor
            if float(np.linalg.norm(d)) >= max(self.blocked_depth, 1e-12):
                self._motion, self._anchor = d, x[:n]
        self._prev_x = x

    def _take_point(self, reading: Reading, i: int) -> None:
        """One sensing point: the blocked-motion sample, then the reading itself."""
        p, y, blocked = reading.points[i], int(reading.labels[i]), bool(reading.blocked[i])
        inward = self._inward(reading, i) if blocked else None
        if blocked and self.blocked_depth > 0:
            if inward is not None:
                # the probe was stopped: the space just behind the surface it pushed against
                # is solid (along the inward normal where it is measured, else against the
                # contact impulse, else along the motion)
                self._pending_X.append(p + self.blocked_depth * inward)
                self._pending_y.append(1)
        if y < 0:
            return
        if y == 1 and self.config.gate_contacts and not blocked:
            self.n_gated += 1  # a contact reading while the motion was free: a false positive
        else:
            self._pending_X.append(p)
            self._pending_y.append(y)
        if y == 1 and blocked:
            self._surface.append(p)
            self._surface_n.append(np.full(self.dim, np.nan) if inward is None else -inward)
            self._surface_tg[self.grid.cell_index(p[None])[0]] += 1.0

    def _inward(self, reading: Reading, i: int) -> Vector | None:
        """Unit vector into the surface at blocked point ``i``, or ``None`` if unknown."""
        if reading.normal is not None and reading.normal[i].any():
            return -reading.normal[i]
        imp, motion = self._impulse, self._motion
        if imp is not None and imp.ndim == 2:  # a team: the body of point i
            b = int(self.dynamics.body_of[i])  # type: ignore[attr-defined]
            imp, motion = imp[b], None if motion is None else motion[b]
        d = imp if imp is not None and np.any(imp != 0.0) else motion
        norm = float(np.linalg.norm(d)) if d is not None else 0.0
        return d / norm if norm > 0 else None

    def update(self, t: float | None = None) -> None:
        """Refit on the samples since the last update; recompute level, solid, target, ``phi_k``.

        With ``lag > 0`` (and a controller) the refit runs in a thread; its estimate is
        taken by the first :meth:`estimate` or after ``lag`` readings, and it steers from
        then (:meth:`_apply`). The run is the same whatever the thread's timing.
        """
        if not self._pending_X:
            return
        self._apply()  # the previous update steers before this one starts
        t_e = time.perf_counter()
        X, y = np.array(self._pending_X), np.array(self._pending_y, dtype=np.int8)
        self._pending_X, self._pending_y = [], []
        self._seen_tg += cell_counts(self.grid, X)
        if self.hits is not None:
            self.hits.add(X[y == 1])
        self._fed_X.extend(X)
        self._fed_y.extend(y)
        t_up = float(t if t is not None else (self._reading.t if self._reading else 0.0))
        if self.lag == 0 or self.controller is None:
            refresh = call_beside(self._refit, X, y)  # Ctrl-C acts during a long update
            self._take(refresh)
            self._steer(refresh)
            self.update_ms.append((time.perf_counter() - t_e) * 1e3)
            self.update_t.append(t_up)
            return
        box: dict[str, Any] = {}
        worker = threading.Thread(
            target=self._refit_beside, args=(X, y, self._surface_tg.copy(), box), name="ergoprobe-update"
        )
        worker.start()
        self._job, self._apply_at = (worker, box, t_up), self.n_observed + self.lag

    def _refit(self, X: Points, y: np.ndarray) -> _Refresh:
        """Refit on ``X`` ``(m, n)``, ``y`` ``(m,)`` and recompute (an update without lag)."""
        self.estimator.partial_fit(X, y)
        return self._refreshed(self._surface_tg)

    def _refit_beside(self, X: Points, y: np.ndarray, surface_tg: Array, box: dict[str, Any]) -> None:
        """The thread of an update: refit and recompute into ``box`` (or the error)."""
        t_e = time.perf_counter()
        try:
            self.estimator.partial_fit(X, y)
            box["refresh"] = self._refreshed(surface_tg)
        except BaseException as exc:  # re-raised in the loop's thread by settle
            box["error"] = exc
        box["ms"] = (time.perf_counter() - t_e) * 1e3

    def settle(self) -> None:
        """Finish an update running beside the loop, if any: its estimate becomes the
        current one (what a run's end does before reading the estimator)."""
        if self._job is None:
            return
        worker, box, t_up = self._job
        worker.join()
        self._job = None
        if "error" in box:
            raise box["error"]
        self._take(box["refresh"])
        self._unsteered = box["refresh"]
        self.update_ms.append(box["ms"])
        self.update_t.append(t_up)

    def _apply(self) -> None:
        """The finished update steers from now on (target, ``phi_k``)."""
        self.settle()
        if self._unsteered is not None:
            self._steer(self._unsteered)
            self._unsteered = None

    def _refreshed(self, surface_tg: Array) -> _Refresh:
        """Posterior, level, solid, target and ``phi_k`` from the estimator as it is now
        (``surface_tg``: the surface contacts per target cell as of the update)."""
        tg = self.grid
        if not self.estimator.fitted_:
            phi_k = self.basis.coefficients(self._uniform, tg)
            return _Refresh(None, self.level, np.zeros(tg.shape, dtype=bool), self._uniform, phi_k)
        # one grid evaluation per update: the solid and the target reuse the posterior
        proba = self.estimator.grid_proba(tg)
        level, solid = self._solid(proba, surface_tg, tg)
        if self.controller is None:  # offline estimation: nothing steers by the target
            return _Refresh(proba, level, solid, self.target, self.phi_k)
        rho = None if self.hits is None else self.hits.rho
        target = posterior_target(self.estimator.target(tg, proba), solid, tg, self.config.target, rho)
        return _Refresh(proba, level, solid, target, self.basis.coefficients(target, tg))

    def _take(self, refresh: _Refresh) -> None:
        """An update's estimate becomes the current one."""
        self.proba, self.level, self.solid = refresh.proba, refresh.level, refresh.solid

    def _steer(self, refresh: _Refresh) -> None:
        """An update's target steers the controller."""
        self.target, self.phi_k, self.steer_proba = refresh.target, refresh.phi_k, refresh.proba

    def __getstate__(self) -> dict[str, Any]:
        """Picklable: an update running beside the loop is finished first."""
        self.settle()
        return self.__dict__.copy()

    def _level(self, proba: GridValues, surface_counts: Array, mode: str | float) -> float:
        """The posterior level of the estimated solid under the level rule ``mode``."""
        if mode in ("contacts", "surface"):
            return contact_level(proba, surface_counts)
        return float(mode)

    def _solid(
        self, proba: GridValues, surface_counts: Array, grid: Grid, mode: str | float | None = None
    ) -> tuple[float, np.ndarray]:
        """The level (one number, as reported) and its level set ``grid.shape`` on ``grid``
        under the level rule ``mode`` (this run's if ``None``): the solid the target uses."""
        mode = self.mode if mode is None else mode
        level = self._level(proba, surface_counts, mode)
        return level, shape_mask(proba, level)

    def _onto_contacts(self, solid: np.ndarray, surface_counts: Array, grid: Grid) -> np.ndarray:
        """``estimate_level = "surface"``: the solid moved onto the surface contacts
        (:func:`~ergoprobe.estimate.base.through_contacts`). Far from them it moves out by a
        multiple of the position error (:meth:`_far`)."""
        cfg = self.config
        width = cfg.level_width or 0.5 * cfg.svm.sigma_for(self.dim)
        clip = max(SURFACE_CLIP, 3.0 * cfg.smoothed_sd)
        return through_contacts(solid, surface_counts, grid, width, clip, self._far(), SURFACE_PRIOR)

    def _far(self) -> float:
        """The move of the boundary far from every surface contact, workspace units:
        :data:`FAR_SHIFT` times the position error on raw positions; on positions smoothed
        along the path, whose residual error neighbouring readings share, the smaller
        :data:`SMOOTHED_FAR_SHIFT` where :data:`NOISY_LEVEL` applies, else none (docs/tuning.md)."""
        cfg = self.config
        if cfg.smoothing_half == 0:
            return FAR_SHIFT * cfg.smoothed_sd
        return SMOOTHED_FAR_SHIFT * cfg.smoothed_sd if self._noisy_level_applies() else 0.0

    def _onto_contacts_at_floor(
        self, proba: GridValues, solid: np.ndarray, level: float, counts: Array, grid: Grid
    ) -> np.ndarray:
        """The surface rule without the tangent-line step: the solid moved onto the contacts;
        where :data:`NOISY_LEVEL` applies the solid at that level where the run's is lower,
        and without the pieces none of the contacts supports (:data:`PIECE_REACH`)."""
        if not self._noisy_level_applies():
            return self._onto_contacts(solid, counts, grid)
        mask = self._onto_contacts(level_set_at_least(proba, solid, level, NOISY_LEVEL), counts, grid)
        if PIECE_REACH <= 0.0:
            return mask
        reach = PIECE_REACH * self.config.svm.sigma_for(self.dim)
        return without_unsupported_pieces(mask, grid, self.surface_points, reach)

    def _exact_surface(self) -> bool:
        """Whether the surface contacts' positions are exact (no position error told, none
        the world does not know) and there is one: what the sub-cell steps of the reported
        estimate need."""
        return self.exact_positions and self.config.position_sd == 0.0 and len(self._surface) > 0

    def _tangents_apply(self) -> bool:
        """Whether the reported estimate takes the tangent-line step: a positive width for
        this dimension (:meth:`_tangent_width`) and exact surface contacts."""
        return self._tangent_width() > 0.0 and self._exact_surface()

    def _local_levels_apply(self) -> bool:
        """Whether the reported estimate is the posterior at local contact levels
        (``config.contact_level_width_3d > 0``): 3D and exact surface contacts."""
        return self.config.contact_level_width_3d > 0.0 and self.dim == 3 and self._exact_surface()

    def _noisy_level_applies(self) -> bool:
        """Whether the surface rule starts from ``{P >= NOISY_LEVEL}`` (:data:`NOISY_LEVEL`):
        2D, positions with an error, and little of it independent from reading to reading."""
        cfg = self.config
        sharp = cfg.free_jitter <= NOISY_BLUR * cfg.svm.sigma_for(self.dim)
        return self.dim == 2 and not self._exact_surface() and sharp

    def _tangent_width(self) -> float:
        """``config.tangent_width`` in 2D, ``config.tangent_width_3d`` in 3D."""
        return self.config.tangent_width if self.dim == 2 else self.config.tangent_width_3d

    def _onto_tangents(self, solid: np.ndarray, grid: Grid) -> np.ndarray:
        """The solid laid on the tangent lines of the surface contacts with a known normal
        (:func:`~ergoprobe.estimate.base.through_tangents`)."""
        X, N = self.surface_points, self._surface_n.view()
        known = np.isfinite(N).all(axis=1)
        return through_tangents(solid, grid, X[known], N[known], self._tangent_width(), TANGENT_PRIOR)

    # -- acting ----------------------------------------------------------------------------
    def observation(self) -> Observation:
        """What the controller sees now."""
        r = self._reading
        if r is None:
            raise RuntimeError("Explorer.act before any observe(reading)")
        return Observation(r.t, r.x, self.memory, self.phi_k, self.grid, self.target, self.steer_proba)

    def act(self) -> Vector:
        """The control ``(n_u,)`` for the next period, from the latest reading."""
        if self.controller is None:
            raise RuntimeError("this Explorer has no controller (controlled=False)")
        obs = self.observation()
        u = np.asarray(self.controller.act(obs), dtype=float)
        if not np.all(np.isfinite(u)):
            raise FloatingPointError(f"controller returned a non-finite control {u} at t={obs.t:.2f}s")
        self._last_u = u
        return u

    def commanded(self, u: Vector) -> None:
        """Take note of the control ``(n_u,)`` about to be held for the next period when
        something other than this Explorer's controller chose it (a policy in
        :mod:`ergoprobe.gym`): a blocked step is read against the motion it planned."""
        self._last_u = np.array(u, dtype=float)

    # -- the estimate ----------------------------------------------------------------------
    def estimate(self, grid: Grid | None = None, mode: str | float | None = None) -> Estimate:
        """The current estimate on ``grid`` (the target grid if ``None``, as of the last
        update), under the level rule ``mode`` (``"contacts"``, ``"surface"`` or a posterior
        level; this run's ``estimate_level`` if ``None``)."""
        self.settle()  # an update running beside the loop: its estimate is the current one
        fitted = bool(self.estimator.fitted_)
        if mode == "auto":
            mode = auto_level_of(self.estimator)
        if (grid is None or grid is self.grid) and mode is None:
            g, P, level, solid = self.grid, self.proba, self.level, self.solid
            seen, counts = self._seen_tg, self._surface_tg
            P = P if P is not None and fitted else np.zeros(g.shape)
        else:
            g = grid or self.grid
            P = self.estimator.grid_proba(g) if fitted else np.zeros(g.shape)
            counts = cell_counts(g, self.surface_points)
            level, solid = self._solid(P, counts, g, mode)
            solid = solid if fitted else np.zeros(g.shape, dtype=bool)
            seen = cell_counts(g, self.training_set()[0])
        if not fitted:
            return Estimate(g, P, float(level), solid, np.zeros(g.shape, dtype=bool), fitted)
        mask = solid
        if (self.mode if mode is None else mode) == "surface":
            mask = self._surface_mask(P, solid, level, counts, g)
        mask = self._reported(mask, level, seen, g)
        if self.probe_radius > 0:
            mask = erode(mask, g, self.probe_radius)
        return Estimate(g, P, float(level), solid, mask, fitted)

    def _surface_mask(
        self, proba: GridValues, solid: np.ndarray, level: float, counts: Array, grid: Grid
    ) -> np.ndarray:
        """``estimate_level = "surface"``: the solid moved onto the surface contacts (by the
        tangent-line step, the local contact levels or the noisy rule, whichever applies),
        then in 2D closed where no free reading came (:data:`UNVISITED_CLOSING`)."""
        if self._tangents_apply():
            mask = self._onto_contacts(level_set_at_least(proba, solid, level, TANGENT_LEVEL), counts, grid)
            mask = self._onto_tangents(mask, grid)
        elif self._local_levels_apply():
            width = self.config.contact_level_width_3d
            return through_contact_levels(proba, grid, self.surface_points, width, level, LOCAL_PRIOR)
        else:
            mask = self._onto_contacts_at_floor(proba, solid, level, counts, grid)
        if self.dim != 2 or UNVISITED_CLOSING <= 0.0:
            return mask
        X, y = self.training_set()
        sigma = self.config.svm.sigma_for(self.dim)
        free = cell_counts(grid, X[y == 0])
        return closed_where_unvisited(mask, grid, free, UNVISITED_CLOSING * sigma, UNVISITED_CLEARANCE * sigma)

    def _reported(self, solid: np.ndarray, level: float, seen: Array, grid: Grid) -> np.ndarray:
        """The reported solid: kept within the estimator's reach of the samples when its
        posterior far from all data reaches the level (the target keeps the level set)."""
        radius = reach_of(self.estimator, level)
        return solid if radius is None else within_reach(solid, seen, grid, radius)

    def training_set(self) -> tuple[Points, np.ndarray]:
        """``(m, n)`` positions and ``(m,)`` labels the estimator received, blocked-motion samples included."""
        return self._fed_X.view(), self._fed_y.view()

    @property
    def surface_points(self) -> Points:
        """``(m, n)`` contact readings taken while the motion was blocked."""
        return self._surface.view()

    def ergodic_metric(self) -> float:
        """Ergodic metric of the executed trajectory against the current target (eq. 2)."""
        return self.memory.metric(self.phi_k)
