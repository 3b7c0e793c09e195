"""The closed loop: world -> measurements -> estimator -> target -> controller -> dynamics.

Control and sensing run every ``dt`` (100 Hz); the estimator refits every
``estimator_every`` periods (10 Hz). The run is deterministic given the seed: one
``numpy.random.Generator`` drives sensor faults and position noise.
Depends on every core module; nothing here imports matplotlib.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from ergoprobe import __version__
from ergoprobe._types import GridValues
from ergoprobe.basis import FourierBasis
from ergoprobe.config import RunConfig
from ergoprobe.control.base import Controller, Observation
from ergoprobe.control.esac import ESAC
from ergoprobe.dynamics import DoubleIntegrator
from ergoprobe.ergodic import ErgodicMemory
from ergoprobe.estimate import FastSVM, make_estimator, normalize_density
from ergoprobe.estimate.base import Estimator, contact_level, shape_mask, within_reach
from ergoprobe.estimate.target import ContactDensity, posterior_target
from ergoprobe.grid import Grid
from ergoprobe.metrics import coverage, fraction_outside, per_object_metrics, shape_metrics
from ergoprobe.metrics3d import metrics_3d
from ergoprobe.record import RunResult
from ergoprobe.world.contact import ContactModel
from ergoprobe.world.scene import Scene
from ergoprobe.world.sensor import ContactSensor


@dataclass
class Components:
    """The pieces of one closed loop, built by :func:`build`; replace any to experiment."""

    scene: Scene
    config: RunConfig
    dynamics: DoubleIntegrator
    basis: FourierBasis
    target_grid: Grid
    eval_grid: Grid
    estimator: Estimator
    controller: Controller
    sensor: ContactSensor
    contact: ContactModel


def grids_for(scene: Scene, config: RunConfig) -> tuple[FourierBasis, Grid, Grid]:
    """The Fourier basis, the target grid and the evaluation grid for a scene."""
    three = scene.dim == 3
    basis = FourierBasis(scene.bounds, config.K_3d if three else config.K)
    tg = Grid.regular(scene.bounds, config.target_cells_3d if three else config.target_cells)
    eg = Grid.regular(scene.bounds, config.eval_cells_3d if three else config.eval_cells)
    return basis, tg, eg


def make_controller(name: str, dynamics: DoubleIntegrator, basis: FourierBasis, config: RunConfig) -> Controller:
    """A controller by name."""
    if name == "esac":
        return ESAC(dynamics, basis, config.esac)
    from ergoprobe.control.baselines import make_baseline

    e = config.esac  # the same actuator limits for every controller
    return make_baseline(name, dynamics, basis, config.baselines, e.u_max, e.saturation, config.dt)


def build(scene: Scene, config: RunConfig) -> Components:
    """Assemble the default components for ``scene`` under ``config``."""
    dyn = DoubleIntegrator(scene.dim)
    basis, tg, eg = grids_for(scene, config)
    s = config.svm
    kwargs: dict[str, Any] = {"sigma": s.sigma_for(scene.dim), "C": s.C}
    if config.estimator == "svm":
        kwargs["cell"] = s.cell_for(scene.dim)
        kwargs["weight"] = s.weight
    elif config.estimator == "gp":
        # the target leaves out the wall strip that the controller's barrier keeps the probe from
        kwargs = {**config.gp.estimator_kwargs(scene.dim), "margin": config.esac.barrier_margin}
    est = make_estimator(config.estimator, scene.bounds, **kwargs)
    ctrl = make_controller(config.controller, dyn, basis, config)
    sensor = ContactSensor(config.noise, config.noise, config.p_drop)
    return Components(
        scene, config, dyn, basis, tg, eg, est, ctrl, sensor, ContactModel(scene, config.walls, config.restitution)
    )


def _snapshot_metrics(m: np.ndarray, true_mask: np.ndarray, grid: Grid) -> tuple[float, float]:
    inter = np.count_nonzero(m & true_mask)
    union = np.count_nonzero(m | true_mask)
    return float(np.count_nonzero(m != true_mask)) * grid.cell_volume, inter / union if union else 1.0


def simulate(
    scene: Scene,
    config: RunConfig | None = None,
    seed: int = 0,
    components: Components | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RunResult:
    """Run the closed loop once.

    Parameters
    ----------
    scene
        The world (objects, bounds, start).
    config
        Run parameters; defaults if ``None``.
    seed
        Seed of the run's generator: the same seed gives the same arrays, bit for bit.
    components
        Prebuilt (possibly customised) components; built from ``config`` if ``None``.
    progress
        Called as ``progress(step, steps)`` now and then.

    Returns
    -------
    RunResult
        Arrays, resolved configuration and metrics.
    """
    config = config or RunConfig()
    comp = components or build(scene, config)
    # the loop's matrix products are small: threads only add synchronisation (and, on a
    # loaded machine, oversubscription); config.threads sets BLAS threads for the run
    with threadpool_limits(limits=config.threads, user_api="blas"):
        return _loop(scene, config, seed, comp, progress)


def _loop(
    scene: Scene,
    config: RunConfig,
    seed: int,
    comp: Components,
    progress: Callable[[int, int], None] | None,
) -> RunResult:
    rng = np.random.default_rng(seed)
    dyn, basis, tg = comp.dynamics, comp.basis, comp.target_grid
    n, dt, steps = scene.dim, config.dt, config.steps
    comp.controller.reset(rng)

    memory = ErgodicMemory(basis)
    uniform = normalize_density(np.ones(tg.shape), tg)
    target = uniform
    proba: GridValues | None = None
    empty_solid = np.zeros(tg.shape, dtype=bool)
    solid = empty_solid
    phi_k = basis.coefficients(target, tg)
    true_tg = (scene.sdf(tg.points) <= 0).reshape(tg.shape)

    x = np.concatenate([scene.start, np.zeros(dyn.n_x - n)])
    T_x = np.empty((steps, dyn.n_x))
    T_u = np.empty((steps, dyn.n_u))
    T_y = np.empty(steps, dtype=np.int8)
    T_contact = np.zeros(steps, dtype=bool)
    T_pos = np.empty((steps, n))
    T_hit = np.full(steps, -1, dtype=np.int8)
    est_ms: list[float] = []
    est_t: list[float] = []
    ctrl_ms = np.empty(steps)
    step_ms = np.empty(steps)
    snap_every = max(1, int(round(config.snapshot_every / dt)))
    snap_t, snap_P, snap_mask, snap_gamma, snap_iou, snap_erg = [], [], [], [], [], []
    new_X: list[np.ndarray] = []
    new_y: list[int] = []
    fed_X: list[np.ndarray] = []  # everything the estimator received, blocked-motion samples included
    fed_y: list[np.ndarray] = []
    detection = [None] * len(scene.objects)
    surface_X: list[np.ndarray] = []  # contact readings taken while the probe was stopped
    surface_tg = np.zeros(tg.size)  # ... counted per target-grid cell
    seen_tg = np.zeros(tg.size)  # every sample the estimator received, per target-grid cell
    # the contact samples it received, for the target's novelty term
    hits = ContactDensity(tg, config.svm.sigma_for(n)) if config.target.novelty is not None else None
    mode = level_mode(config, comp.estimator)
    blocked_depth = config.blocked_depth_for(n)
    level = 0.5
    snap_level: list[float] = []
    in_contact = False
    n_gated = 0
    hit_obj = -1
    t0_wall = time.perf_counter()

    for k in range(steps):
        t_step = time.perf_counter()
        t = k * dt
        # measurement at the true position; the loop sees a noisy position (odometry error)
        p_true = x[:n]
        phi_here = float(scene.sdf(p_true[None])[0])
        p_seen = p_true + (rng.normal(0.0, config.position_noise, n) if config.position_noise > 0 else 0.0)
        y = comp.sensor.measure(phi_here, rng)
        T_x[k], T_pos[k] = x, p_seen
        T_contact[k] = in_contact or phi_here <= comp.sensor.tolerance
        if T_contact[k]:
            hit_obj = int(scene.object_index(p_true[None])[0])
            T_hit[k] = hit_obj
            if detection[hit_obj] is None:
                detection[hit_obj] = t
        T_y[k] = -1 if y is None else y
        if y is not None:
            if y == 1 and config.gate_contacts and not in_contact:
                n_gated += 1  # a contact reading while the motion was free: a false positive
            else:
                new_X.append(p_seen)
                new_y.append(y)
            if y == 1 and in_contact:
                surface_X.append(p_seen)
                surface_tg[tg.cell_index(p_seen[None])[0]] += 1.0
        memory.add(p_seen, dt)

        if k % config.estimator_every == 0 and new_X:
            t_e = time.perf_counter()
            batch_X, batch_y = np.array(new_X), np.array(new_y, dtype=np.int8)
            comp.estimator.partial_fit(batch_X, batch_y)
            seen_tg += _cell_counts(tg, batch_X)
            if hits is not None:
                hits.add(batch_X[batch_y == 1])
            fed_X.append(batch_X)
            fed_y.append(batch_y)
            new_X, new_y = [], []
            if comp.estimator.fitted_:
                # one grid evaluation per update: the solid and the target reuse the posterior
                proba = comp.estimator.grid_proba(tg)
                level = _level(mode, proba, surface_tg)
                solid = shape_mask(proba, level)
                rho = None if hits is None else hits.rho
                target = posterior_target(comp.estimator.target(tg, proba), solid, tg, config.target, rho)
            else:
                proba, solid, target = None, empty_solid, uniform
            phi_k = basis.coefficients(target, tg)
            est_ms.append((time.perf_counter() - t_e) * 1e3)
            est_t.append(t)

        if k % snap_every == 0 or k == steps - 1:
            P = proba if proba is not None else np.zeros(tg.shape)
            # the estimate changes only at updates; the reported one needs evidence nearby
            mask = solid if proba is None else _reported(comp.estimator, solid, level, seen_tg, tg)
            g, i = _snapshot_metrics(mask, true_tg, tg)
            snap_t.append(t)
            snap_P.append(P.astype(np.float32))
            snap_mask.append(mask)
            snap_gamma.append(g)
            snap_iou.append(i)
            snap_level.append(level)
            snap_erg.append(memory.metric(phi_k))

        t_c = time.perf_counter()
        obs = Observation(t, np.concatenate([p_seen, x[n:]]), memory, phi_k, tg, target, proba)
        u = np.asarray(comp.controller.act(obs), dtype=float)
        ctrl_ms[k] = (time.perf_counter() - t_c) * 1e3
        if not np.all(np.isfinite(u)):
            raise FloatingPointError(f"controller returned a non-finite control {u} at t={t:.2f}s")
        T_u[k] = u
        x_new = dyn.step(x, u, dt)
        res = comp.contact.resolve(x[:n], x_new[:n], x_new[n:], phi_old=phi_here)
        if res.contact and blocked_depth > 0 and res.normal is not None and res.normal.any():
            # blocked motion: the probe was stopped, so the space just behind the surface it
            # pushed against is solid (along the inward normal: along the motion a grazing
            # hit near a corner would point back out of the object)
            new_X.append(res.p - blocked_depth * res.normal + (p_seen - p_true))
            new_y.append(1)
        x = np.concatenate([res.p, res.v])
        in_contact = res.contact
        step_ms[k] = (time.perf_counter() - t_step) * 1e3
        if progress is not None and (k % 100 == 0 or k == steps - 1):
            progress(k + 1, steps)

    wall = time.perf_counter() - t0_wall
    arrays = {
        "t": np.arange(steps) * dt,
        "x": T_x,
        "u": T_u,
        "y": T_y,
        "contact": T_contact,
        "sample_pos": T_pos,
        "object_hit": T_hit,
        "snap_t": np.array(snap_t),
        "snap_P": np.array(snap_P),
        "snap_mask": np.array(snap_mask),
        "snap_gamma": np.array(snap_gamma),
        "snap_iou": np.array(snap_iou),
        "snap_level": np.array(snap_level),
        "ergodic": np.array(snap_erg),
        "est_ms": np.array(est_ms),
        "est_t": np.array(est_t),
        "step_ms": step_ms,
        "train_X": np.concatenate(fed_X) if fed_X else np.empty((0, n)),
        "train_y": np.concatenate(fed_y) if fed_y else np.empty(0, dtype=np.int8),
        "surface_X": np.array(surface_X).reshape(-1, n),
        "ctrl_ms": ctrl_ms,
    }
    eg = comp.eval_grid
    fitted = comp.estimator.fitted_
    P_eval = comp.estimator.grid_proba(eg) if fitted else np.zeros(eg.shape)
    est_level = _level(mode, P_eval, _cell_counts(eg, arrays["surface_X"]))
    arrays["est_P"] = P_eval.astype(np.float32)
    arrays["est_level"] = np.array(est_level)
    if fitted:
        seen_eg = _cell_counts(eg, arrays["train_X"])
        arrays["est_mask"] = _reported(comp.estimator, shape_mask(P_eval, est_level), est_level, seen_eg, eg)
    else:
        arrays["est_mask"] = np.zeros(eg.shape, dtype=bool)
    cfg = {
        "version": __version__,
        "seed": seed,
        "scene": scene.to_dict(),
        "run": config.to_dict(),
        "target_grid": list(tg.shape),
        "eval_grid": list(eg.shape),
    }
    result = RunResult(arrays, cfg)
    result.metrics = compute_metrics(result, scene, eg, detection, memory.metric(phi_k), wall)
    result.metrics["n_gated_contacts"] = n_gated
    result.metrics["estimate_level"] = est_level
    return result


def _level(mode: str | float, proba: GridValues, surface_counts: np.ndarray) -> float:
    """The posterior level of the estimated solid (``mode`` from :func:`level_mode`)."""
    if mode == "contacts":
        return contact_level(proba, surface_counts)
    return float(mode)


def _reported(estimator: Estimator, solid: np.ndarray, level: float, seen: np.ndarray, grid: Grid) -> np.ndarray:
    """The reported estimate from the solid ``{P >= level}``: kept within two kernel widths of
    the samples when the grid SVM's posterior far from all data reaches the level (see
    :func:`ergoprobe.estimate.base.within_reach`), else ``solid`` itself. The target keeps the
    plain solid, so the loop does not depend on it."""
    if isinstance(estimator, FastSVM) and estimator.prior_proba_ >= level:
        return within_reach(solid, seen, grid, 2.0 * estimator.sigma)
    return solid


def _cell_counts(grid: Grid, X: np.ndarray) -> np.ndarray:
    """``(grid.size,)`` number of the points ``X`` ``(m, n)`` in each cell."""
    return np.bincount(grid.cell_index(X), minlength=grid.size).astype(float)


def level_mode(config: RunConfig, estimator: Estimator) -> str | float:
    """``RunConfig.estimate_level`` with ``"auto"`` resolved: ``"contacts"`` for the grid SVM,
    0.5 for every other estimator.

    Measured on the disc at 30 s: the grid SVM's posterior at the surface contacts is about
    0.2, so the anchored level removes its shrinkage (area error 5.3 % -> 0.9 %). The paper's
    SVM (5-fold Platt) already has ``P >= 0.5`` there, and the GP's posterior far from data
    lies above the anchored level, so anchoring it would fill the unexplored workspace.
    """
    if config.estimate_level == "auto":
        return "contacts" if isinstance(estimator, FastSVM) else 0.5
    return config.estimate_level


def compute_metrics(
    result: RunResult,
    scene: Scene,
    eval_grid: Grid,
    detection: list[float | None],
    ergodic_final: float,
    wall_s: float,
) -> dict[str, Any]:
    """The metrics of ``metrics.json`` (see the README for each key)."""
    a = result.arrays
    est = a["est_mask"]
    sdf_each = scene.sdf_each(eval_grid.points)
    true = (sdf_each.min(axis=0) <= 0).reshape(eval_grid.shape)
    m: dict[str, Any] = shape_metrics(est, true, eval_grid)
    if scene.dim == 3:
        m.update(metrics_3d(scene.objects, est, true, a["est_P"], eval_grid, m))
    m["per_object"] = per_object_metrics(est, sdf_each, eval_grid)
    m["detection_times"] = detection
    m["all_detected"] = all(d is not None for d in detection)
    m["time_all_detected"] = max(detection) if m["all_detected"] else None  # type: ignore[type-var]
    m["n_objects"] = len(scene.objects)
    m["n_detected"] = sum(d is not None for d in detection)
    m["fraction_outside_domain"] = fraction_outside(a["x"][:, : scene.dim], scene.bounds)
    m["coverage"] = coverage(a["x"][:, : scene.dim], scene.bounds)
    m["n_samples"] = int(np.count_nonzero(a["y"] >= 0))
    m["n_contacts"] = int(np.count_nonzero(a["y"] == 1))
    m["sim_time_s"] = float(len(a["t"]) * (a["t"][1] - a["t"][0])) if len(a["t"]) > 1 else 0.0
    m["wall_time_s"] = wall_s
    m["ergodic_metric_final"] = ergodic_final
    m["estimator_update_ms_median"] = float(np.median(a["est_ms"])) if len(a["est_ms"]) else 0.0
    m["control_step_ms_median"] = float(np.median(a["ctrl_ms"]))
    first = [d for d in detection if d is not None]
    m["first_contact_s"] = min(first) if first else None
    return m
