"""The paper's gEER-vs-eSAC comparison (Fig. e_greedy_esac), for any scene and controllers.

Trial ``i`` is run seed ``SEED_STRIDE seed + i`` from the start ``reproduce`` draws for that
run seed; the same starts (and run seeds) for every controller. Each finished (controller, trial) is
written atomically to ``DIR/trials/<controller>/trial-NNN.json`` (with its figure data in a
``.npz`` beside it) and skipped when the comparison runs again on the same ``DIR``; then
``trials.csv``, ``summary.json`` and ``fig_geer_vs_esac.png`` are written from all finished
trials. Trials run on :mod:`ergoprobe.executor` (local processes or a Dask cluster).
Depends on :mod:`ergoprobe.sim`; the figure on :mod:`ergoprobe.plot.compare`.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ergoprobe.config import RunConfig
from ergoprobe.errors import ConfigError
from ergoprobe.executor import ExecutorConfig, available_cores, check_scheduler, run_tasks
from ergoprobe.record import atomic_write_bytes, atomic_write_json
from ergoprobe.registry import CONTROLLERS
from ergoprobe.world.scene import Scene, load_scene, random_start

#: the paper's criterion: every object detected within this many seconds
DETECT_BY_S = 40.0
COLUMNS = (
    "controller",
    "trial",
    "seed",
    "start_x",
    "start_y",
    "n_detected",
    "all_detected",
    "time_all_detected",
    "iou",
    "area_error",
    "coverage",
)
FIGURE = "fig_geer_vs_esac.png"
#: positions kept for the figure: one in this many control periods
TRAJ_EVERY = 5


@dataclass(frozen=True)
class CompareConfig:
    """One comparison.

    Attributes
    ----------
    scene
        Built-in scene name or scene file.
    trials
        Number of random initial conditions.
    duration
        Simulated seconds per trial.
    controllers
        Controller names (see ``ergoprobe.registry.CONTROLLERS``).
    seed
        Seed of the initial conditions and of the trials' run seeds.
    jobs
        Worker processes; ``None`` for all cores.
    scheduler
        Dask scheduler (``tcp://HOST:PORT`` or ``local:N``) instead of local processes
        (:class:`ergoprobe.executor.ExecutorConfig`).
    out
        Result directory.
    run
        Every other run parameter (``duration`` and ``controller`` are set per trial).
    progress
        Show a progress bar.
    """

    scene: str = "multi"
    trials: int = 20
    duration: float = 80.0
    controllers: tuple[str, ...] = ("esac", "geer")
    seed: int = 0
    jobs: int | None = None
    scheduler: str | None = None
    out: Path = Path("runs/compare-multi")
    run: RunConfig = field(default_factory=RunConfig)
    progress: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "controllers", tuple(self.controllers))
        object.__setattr__(self, "out", Path(self.out))
        if isinstance(self.trials, bool) or not isinstance(self.trials, int) or self.trials < 1:
            raise ConfigError(f"must be a whole number >= 1, got {self.trials!r}", key="trials")
        if self.jobs is not None and (isinstance(self.jobs, bool) or not isinstance(self.jobs, int) or self.jobs < 1):
            raise ConfigError(f"must be a whole number >= 1, got {self.jobs!r}", key="jobs")
        if self.scheduler is not None:
            check_scheduler(self.scheduler)
        if not self.controllers:
            raise ConfigError("name at least one controller", key="controllers")
        for name in self.controllers:
            if name not in CONTROLLERS.names():
                allowed = ", ".join(CONTROLLERS.names())
                raise ConfigError(f"unknown controller {name!r}; allowed: {allowed}", key="controllers")
        if len(set(self.controllers)) != len(self.controllers):
            raise ConfigError(f"a controller is named twice: {','.join(self.controllers)}", key="controllers")
        self.run.replace(duration=self.duration)  # validates the duration


@dataclass
class CompareResult:
    """What :func:`run` produced.

    Attributes
    ----------
    rows : list of dict
        One row per (controller, trial), the columns of ``trials.csv``.
    summary : dict
        ``summary.json``: per controller ``n_trials, n_all_detected, n_all_detected_by_40s,
        median_time_all_detected, median_iou`` (and a few more).
    out : pathlib.Path
        The result directory.
    n_run : int
        Trials simulated by this call (the others were already in ``out``).
    figure : pathlib.Path or None
        The figure, if drawn.
    """

    rows: list[dict[str, Any]]
    summary: dict[str, dict[str, Any]]
    out: Path
    n_run: int
    figure: Path | None = None


@dataclass(frozen=True)
class Trial:
    """One (controller, trial) task, everything a worker process needs."""

    controller: str
    index: int
    seed: int
    start: tuple[float, ...]
    scene: Scene
    run: RunConfig
    out: Path
    key: str

    @property
    def json_path(self) -> Path:
        return trial_path(self.out, self.controller, self.index)


def trial_path(out: Path, controller: str, index: int) -> Path:
    """``out/trials/<controller>/trial-NNN.json``."""
    return Path(out) / "trials" / controller / f"trial-{index:03d}.json"


#: Run seeds of two comparison seeds lie this far apart, so that they share no trial.
SEED_STRIDE = 100_000


def trial_starts(scene: Scene, seed: int, trials: int) -> list[tuple[int, np.ndarray]]:
    """Run seed and start position of each trial: trial ``i`` is run seed
    ``SEED_STRIDE seed + i`` with the start :func:`~ergoprobe.world.scene.random_start` draws
    for it (at seed 0 the starts of ``reproduce``'s sweeps), so the first trials do not
    change when more are asked for, and another ``--seed`` gives other trials.

    Returns
    -------
    list of (int, numpy.ndarray)
        ``(run_seed, start (n,))`` per trial.
    """
    seeds = [SEED_STRIDE * seed + i for i in range(trials)]
    return [(s, random_start(scene, s).start) for s in seeds]


def _trial_key(scene: Scene, run: RunConfig, controller: str, seed: int) -> str:
    blob = json.dumps({"scene": scene.to_dict(), "run": run.to_dict(), "controller": controller, "seed": seed})
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _fmt(v: Any) -> Any:
    return float(f"{v:.6g}") if isinstance(v, float) else v


def simulate_trial(trial: Trial) -> tuple[dict[str, Any], bytes, dict[str, Any]]:
    """Worker: simulate one trial; its row, its figure data (``.npz`` bytes) and its JSON record."""
    from ergoprobe.sim import simulate

    scene = trial.scene.with_start(np.array(trial.start))
    cpu0 = time.process_time()
    result = simulate(scene, trial.run, seed=trial.seed)
    cpu_s = time.process_time() - cpu0
    m = result.metrics
    a = result.arrays
    n = scene.dim
    row: dict[str, Any] = {
        "controller": trial.controller,
        "trial": trial.index,
        "seed": trial.seed,
        **{f"start_{'xyz'[i]}": float(trial.start[i]) for i in range(n)},
        "n_detected": int(m["n_detected"]),
        "all_detected": bool(m["all_detected"]),
        "time_all_detected": m["time_all_detected"],
        "iou": m["iou"],
        "area_error": m["area_error"],
        "coverage": m["coverage"],
    }
    row = {k: _fmt(v) for k, v in row.items()}
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        pos=a["x"][::TRAJ_EVERY, :n].astype(np.float32),
        contacts=a["sample_pos"][a["y"] == 1].astype(np.float32),
        P=a["snap_P"][-1].astype(np.float32),
        mask=a["snap_mask"][-1],
        target_grid=np.array(result.config["target_grid"]),
    )
    record = {"key": trial.key, "start": list(trial.start), "row": row, "cpu_s": cpu_s}
    return row, buf.getvalue(), {**record, "metrics": m, "config": result.config}


def save_trial(trial: Trial, npz: bytes, record: dict[str, Any]) -> None:
    """Write a trial's figure data and JSON atomically; the JSON (the completion marker) last."""
    path = trial.json_path
    atomic_write_bytes(path.with_suffix(".npz"), npz)
    atomic_write_json(path, record)


def run_trial(trial: Trial) -> dict[str, Any]:
    """Simulate one trial in this process, write its files, return its row."""
    row, npz, record = simulate_trial(trial)
    save_trial(trial, npz, record)
    return row


def _load_done(trial: Trial) -> dict[str, Any] | None:
    path = trial.json_path
    if not path.exists() or not path.with_suffix(".npz").exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None  # a damaged file is simply run again
    if data.get("key") != trial.key:
        raise ConfigError(
            "holds a trial of a different comparison (scene, duration or run configuration changed); "
            "use another --out or remove the directory",
            source=str(path),
        )
    return data["row"]


def plan_trials(config: CompareConfig, scene: Scene | None = None) -> list[Trial]:
    """Every (controller, trial) of the comparison, trial-major (trial 0 of each controller first)."""
    scene = scene or load_scene(config.scene)
    tasks = []
    for i, (seed, start) in enumerate(trial_starts(scene, config.seed, config.trials)):
        for name in config.controllers:
            run_cfg = config.run.replace(duration=config.duration, controller=name)
            sc = scene.with_start(start)
            tasks.append(
                Trial(
                    name,
                    i,
                    seed,
                    tuple(float(s) for s in start),
                    scene,
                    run_cfg,
                    config.out,
                    _trial_key(sc, run_cfg, name, seed),
                )
            )
    return tasks


def execute(
    tasks: Sequence[Trial],
    jobs: int | ExecutorConfig,
    on_done: Callable[[dict[str, Any]], None] | None = None,
    progress: str | None = None,
) -> list[dict[str, Any]]:
    """Run ``tasks`` where ``jobs`` says (processes, 1: this one; or an executor) and save
    each as it finishes; rows in task order. ``progress``: the progress bar's label, if any."""
    ex = jobs if isinstance(jobs, ExecutorConfig) else ExecutorConfig(jobs=max(1, int(jobs)))
    rows: dict[int, dict[str, Any]] = {}

    def done(i: int, out: tuple[dict[str, Any], bytes, dict[str, Any]]) -> None:
        save_trial(tasks[i], out[1], out[2])  # finished trials stay on disk when interrupted
        rows[i] = out[0]
        if on_done:
            on_done(rows[i])

    run_tasks(simulate_trial, list(tasks), ex, done, desc=progress or "", unit="trial", progress=progress is not None)
    return [rows[i] for i in range(len(tasks))]


def summarize(rows: Sequence[dict[str, Any]], controllers: Sequence[str], by: float = DETECT_BY_S) -> dict[str, Any]:
    """Per-controller summary of the trial rows (``summary.json``).

    ``median_time_all_detected`` is over every trial, a trial that never detected all objects
    counting as later than any that did (so it is ``None`` when more than half never did);
    ``trials_missed_by_40s`` lists the trials that had not detected every object by 40 s.
    """
    out: dict[str, Any] = {}
    for name in controllers:
        rs = [r for r in rows if r["controller"] == name]
        t_all = np.array(
            [np.inf if r["time_all_detected"] in (None, "") else float(r["time_all_detected"]) for r in rs]
        )
        med_t = float(np.median(t_all)) if len(rs) else float("nan")

        def med(key: str, rs: list = rs) -> float | None:
            v = np.array([np.nan if r[key] is None else float(r[key]) for r in rs], dtype=float)
            v = v[np.isfinite(v)]
            return float(np.median(v)) if v.size else None

        out[name] = {
            "n_trials": len(rs),
            "n_all_detected": int(sum(bool(r["all_detected"]) for r in rs)),
            "n_all_detected_by_40s": int(np.count_nonzero(t_all <= by + 1e-9)),
            "median_time_all_detected": med_t if np.isfinite(med_t) else None,
            "median_iou": med("iou"),
            "median_area_error": med("area_error"),
            "median_coverage": med("coverage"),
            "mean_n_detected": float(np.mean([r["n_detected"] for r in rs])) if rs else None,
            "trials_missed_by_40s": [int(r["trial"]) for r, t in zip(rs, t_all, strict=True) if not t <= by + 1e-9],
        }
    return out


def write_csv(rows: Sequence[dict[str, Any]], path: Path, dim: int = 2) -> None:
    """``trials.csv`` with the columns of :data:`COLUMNS` (``start_z`` added in 3D)."""
    cols = list(COLUMNS)
    if dim == 3:
        cols.insert(cols.index("start_y") + 1, "start_z")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c)
            cells.append("" if v is None else ("true" if v is True else "false" if v is False else v))
        w.writerow(cells)
    atomic_write_bytes(path, buf.getvalue().encode())


def format_table(summary: dict[str, Any]) -> str:
    """The summary as a Markdown table (for the terminal, the README and the report)."""

    def f(v: Any, fmt: str) -> str:
        return "-" if v is None else format(v, fmt)

    lines = [
        "| controller | trials | all detected | all by 40 s | median t (all detected) | median IoU | "
        "median area error | median coverage |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, s in summary.items():
        t = s["median_time_all_detected"]
        lines.append(
            f"| {name} | {s['n_trials']} | {s['n_all_detected']} | {s['n_all_detected_by_40s']} | "
            f"{'not reached' if t is None else f'{t:.2f} s'} | {f(s['median_iou'], '.3f')} | "
            f"{f(s['median_area_error'], '.3f')} | {f(s['median_coverage'], '.3f')} |"
        )
    return "\n".join(lines)


def run(config: CompareConfig, figure: bool = True) -> CompareResult:
    """Run (or resume) a comparison and write ``trials.csv``, ``summary.json`` and the figure.

    Parameters
    ----------
    config
        What to compare.
    figure
        Also draw ``fig_geer_vs_esac.png``.
    """
    scene = load_scene(config.scene)
    tasks = plan_trials(config, scene)
    out = config.out
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(
        out / "compare.json",
        {
            "scene": scene.to_dict(),
            "trials": config.trials,
            "duration": config.duration,
            "controllers": list(config.controllers),
            "seed": config.seed,
            "run": config.run.to_dict(),
        },
    )
    done = {i: r for i, t in enumerate(tasks) if (r := _load_done(t)) is not None}
    todo = [i for i in range(len(tasks)) if i not in done]
    ex = ExecutorConfig(jobs=config.jobs or available_cores(), scheduler=config.scheduler)
    new = execute([tasks[i] for i in todo], ex, progress=f"compare {scene.name}" if config.progress else None)
    done.update(zip(todo, new, strict=True))
    # rows grouped by controller, in trial order
    order = sorted(range(len(tasks)), key=lambda i: (config.controllers.index(tasks[i].controller), tasks[i].index))
    rows = [done[i] for i in order]
    write_csv(rows, out / "trials.csv", scene.dim)
    summary = summarize(rows, config.controllers)
    atomic_write_json(out / "summary.json", summary)
    fig_path = None
    if figure and scene.dim == 2:
        from ergoprobe.plot.compare import plot_compare

        fig_path = out / FIGURE
        plot_compare(out, fig_path, controllers=config.controllers, trials=config.trials)
    return CompareResult(rows, summary, out, len(todo), fig_path)
