"""``ergoprobe bench``: speed of the eSAC step, the estimator update and whole runs.

Every fast path is timed beside its in-repo reference in the same process, so each speed-up
is a ratio taken in one run on the same (shared, noisy) machine: the eSAC reference is the
straightforward loop over the horizon (``ESACConfig(fast=False)``), the estimator reference is
``svm-paper`` (scikit-learn's ``SVC`` + 5-fold sigmoid calibration refitted on every raw
sample). All timings run with one BLAS thread, like the closed loop.

The JSON keys are an interface (other tools read them): ``esac_step_ms``,
``esac_step_ms_reference``, ``estimator_update_ms``, ``estimator_update_ms_paper``, ``iou``,
``iou_paper``, ``run_wall_s``; see ``benchmarks/README.md``.
"""

from __future__ import annotations

import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ergoprobe import __version__
from ergoprobe.basis import FourierBasis
from ergoprobe.config import RunConfig
from ergoprobe.control.base import Observation
from ergoprobe.control.esac import ESAC, ESACConfig
from ergoprobe.dynamics import DoubleIntegrator
from ergoprobe.ergodic import ErgodicMemory
from ergoprobe.errors import ConfigError
from ergoprobe.estimate import FastSVM, PaperSVM, estimate_mask, normalize_density
from ergoprobe.grid import Grid
from ergoprobe.metrics import iou as iou_of
from ergoprobe.world.scene import load_scene

#: ``esac_step_ms`` keys: (dimension, coefficients per axis); "2d_100" is 10 x 10.
ESAC_CASES = {"2d_25": (2, 5), "2d_100": (2, 10), "2d_400": (2, 20), "3d_125": (3, 5), "3d_1000": (3, 10)}
#: ``estimator_update_ms`` keys: (raw samples, noisy).
ESTIMATOR_CASES = {"clean_1000": (1000, False), "clean_8000": (8000, False), "noisy_8000": (8000, True)}


@dataclass(frozen=True)
class BenchConfig:
    """How much to measure.

    Attributes
    ----------
    quick
        Fewer repetitions, no reference run of a whole 30 s loop, no simulated hour.
    esac_reps, esac_reps_reference
        Control steps timed per case (fast, reference).
    updates
        Streaming updates timed per estimator case.
    paper_reps
        ``svm-paper`` refits timed per case.
    hour
        Simulate one hour (``run_wall_s["hour_*"]``).
    """

    quick: bool = False
    esac_reps: int = 400
    esac_reps_reference: int = 40
    updates: int = 20
    paper_reps: int = 3
    hour: bool = True

    @classmethod
    def make(cls, quick: bool) -> BenchConfig:
        """The default full or quick configuration."""
        if quick:
            return cls(quick=True, esac_reps=200, esac_reps_reference=15, updates=10, paper_reps=1, hour=False)
        return cls()


def _median_ms(fn: Callable[[], Any], reps: int) -> float:
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


# -- eSAC -------------------------------------------------------------------------------------------
def esac_case(n: int, K: int, fast: bool, reps: int, seed: int = 0) -> float:
    """Median ms of one eSAC control step (prediction, adjoint, action), horizon 80 points.

    The memory holds 10 s of a random walk and the target is a smooth random density, so the
    numbers are those of a run in progress.
    """
    rng = np.random.default_rng(seed)
    bounds = np.array([[0.0, 1.0]] * n)
    basis = FourierBasis(bounds, K)
    grid = Grid.regular(bounds, 32 if n == 3 else 100)
    target = normalize_density(1.0 + rng.random(grid.shape), grid)
    phi_k = basis.coefficients(target, grid)
    memory = ErgodicMemory(basis)
    walk = 0.5 + np.cumsum(rng.normal(0.0, 0.01, (1000, n)), axis=0)
    memory.add(np.clip(walk, 0.05, 0.95), 0.01)
    esac = ESAC(DoubleIntegrator(n), basis, ESACConfig(fast=fast), dt=RunConfig().dt)
    states = [np.concatenate([rng.uniform(0.2, 0.8, n), rng.normal(0.0, 0.3, n)]) for _ in range(16)]
    obs = [Observation(10.0, x, memory, phi_k, grid, target) for x in states]
    i = iter(range(10**9))
    return _median_ms(lambda: esac.act(obs[next(i) % len(obs)]), reps)


def esac_team_case(n: int, K: int, bodies: int, reps: int, seed: int = 0) -> float:
    """Median ms of one centralized eSAC step of ``bodies`` probes (:class:`TeamESAC`), the
    memory and target as in :func:`esac_case`, the probes spread apart."""
    from ergoprobe.control.team import TeamESAC
    from ergoprobe.worlds.team import TeamDynamics

    rng = np.random.default_rng(seed)
    bounds = np.array([[0.0, 1.0]] * n)
    basis = FourierBasis(bounds, K)
    grid = Grid.regular(bounds, 32 if n == 3 else 100)
    phi_k = basis.coefficients(normalize_density(1.0 + rng.random(grid.shape), grid), grid)
    memory = ErgodicMemory(basis)
    memory.add(np.clip(0.5 + np.cumsum(rng.normal(0.0, 0.01, (1000 * bodies, n)), axis=0), 0.05, 0.95), 0.01)
    dyn = TeamDynamics(n, bodies, np.zeros((1, n)), radius=0.01)
    team = TeamESAC(dyn, basis, ESACConfig(), dt=RunConfig().dt, spacing=dyn.spacing, separation_weight=500.0)
    body = [np.r_[rng.uniform(0.2, 0.8, n), rng.normal(0.0, 0.3, n)] for _ in range(16 * bodies)]
    states = [np.concatenate(body[j * bodies : (j + 1) * bodies]) for j in range(16)]
    obs = [Observation(10.0, x, memory, phi_k, grid, phi_k) for x in states]
    i = iter(range(10**9))
    return _median_ms(lambda: team.act(obs[next(i) % len(obs)]), reps)


# -- estimator --------------------------------------------------------------------------------------
def sample_sets(n_max: int = 8000, flip: float = 0.03) -> dict[bool, tuple[np.ndarray, np.ndarray]]:
    """Raw samples of a closed-loop run on the square, ``(X, y)`` with ``n_max`` samples in the
    order the probe took them (``False``), and the same with a share ``flip`` of the labels
    flipped, the sensor noise of the paper's reference estimator measurements (``True``)."""
    from ergoprobe.sim import simulate

    cfg = RunConfig(duration=1.2 * n_max / 100.0, snapshot_every=5.0)
    a = simulate(load_scene("square"), cfg, seed=0).arrays
    X, y = a["train_X"][:n_max], a["train_y"][:n_max]
    flips = np.random.default_rng(1).random(len(y)) < flip
    return {False: (X, y), True: (X, np.where(flips, 1 - y, y).astype(y.dtype))}


def estimator_case(X: np.ndarray, y: np.ndarray, updates: int, paper_reps: int) -> tuple[float, float, float, float]:
    """``(fast ms, paper ms, fast IoU, paper IoU)`` at ``len(X)`` samples on the square.

    Fast: the samples stream in by tens (the closed loop's 10 Hz batches); the last
    ``updates`` updates (``partial_fit`` of ten samples, the posterior on the 100 x 100 target
    grid, the target) are timed. Paper: ``fit`` on all samples plus ``predict_proba`` on the grid,
    as it does at every update. IoU of ``{P >= 0.5}`` on the 200 x 200 evaluation grid.
    """
    scene = load_scene("square")
    tg = Grid.regular(scene.bounds, 100)
    eg = Grid.regular(scene.bounds, 200)
    true = (scene.sdf(eg.points) <= 0).reshape(eg.shape)
    m = len(X)
    head = m - 10 * updates
    fast = FastSVM(bounds=scene.bounds)
    for j in range(0, head, 10):
        fast.partial_fit(X[j : j + 10], y[j : j + 10])
    times = []
    for j in range(head, m, 10):
        t = time.perf_counter()
        fast.partial_fit(X[j : j + 10], y[j : j + 10])
        fast.target(tg, fast.grid_proba(tg))
        times.append(time.perf_counter() - t)
    paper = PaperSVM()

    def paper_update() -> None:
        paper.fit(X, y)
        paper.target(tg, paper.grid_proba(tg))

    t_paper = _median_ms(paper_update, paper_reps)
    return (
        1e3 * statistics.median(times),
        t_paper,
        iou_of(estimate_mask(fast, eg), true),
        iou_of(estimate_mask(paper, eg), true),
    )


# -- whole runs ---------------------------------------------------------------------------------------
def _timed_square(cfg: RunConfig) -> tuple[float, Any, dict[str, float]]:
    """Wall seconds of the square under ``cfg`` (seed 0), its result, and where the loop's
    time went: controller, estimator, the rest of each tick (world and loop), after the loop."""
    from ergoprobe.sim import simulate

    t = time.perf_counter()
    r = simulate(load_scene("square"), cfg, seed=0)
    wall = time.perf_counter() - t
    a = r.arrays
    est, ctrl, steps = float(a["est_ms"].sum()) / 1e3, float(a["ctrl_ms"].sum()) / 1e3, float(a["step_ms"].sum()) / 1e3
    parts = {
        "controller_s": ctrl,
        "estimator_s": est,
        "world_and_loop_s": steps - est - ctrl,
        "final_evaluation_s": wall - steps,
    }
    return wall, r, parts


def run_square(reference: bool = False, duration: float = 30.0) -> tuple[float, dict[str, float]]:
    """Wall seconds of the default run (square, 30 s, seed 0) and where the time went."""
    cfg = RunConfig(duration=duration)
    if reference:
        cfg = cfg.replace(estimator="svm-paper", esac=ESACConfig(fast=False))
    wall, r, parts = _timed_square(cfg)
    return wall, {**parts, "iou": float(r.metrics["iou"])}


def run_arm() -> tuple[float, dict[str, float]] | None:
    """Wall seconds of the square on the simulated arm (60 s, seed 0), where the time went,
    and the same run's wall seconds with the estimator in the loop (``estimator_lag = 0``);
    ``None`` without MuJoCo."""
    try:
        from ergoprobe.worlds.arm.world import import_mujoco

        import_mujoco()
    except ConfigError:
        return None
    wall, r, parts = _timed_square(RunConfig(world="arm", duration=60.0))
    sync_wall, _, _ = _timed_square(RunConfig(world="arm", duration=60.0, estimator_lag=0.0))
    return wall, {
        # the estimator's updates ran beside the loop (the arm's estimator_lag): the loop's
        # own time is the world's and the loop's, including any wait for an update
        "arm_world_and_loop_s": parts["world_and_loop_s"] + parts["estimator_s"],
        "controller_s": parts["controller_s"],
        "estimator_beside_s": parts["estimator_s"],
        "real_time_factor": float(r.metrics["real_time_factor"]),
        "area_error": float(r.metrics["area_error"]),
        "wall_s_estimator_in_the_loop": sync_wall,
    }


def run_hour() -> tuple[float, float]:
    """Mean ms per control step (step + amortised estimator update) in the first and the last
    simulated minute of one simulated hour on the square."""
    from ergoprobe.sim import simulate

    cfg = RunConfig(duration=3600.0, snapshot_every=60.0)
    a = simulate(load_scene("square"), cfg, seed=0).arrays
    per_minute = int(round(60.0 / cfg.dt))
    step = a["step_ms"]
    return float(step[:per_minute].mean()), float(step[-per_minute:].mean())


# -- all ----------------------------------------------------------------------------------------------
def run_bench(config: BenchConfig, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Measure everything; returns the JSON mapping."""
    from threadpoolctl import threadpool_limits

    out: dict[str, Any] = {
        "version": __version__,
        "quick": config.quick,
        "machine": {"python": platform.python_version(), "processor": platform.machine(), "system": platform.system()},
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    t0 = time.perf_counter()
    with threadpool_limits(limits=1, user_api="blas"):
        out["esac_step_ms"], out["esac_step_ms_reference"] = {}, {}
        for key, (n, K) in ESAC_CASES.items():
            out["esac_step_ms"][key] = esac_case(n, K, True, config.esac_reps)
            out["esac_step_ms_reference"][key] = esac_case(n, K, False, config.esac_reps_reference)
            log(f"esac {key}: {out['esac_step_ms'][key]:.4f} ms (reference {out['esac_step_ms_reference'][key]:.3f})")
        out["esac_step_ms"]["2d_100_x4"] = esac_team_case(2, 10, 4, config.esac_reps)  # a team of 4 probes
        log(f"esac 2d_100_x4 (4 probes): {out['esac_step_ms']['2d_100_x4']:.4f} ms")
        log("estimator: simulating the sample sets ...")
        sets = sample_sets(max(m for m, _ in ESTIMATOR_CASES.values()))
        for name in ("estimator_update_ms", "estimator_update_ms_paper", "iou", "iou_paper"):
            out[name] = {}
        for key, (m, noisy) in ESTIMATOR_CASES.items():
            X, y = sets[noisy]
            f_ms, p_ms, f_iou, p_iou = estimator_case(X[:m], y[:m], config.updates, config.paper_reps)
            out["estimator_update_ms"][key] = f_ms
            out["estimator_update_ms_paper"][key] = p_ms
            log(f"estimator {key}: {f_ms:.2f} ms (paper {p_ms:.1f} ms)")
            if m == 8000:
                out["iou"][key], out["iou_paper"][key] = f_iou, p_iou
        wall, parts = run_square()
        out["run_wall_s"] = {"square_30s": wall}
        out["run_breakdown_s"] = parts
        log(f"run square 30 s: {wall:.2f} s wall")
        if not config.quick:
            ref_wall, ref_parts = run_square(reference=True)
            out["run_wall_s_reference"] = {"square_30s": ref_wall}
            out["run_breakdown_s_reference"] = ref_parts
            log(f"run square 30 s, reference paths: {ref_wall:.1f} s wall")
        if not config.quick:
            _bench_arm(out, log)
        if config.hour:
            log("simulating one hour ...")
            first, last = run_hour()
            out["run_wall_s"]["hour_first_min_step_ms"] = first
            out["run_wall_s"]["hour_last_min_step_ms"] = last
    out["ratios"] = ratios(out)
    out["bench_wall_s"] = time.perf_counter() - t0
    return out


def _bench_arm(out: dict[str, Any], log: Callable[[str], None]) -> None:
    """The arm's 60 s square beside the point probe's 60 s square, in the same session."""
    arm = run_arm()
    if arm is None:
        log("arm square 60 s: skipped (needs MuJoCo: pip install 'ergoprobe[arm]')")
        return
    point, _ = run_square(duration=60.0)
    out["run_wall_s"]["arm_square_60s"], out["run_breakdown_s_arm"] = arm
    out["run_wall_s"]["point_square_60s"] = point
    sync = arm[1]["wall_s_estimator_in_the_loop"]
    log(
        f"run square 60 s on the arm: {arm[0]:.1f} s wall ({sync:.1f} s with the estimator in the"
        f" loop; point probe {point:.1f} s)"
    )


def ratios(res: dict[str, Any]) -> dict[str, float]:
    """Speed-ups (reference / fast) and the hour's drift (last / first minute)."""
    r: dict[str, float] = {}
    for key, v in res.get("esac_step_ms", {}).items():
        if key in res.get("esac_step_ms_reference", {}):  # a team step has no reference path
            r[f"esac_{key}"] = res["esac_step_ms_reference"][key] / v
    if "2d_100_x4" in res.get("esac_step_ms", {}):
        r["esac_2d_100_x4_over_2d_100"] = res["esac_step_ms"]["2d_100_x4"] / res["esac_step_ms"]["2d_100"]
    for key, v in res.get("estimator_update_ms", {}).items():
        r[f"estimator_{key}"] = res["estimator_update_ms_paper"][key] / v
    w = res.get("run_wall_s", {})
    if "run_wall_s_reference" in res:
        r["run_square_30s"] = res["run_wall_s_reference"]["square_30s"] / w["square_30s"]
    if "arm_square_60s" in w:
        r["arm_over_point_square_60s"] = w["arm_square_60s"] / w["point_square_60s"]
    if "hour_first_min_step_ms" in w:
        r["hour_last_over_first"] = w["hour_last_min_step_ms"] / w["hour_first_min_step_ms"]
    return r


TARGETS = {
    ("esac_step_ms", "2d_100"): ("<=", 0.1),
    ("esac_step_ms", "3d_1000"): ("<=", 1.0),
    ("ratios", "esac_2d_100_x4_over_2d_100"): ("<=", 4.5),
    ("estimator_update_ms", "clean_8000"): ("<=", 10.0),
    ("estimator_update_ms", "noisy_8000"): ("<=", 20.0),
    ("ratios", "estimator_clean_8000"): (">=", 30.0),
    ("ratios", "estimator_noisy_8000"): (">=", 30.0),
    ("run_wall_s", "square_30s"): ("<=", 2.0),
    ("run_wall_s", "arm_square_60s"): ("<=", 20.0),
    ("ratios", "hour_last_over_first"): ("<=", 1.25),
}


def table(res: dict[str, Any]) -> str:
    """The results as a Markdown table (with the targets of the performance issue)."""
    rows = ["| figure | case | fast | reference | ratio |", "|---|---|---|---|---|"]
    for key in res.get("esac_step_ms", {}):
        f, ref = res["esac_step_ms"][key], res.get("esac_step_ms_reference", {}).get(key)
        tail = f"{ref:.3f} | {ref / f:.0f}x" if ref else " | "  # a team step has no reference path
        rows.append(f"| eSAC step (ms) | {key} | {f:.4f} | {tail} |")
    for key in res.get("estimator_update_ms", {}):
        f, ref = res["estimator_update_ms"][key], res["estimator_update_ms_paper"][key]
        rows.append(f"| estimator update (ms) | {key} | {f:.2f} | {ref:.1f} | {ref / f:.0f}x |")
    for key in res.get("iou", {}):
        rows.append(f"| IoU | {key} | {res['iou'][key]:.3f} | {res['iou_paper'][key]:.3f} | |")
    w = res.get("run_wall_s", {})
    if "square_30s" in w:
        ref = res.get("run_wall_s_reference", {}).get("square_30s")
        tail = f"{ref:.1f} | {ref / w['square_30s']:.0f}x" if ref else " | "
        rows.append(f"| run wall (s) | square 30 s | {w['square_30s']:.2f} | {tail} |")
    if "arm_square_60s" in w:
        a, p = w["arm_square_60s"], w["point_square_60s"]
        rows.append(f"| run wall (s) | square 60 s: arm / point probe | {a:.1f} | {p:.1f} | {a / p:.1f}x |")
        sync = res.get("run_breakdown_s_arm", {}).get("wall_s_estimator_in_the_loop")
        if sync:
            rows.append(f"| run wall (s) | arm square 60 s: update beside / in the loop | {a:.1f} | {sync:.1f} | |")
    if "hour_first_min_step_ms" in w:
        a, b = w["hour_first_min_step_ms"], w["hour_last_min_step_ms"]
        rows.append(f"| step ms, simulated hour | first / last minute | {a:.3f} / {b:.3f} | | {b / a:.2f} |")
    checks = []
    for (group, key), (op, thr) in TARGETS.items():
        v = res.get(group, {}).get(key)
        if v is None:
            continue
        ok = v <= thr if op == "<=" else v >= thr
        checks.append(f"- `{group}[{key}]` = {v:.4g} {op} {thr:g}: {'met' if ok else 'NOT met'}")
    return "\n".join(rows) + "\n\nTargets:\n" + "\n".join(checks) + "\n"
