"""``ergoprobe bench``: speed of the eSAC step, the estimator update and whole runs.

Every fast path is timed beside its in-repo reference in the same process, so each speed-up
is a ratio taken in one run on the same (shared, noisy) machine: the eSAC reference is the
straightforward loop over the horizon (``ESACConfig(fast=False)``), the estimator reference is
``svm-paper`` (scikit-learn's ``SVC`` + 5-fold sigmoid calibration refitted on every raw
sample); the 3D update's reference is today's straightforward path (the feature map on every
training cell, 10 CG steps, 28 feature columns per axis: ``svm.operator = "grid"``,
``svm.cg_steps_3d = None``, ``svm.rank_tol_3d = None``). All
timings run with one BLAS thread, like the closed loop.

The JSON keys are an interface (other tools read them): ``esac_step_ms``,
``esac_step_ms_reference``, ``estimator_update_ms``, ``estimator_update_ms_paper``,
``estimator_update_ms_reference`` (3D), ``iou``, ``iou_paper``, ``run_wall_s``,
``run_wall_s_reference``; see ``benchmarks/README.md``.
"""

from __future__ import annotations

import contextlib
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ergoprobe import __version__
from ergoprobe.basis import FourierBasis
from ergoprobe.budget import MAX_SNAPSHOTS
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
#: The 3D case: the torus run of this many seconds (``estimator_update_ms["torus_40s"]``, ``run_wall_s``).
TORUS_S = 40.0


@dataclass(frozen=True)
class BenchConfig:
    """How much to measure.

    Attributes
    ----------
    quick
        Fewer repetitions, no reference run of a whole 30 s loop, no simulated hour (its
        memory is then extrapolated from short runs, :func:`memory_hour`).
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
def _timed_square(cfg: RunConfig, scene: str = "square") -> tuple[float, Any, dict[str, float]]:
    """Wall seconds of ``scene`` (the square) under ``cfg`` (seed 0), its result, and where the
    loop's time went: controller, estimator, the rest of each tick (world and loop), after the loop."""
    from ergoprobe.sim import simulate

    t = time.perf_counter()
    r = simulate(load_scene(scene), cfg, seed=0)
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
    """Wall seconds of the square on the simulated arm (60 s, seed 0) and where the time
    went; ``None`` without MuJoCo."""
    try:
        from ergoprobe.worlds.arm.world import import_mujoco

        import_mujoco()
    except ConfigError:
        return None
    wall, r, parts = _timed_square(RunConfig(world="arm", duration=60.0))
    return wall, {
        "arm_world_s": parts["world_and_loop_s"],
        "controller_s": parts["controller_s"],
        "estimator_s": parts["estimator_s"],
        "real_time_factor": float(r.metrics["real_time_factor"]),
        "area_error": float(r.metrics["area_error"]),
    }


def torus_config(reference: bool) -> RunConfig:
    """The torus run of the bench: today's defaults, or the 3D update's reference path."""
    cfg = RunConfig(duration=TORUS_S)
    if reference:
        cfg = cfg.replace(svm=replace(cfg.svm, operator="grid", cg_steps_3d=None, rank_tol_3d=None))
    return cfg


def run_torus(reference: bool = False) -> tuple[float, Any, dict[str, float]]:
    """Wall seconds of the 40 s torus run (seed 0), its result and where the time went."""
    wall, r, parts = _timed_square(torus_config(reference), scene="torus")
    return wall, r, {**parts, "volume_iou": float(r.metrics["volume_iou"])}


def estimator_torus(X: np.ndarray, y: np.ndarray, updates: int) -> tuple[float, float, float]:
    """``(ms, reference ms, mean |P - P_reference|)`` of the 3D update on a torus run's samples.

    The samples (those the run's estimator received, in order) stream in by tens; the last
    ``updates`` updates (``partial_fit``, the posterior on the 32^3 target grid, the target)
    are timed, for the default 3D update and for the reference path, which see the same samples.
    """
    from ergoprobe.registry import ESTIMATORS

    scene = load_scene("torus")
    tg = Grid.regular(scene.bounds, RunConfig().target_cells_3d)
    out = []
    for reference in (False, True):
        cfg = torus_config(reference)
        est = ESTIMATORS.get(cfg.estimator).factory(scene.bounds, cfg)
        head = len(X) - 10 * updates
        for j in range(0, head, 10):
            est.partial_fit(X[j : j + 10], y[j : j + 10])
        times = []
        for j in range(head, len(X), 10):
            t = time.perf_counter()
            est.partial_fit(X[j : j + 10], y[j : j + 10])
            P = est.target(tg, est.grid_proba(tg))
            times.append(time.perf_counter() - t)
        out.append((1e3 * statistics.median(times), P))
    return out[0][0], out[1][0], float(np.abs(out[0][1] - out[1][1]).mean())


def run_hour() -> tuple[float, float]:
    """Mean ms per control step (step + amortised estimator update) in the first and the last
    simulated minute of one simulated hour on the square."""
    res = memory_case(3600.0)
    return res["first_min_step_ms"], res["last_min_step_ms"]


#: One simulated hour may hold at most this much resident memory, and its ``result.npz`` at
#: most this many bytes (``memory_*`` keys of the bench).
HOUR_RSS_MB, HOUR_NPZ_MB = 200.0, 100.0
#: The runs ``ergoprobe bench --quick`` extrapolates the hour's memory from (seconds).
QUICK_MEMORY_RUNS = (15.0, 30.0, 60.0)

_CHILD = (
    "import json, sys; from ergoprobe.bench import _memory_child;"
    " print(json.dumps(_memory_child(float(sys.argv[1]), float(sys.argv[2]))))"
)


def growing_bytes(arrays: dict[str, np.ndarray], ticks: int) -> int:
    """Bytes of a run's arrays that grow with its length: those with one row per tick and the
    per-sample and per-update ones (``train_*``, ``surface_X``, ``est_t``, ``est_ms``), each
    buffer counted once and whole (a view of another array, e.g. ``sample_pos`` of ``x``,
    adds nothing; a growing buffer counts with its room ahead)."""
    owners: dict[int, int] = {}
    for key, v in arrays.items():
        if key.startswith("snap_") or not (v.ndim and (len(v) == ticks or key in GROWING_KEYS)):
            continue
        base = v
        while isinstance(base.base, np.ndarray):
            base = base.base
        owners[id(base)] = max(owners.get(id(base), 0), int(base.nbytes))
    return sum(owners.values())


#: Arrays of a run, besides those with one row per tick, whose length grows with the run's.
GROWING_KEYS = ("train_X", "train_y", "surface_X", "est_t", "est_ms")


def _peak_rss_mb() -> float:
    """This process's peak resident memory (MB): Linux's ``VmHWM``, which starts anew at
    ``exec``, unlike ``ru_maxrss``, which keeps the forking parent's peak (a bench that has
    grown to 240 MB would make every child read at least that); ``ru_maxrss`` elsewhere."""
    import resource

    with contextlib.suppress(OSError):  # no /proc (not Linux): the portable figure below
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _memory_child(duration: float, snapshot_every: float = 0.5) -> dict[str, float]:
    """In a fresh process: the square for ``duration`` simulated seconds at the defaults
    (but ``snapshot_every``), saved; the peak resident memory (after imports and at the
    end), the size of ``result.npz`` and the bytes of the arrays that grow with the length
    (:func:`growing_bytes`)."""
    import tempfile
    from pathlib import Path

    from ergoprobe.sim import simulate

    scene = load_scene("square")
    base = _peak_rss_mb()
    res = simulate(scene, RunConfig(duration=duration, snapshot_every=snapshot_every), seed=0)
    with tempfile.TemporaryDirectory() as tmp:
        res.save(tmp)
        npz = (Path(tmp) / "result.npz").stat().st_size / 2**20
    per_minute = int(round(60.0 / 0.01))
    step = res.arrays["step_ms"]
    return {
        "duration_s": duration,
        "rss_after_imports_mb": base,
        "peak_rss_mb": _peak_rss_mb(),
        "npz_mb": npz,
        "growing_mb": growing_bytes(res.arrays, len(res.arrays["t"])) / 2**20,
        "snapshots": len(res.arrays["snap_t"]),
        "snapshot_mb": sum(v.nbytes for k, v in res.arrays.items() if k.startswith("snap_")) / 2**20,
        "first_min_step_ms": float(step[:per_minute].mean()),
        "last_min_step_ms": float(step[-per_minute:].mean()),
    }


def memory_case(duration: float, snapshot_every: float = 0.5) -> dict[str, float]:
    """:func:`_memory_child` in a subprocess (its peak memory is the run's alone)."""
    import json
    import subprocess
    import sys

    args = [sys.executable, "-c", _CHILD, repr(duration), repr(snapshot_every)]
    out = subprocess.run(args, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def memory_hour(durations: tuple[float, ...] | None) -> dict[str, float]:
    """Peak resident memory and ``result.npz`` size of one simulated hour: measured
    (``durations=None``), or extrapolated to 3600 s from runs of ``durations``.

    The short runs snapshot every 0.05 s, so that each is past the first thinning of its
    snapshots (:data:`ergoprobe.budget.MAX_SNAPSHOTS` periods, 12.8 s) and holds as many as
    the hour will. What still grows with the length is counted, not fitted: the bytes of the
    arrays that grow with it (:func:`growing_bytes`) per simulated second of the longest run,
    taken to 3600 s and added to that run's peak (a line through the peaks of short runs
    fits the allocator's noise: their peaks differ by a few MB). ``result.npz`` is the
    longest run's, its bytes per second taken to 3600 s. Both add, uncompressed, the
    snapshots the hour may hold beyond the longest run's (up to ``MAX_SNAPSHOTS``; twice for
    the resident memory: the run's end holds them as a list and stacked).
    """
    if durations is None:
        r = memory_case(3600.0)
        return {
            "memory_hour_rss_mb": r["peak_rss_mb"],
            "memory_hour_npz_mb": r["npz_mb"],
            "memory_hour_growing_mb": r["growing_mb"],
            "memory_method": 0.0,
        }
    rows = sorted((memory_case(d, snapshot_every=0.05) for d in durations), key=lambda r: r["duration_s"])
    short, longest = rows[0], rows[-1]
    d = longest["duration_s"]
    grow_per_s = longest["growing_mb"] / d
    # at the end the snapshots are held twice, as lists and stacked into the result's arrays
    more_snaps = (MAX_SNAPSHOTS - longest["snapshots"]) * longest["snapshot_mb"] / max(longest["snapshots"], 1)
    # the npz's growth per second: between the shortest and the longest run (both hold every snapshot)
    npz_per_s = max(0.0, (longest["npz_mb"] - short["npz_mb"]) / max(d - short["duration_s"], 1e-9))
    return {
        "memory_method": 1.0,
        "memory_hour_rss_mb": longest["peak_rss_mb"] + grow_per_s * (3600.0 - d) + 2 * more_snaps,
        "memory_hour_npz_mb": longest["npz_mb"] + npz_per_s * (3600.0 - d) + more_snaps,
        "memory_hour_growing_mb": grow_per_s * 3600.0,
        "memory_slope_rss_mb_per_s": grow_per_s,
        "memory_slope_npz_mb_per_s": npz_per_s,
    }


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
        _bench_torus(out, config, log)
        wall, parts = run_square()
        out["run_wall_s"]["square_30s"] = wall
        out["run_breakdown_s"] = parts
        log(f"run square 30 s: {wall:.2f} s wall")
        if not config.quick:
            ref_wall, ref_parts = run_square(reference=True)
            out["run_wall_s_reference"]["square_30s"] = ref_wall
            out["run_breakdown_s_reference"] = ref_parts
            log(f"run square 30 s, reference paths: {ref_wall:.1f} s wall")
        if not config.quick:
            _bench_arm(out, log)
        if config.hour:
            log("simulating one hour ...")
            hour = memory_case(3600.0)
            out["run_wall_s"]["hour_first_min_step_ms"] = hour["first_min_step_ms"]
            out["run_wall_s"]["hour_last_min_step_ms"] = hour["last_min_step_ms"]
            out["memory"] = {
                "memory_hour_rss_mb": hour["peak_rss_mb"],
                "memory_hour_npz_mb": hour["npz_mb"],
                "memory_hour_growing_mb": hour["growing_mb"],
                "memory_method": 0.0,
            }
        else:
            log("memory: runs of 15, 30 and 60 s, extrapolated to one hour ...")
            out["memory"] = memory_hour(QUICK_MEMORY_RUNS)
    out["ratios"] = ratios(out)
    out["bench_wall_s"] = time.perf_counter() - t0
    return out


def _bench_torus(out: dict[str, Any], config: BenchConfig, log: Callable[[str], None]) -> None:
    """The 3D update and the 40 s torus run, each beside the reference path in the same session
    (in quick mode too: the issue's targets are read beside it)."""
    wall, r, parts = run_torus()
    out["run_wall_s"], out["run_wall_s_reference"] = {"torus_40s": wall}, {}
    out["run_breakdown_s_torus"] = parts
    log(f"run torus 40 s: {wall:.2f} s wall, volume IoU {parts['volume_iou']:.3f}")
    ref_wall, _, ref_parts = run_torus(reference=True)
    out["run_wall_s_reference"]["torus_40s"] = ref_wall
    out["run_breakdown_s_torus_reference"] = ref_parts
    log(f"run torus 40 s, reference path: {ref_wall:.2f} s wall, volume IoU {ref_parts['volume_iou']:.3f}")
    a = r.arrays
    f_ms, ref_ms, dP = estimator_torus(np.asarray(a["train_X"]), np.asarray(a["train_y"]), config.updates)
    out["estimator_update_ms"]["torus_40s"] = f_ms
    out["estimator_update_ms_reference"] = {"torus_40s": ref_ms}
    out["estimator_torus_mean_dP"] = dP
    log(f"estimator torus_40s: {f_ms:.2f} ms (reference {ref_ms:.1f} ms, mean |dP| {dP:.4f})")


def _bench_arm(out: dict[str, Any], log: Callable[[str], None]) -> None:
    """The arm's 60 s square beside the point probe's 60 s square, in the same session."""
    arm = run_arm()
    if arm is None:
        log("arm square 60 s: skipped (needs MuJoCo: pip install 'ergoprobe[arm]')")
        return
    point, _ = run_square(duration=60.0)
    out["run_wall_s"]["arm_square_60s"], out["run_breakdown_s_arm"] = arm
    out["run_wall_s"]["point_square_60s"] = point
    log(f"run square 60 s on the arm: {arm[0]:.1f} s wall (point probe {point:.1f} s)")


def _reference_of(res: dict[str, Any], key: str) -> float:
    """The reference time of an estimator case: ``svm-paper`` in 2D, today's path in 3D."""
    paper = res.get("estimator_update_ms_paper", {})
    return paper[key] if key in paper else res["estimator_update_ms_reference"][key]


def ratios(res: dict[str, Any]) -> dict[str, float]:
    """Speed-ups (reference / fast) and the hour's drift (last / first minute)."""
    r: dict[str, float] = {}
    for key, v in res.get("esac_step_ms", {}).items():
        if key in res.get("esac_step_ms_reference", {}):  # a team step has no reference path
            r[f"esac_{key}"] = res["esac_step_ms_reference"][key] / v
    if "2d_100_x4" in res.get("esac_step_ms", {}):
        r["esac_2d_100_x4_over_2d_100"] = res["esac_step_ms"]["2d_100_x4"] / res["esac_step_ms"]["2d_100"]
    for key, v in res.get("estimator_update_ms", {}).items():
        r[f"estimator_{key}"] = _reference_of(res, key) / v
    w = res.get("run_wall_s", {})
    for key, ref in res.get("run_wall_s_reference", {}).items():
        r[f"run_{key}"] = ref / w[key]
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
    ("estimator_update_ms", "torus_40s"): ("<=", 5.0),
    ("run_wall_s", "torus_40s"): ("<=", 5.0),
    ("run_wall_s", "arm_square_60s"): ("<=", 20.0),
    ("ratios", "hour_last_over_first"): ("<=", 1.25),
    ("memory", "memory_hour_rss_mb"): ("<=", HOUR_RSS_MB),
    ("memory", "memory_hour_npz_mb"): ("<=", HOUR_NPZ_MB),
}


def table(res: dict[str, Any]) -> str:
    """The results as a Markdown table (with the targets of the performance issue)."""
    rows = ["| figure | case | fast | reference | ratio |", "|---|---|---|---|---|"]
    for key in res.get("esac_step_ms", {}):
        f, ref = res["esac_step_ms"][key], res.get("esac_step_ms_reference", {}).get(key)
        tail = f"{ref:.3f} | {ref / f:.0f}x" if ref else " | "  # a team step has no reference path
        rows.append(f"| eSAC step (ms) | {key} | {f:.4f} | {tail} |")
    for key in res.get("estimator_update_ms", {}):
        f, ref = res["estimator_update_ms"][key], _reference_of(res, key)
        rows.append(f"| estimator update (ms) | {key} | {f:.2f} | {ref:.1f} | {ref / f:.0f}x |")
    for key in res.get("iou", {}):
        rows.append(f"| IoU | {key} | {res['iou'][key]:.3f} | {res['iou_paper'][key]:.3f} | |")
    w = res.get("run_wall_s", {})
    for key, name in (("square_30s", "square 30 s"), ("torus_40s", "torus 40 s")):
        if key in w:
            ref = res.get("run_wall_s_reference", {}).get(key)
            tail = f"{ref:.1f} | {ref / w[key]:.1f}x" if ref else " | "
            rows.append(f"| run wall (s) | {name} | {w[key]:.2f} | {tail} |")
    if "arm_square_60s" in w:
        a, p = w["arm_square_60s"], w["point_square_60s"]
        rows.append(f"| run wall (s) | square 60 s: arm / point probe | {a:.1f} | {p:.1f} | {a / p:.1f}x |")
    if "hour_first_min_step_ms" in w:
        a, b = w["hour_first_min_step_ms"], w["hour_last_min_step_ms"]
        rows.append(f"| step ms, simulated hour | first / last minute | {a:.3f} / {b:.3f} | | {b / a:.2f} |")
    mem = res.get("memory", {})
    if "memory_hour_rss_mb" in mem:
        how = "measured" if not mem.get("memory_method") else "60 s run + counted growth"
        rows.append(f"| peak RSS (MB), simulated hour | {how} | {mem['memory_hour_rss_mb']:.0f} | | |")
        rows.append(f"| result.npz (MB), simulated hour | {how} | {mem['memory_hour_npz_mb']:.1f} | | |")
    checks = []
    for (group, key), (op, thr) in TARGETS.items():
        v = res.get(group, {}).get(key)
        if v is None:
            continue
        ok = v <= thr if op == "<=" else v >= thr
        checks.append(f"- `{group}[{key}]` = {v:.4g} {op} {thr:g}: {'met' if ok else 'NOT met'}")
    return "\n".join(rows) + "\n\nTargets:\n" + "\n".join(checks) + "\n"
