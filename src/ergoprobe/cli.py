"""The ``ergoprobe`` command line: a thin layer over :mod:`ergoprobe.sim` and the experiments.

Bad input (unknown scene, bad scene file, bad option values) prints one line naming the
file, the key and what is allowed, and exits with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ergoprobe import __version__
from ergoprobe.errors import ConfigError

if TYPE_CHECKING:  # matplotlib is imported only with --live
    from ergoprobe.config import RunConfig
    from ergoprobe.record import RunResult
    from ergoprobe.world.scene import Scene


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None


def _positive_float(text: str) -> float:
    v = _number(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return v


def _probability(text: str) -> float:
    v = _number(text)
    if not 0.0 <= v < 0.5:
        raise argparse.ArgumentTypeError(f"must be in [0, 0.5), got {text}")
    return v


def _nonneg_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return v


def _positive_int(text: str) -> int:
    v = _nonneg_int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return v


SCHEDULER_HELP = (
    "Dask scheduler tcp://HOST:PORT, or local:N for a local Dask cluster of N workers "
    "(default: $ERGOPROBE_SCHEDULER, else local processes; needs the extra 'cluster')"
)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, status 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def _add_sweep(sub: Any) -> None:
    """The ``sweep`` command's options."""
    sw = sub.add_parser("sweep", help="run a parameter sweep from a YAML spec (local processes or a Dask cluster)")
    sw.add_argument("spec", type=Path, metavar="SPEC", help="sweep spec (.yaml), or a sweep directory with --plot")
    sw.add_argument("--out", type=Path, default=None, help="result directory (default runs/sweep-<spec name>)")
    sw.add_argument("--scheduler", default=None, metavar="ADDRESS", help=SCHEDULER_HELP)
    sw.add_argument("--jobs", type=_positive_int, default=None, help="local worker processes (default: all cores)")
    sw.add_argument("--keep-arrays", action="store_true", help="also save each run's result.npz")
    sw.add_argument("--retry-failed", action="store_true", help="run again the runs that raised before")
    sw.add_argument("--plot", action="store_true", help="with a sweep directory: only redraw its sweep.png")
    sw.add_argument("--quiet", action="store_true", help="no progress bar")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="ergoprobe", description="Active tactile shape estimation with ergodic control.")
    p.add_argument("--version", action="version", version=f"ergoprobe {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("run", help="run the closed loop on one scene and write figures and metrics")
    r.add_argument("scene", nargs="?", default="square", help="built-in scene name or a .yaml/.yml/.json scene file")
    r.add_argument("--duration", type=_positive_float, default=None, help="simulated seconds (default 30)")
    r.add_argument("--seed", type=_nonneg_int, default=0, help="seed of the run's generator (default 0)")
    r.add_argument("--out", type=Path, default=None, help="run directory (default runs/<scene>-<seed>)")
    r.add_argument("--controller", default=None, help="controller (default esac)")
    r.add_argument("--estimator", default=None, help="estimator: svm (fast, default), svm-paper or gp")
    r.add_argument("--noise", type=_probability, default=None, help="sensor flip probability (default 0)")
    r.add_argument("--sensing", default=None, metavar="PRESET", help="sensing-error preset: robot or none")
    r.add_argument(
        "--world", default=None, help="world: point (simulated probe, default) or arm (Baxter in MuJoCo, extra 'arm')"
    )
    r.add_argument("--probes", type=_positive_int, default=None, help="a team of N probes sharing one estimate")
    r.add_argument("--array", default=None, metavar="NAME|FILE", help="tactile array: line5, ring8, cross7 or a file")
    r.add_argument("--config", type=Path, default=None, help="run configuration file (.toml/.yaml/.json)")
    r.add_argument("--animate", action="store_true", help="also write an animated GIF of the run")
    r.add_argument("--live", action="store_true", help="watch the run in a window (closing it stops the run)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")

    c = sub.add_parser("compare", help="compare controllers over random initial conditions (paper Fig. e_greedy_esac)")
    c.add_argument("--scene", default="multi", help="built-in scene name or scene file (default multi)")
    c.add_argument("--trials", type=_positive_int, default=20, help="random initial conditions (default 20)")
    c.add_argument("--duration", type=_positive_float, default=80.0, help="simulated seconds per trial (default 80)")
    c.add_argument("--controllers", default="esac,geer", help="comma-separated controllers (default esac,geer)")
    c.add_argument("--jobs", type=_positive_int, default=None, help="worker processes (default: all cores)")
    c.add_argument("--scheduler", default=None, metavar="ADDRESS", help=SCHEDULER_HELP)
    c.add_argument("--seed", type=_nonneg_int, default=0, help="seed of the initial conditions (default 0)")
    c.add_argument("--out", type=Path, default=None, help="result directory (default runs/compare-<scene>)")
    c.add_argument("--config", type=Path, default=None, help="run configuration file for every trial")
    c.add_argument("--sensing", default=None, metavar="PRESET", help="sensing-error preset: robot or none")
    c.add_argument("--quiet", action="store_true", help="no progress bar")

    sub.add_parser("scenes", help="list the built-in scenes")

    cf = sub.add_parser("config", help="print every setting with its default, or check a configuration or scene file")
    cf.add_argument("action", nargs="?", choices=["check"], help="check FILE: print ok or the one-line error")
    cf.add_argument("file", nargs="?", type=Path, metavar="FILE", help="configuration (.toml/.yaml/.json) or scene")
    cf.add_argument("--defaults", action="store_true", help="print every setting with its default and a comment")
    cf.add_argument("--format", default="toml", choices=["toml", "yaml", "json"], help="output of --defaults")

    rp = sub.add_parser("reproduce", help="run the paper's experiments; write figures, tables and report.md")
    rp.add_argument("names", nargs="*", metavar="NAME", help="experiments to run (default: all; see --list)")
    rp.add_argument("--quick", action="store_true", help="short runs, few seeds (minutes, not comparable)")
    rp.add_argument("--out", type=Path, default=Path("reproduce-out"), help="output folder (default reproduce-out)")
    rp.add_argument("--jobs", type=_positive_int, default=None, help="worker processes (default: every core)")
    rp.add_argument("--scheduler", default=None, metavar="ADDRESS", help=SCHEDULER_HELP)
    rp.add_argument("--duration", type=_positive_float, default=None, help="override the length of every run, s")
    rp.add_argument("--seeds", type=_positive_int, default=None, help="override the seeds per sweep")
    rp.add_argument(
        "--config", type=Path, default=None, help="run configuration every run starts from (.toml/.yaml/.json)"
    )
    rp.add_argument("--list", action="store_true", help="list the experiments and exit")
    rp.add_argument("--quiet", action="store_true", help="no progress lines")

    _add_sweep(sub)

    b = sub.add_parser("bench", help="time the eSAC step, the estimator update and whole runs against references")
    b.add_argument("--quick", action="store_true", help="fewer repetitions, no reference run, no simulated hour")
    b.add_argument("--json", type=Path, default=Path("bench.json"), help="results file (default bench.json)")
    b.add_argument("--quiet", action="store_true", help="no progress lines")

    e = sub.add_parser("estimate", help="estimate shapes offline from a recorded contact log (CSV or .npz)")
    e.add_argument("log", type=Path, metavar="LOG", help="log with columns t,x,y[,z],contact[,blocked]")
    e.add_argument("--scene", default=None, help="ground truth to score against (built-in name or scene file)")
    e.add_argument(
        "--bounds", default=None, help="workspace box \"x0 x1 y0 y1[ z0 z1]\" (default: the scene's or the data's)"
    )
    e.add_argument("--out", type=Path, default=None, help="output directory (default runs/estimate-<log name>)")
    e.add_argument("--config", type=Path, default=None, help="run configuration file (estimator settings)")

    pl = sub.add_parser("plot", help="redraw the figures of a saved run directory")
    pl.add_argument("run_dir", type=Path)
    pl.add_argument("--animate", action="store_true")
    _add_export_parser(sub)
    return p


def _add_export_parser(sub: argparse._SubParsersAction) -> None:
    x = sub.add_parser("export", help="write a saved run's estimate as a mesh (3D) or polygons with holes (2D)")
    x.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    x.add_argument(
        "--format", required=True, metavar="FMT", help="3D: stl, ply or obj (closed mesh); 2D: geojson, svg or csv"
    )
    x.add_argument("--out", type=Path, default=None, help="output file (default RUN_DIR/estimate.FMT)")


def _cmd_export(args: argparse.Namespace) -> int:
    from ergoprobe.export import export_run

    path, line = export_run(args.run_dir, args.format.lower(), args.out)
    print(f"wrote {path}: {line}")
    return 0


def _cmd_scenes() -> int:
    from ergoprobe.world.scene import BUILTIN_SCENES

    width = max(len(n) for n in BUILTIN_SCENES)
    for name, sc in BUILTIN_SCENES.items():
        plural = "s" if len(sc.objects) > 1 else ""
        print(f"{name:<{width}}  {sc.dim}D  {len(sc.objects)} object{plural}  {sc.description}")
    return 0


def _draw(run_dir: Path, animate: bool) -> list[Path]:
    from ergoprobe.record import RunResult

    res = RunResult.load(run_dir)
    out = []
    if "log" in res.config:  # written by `ergoprobe estimate`
        from ergoprobe.plot.replay import plot_replay

        plot_replay(res, run_dir / "summary.png")
        return [run_dir / "summary.png"]
    if res.config["scene"]["dim"] == 2:
        from ergoprobe.plot.summary import plot_summary

        plot_summary(res, run_dir / "summary.png")
        out.append(run_dir / "summary.png")
        if animate:
            from ergoprobe.plot.animate import animate_run

            animate_run(res, run_dir / "run.gif")
            out.append(run_dir / "run.gif")
            if "arm_qpos" in res.arrays:
                out += _animate_arm(res, run_dir / "arm.gif")
    else:
        from ergoprobe.plot.view3d import has_plotly, plot_view3d, write_html

        plot_view3d(res, run_dir / "summary.png")
        out.append(run_dir / "summary.png")
        if has_plotly():
            out.append(write_html(res, run_dir / "view3d.html"))
        else:
            print("  (no view3d.html: the interactive 3D view needs plotly, pip install 'ergoprobe[view3d]')")
    return out


def _animate_arm(res: RunResult, path: Path) -> list[Path]:
    """The arm run's GIF from MuJoCo's camera, or a line saying why there is none."""
    from ergoprobe.worlds.arm.render import animate_arm

    done = animate_arm(res, path)
    if isinstance(done, str):
        print(f"  (no {path.name}: {done}; install EGL or OSMesa, e.g. apt-get install libegl1 libosmesa6)")
        return []
    return [done]


def _cmd_run(args: argparse.Namespace) -> int:
    from ergoprobe.config import RunConfig, load_config
    from ergoprobe.record import prepare_output_dir
    from ergoprobe.sim import simulate
    from ergoprobe.world.scene import load_scene

    scene = load_scene(args.scene)
    cfg = load_config(args.config) if args.config else RunConfig()
    changes = {}
    if args.duration is not None:
        changes["duration"] = args.duration
    if args.controller is not None:
        changes["controller"] = args.controller
    if args.estimator is not None:
        changes["estimator"] = args.estimator
    if args.noise is not None:
        changes["noise"] = args.noise
    if args.sensing is not None:
        changes["sensing"] = _sensing_arg(args.sensing)
    if args.world is not None:
        changes["world"] = args.world
    changes.update(_team_changes(cfg, args.probes, args.array))
    if changes:
        try:
            cfg = cfg.replace(**changes)
        except ConfigError as exc:
            raise ConfigError(exc.message, source="argument", key=f"--{exc.key}" if exc.key else None) from None
    _check_budget(scene, cfg, args.config)
    out = args.out or Path("runs") / f"{Path(scene.name).stem}-{args.seed}"
    prepare_output_dir(out)  # a folder that cannot be written fails now, not after the run

    bar = None
    progress = None
    if (not args.quiet and sys.stderr.isatty()) or (not args.quiet and cfg.duration >= 5):
        from tqdm import tqdm

        bar = tqdm(
            total=cfg.steps,
            unit="step",
            desc=f"{scene.name} {cfg.duration:g}s",
            leave=False,
            disable=args.quiet,
            mininterval=0.5,
        )

        def progress(k: int, steps: int) -> None:
            bar.n = k
            bar.refresh()

    view, hook = _live_view(scene, cfg) if args.live else (None, None)
    result = simulate(scene, cfg, seed=args.seed, progress=progress, on_tick=hook)
    if bar is not None:
        bar.close()
    if view is not None:
        if view.closed:
            print(f"live view closed: run stopped at t = {result.arrays['t'][-1]:.2f} s", file=sys.stderr)
        view.close()
    result.save(out)
    files = _draw(out, args.animate)
    _print_metrics(result.metrics, scene.name, args.seed, out)
    for f in files:
        print(f"  wrote {f}")
    return 0


def _check_budget(scene: Scene, cfg: RunConfig, config_file: Path | None) -> None:
    """The run's memory and time budgets (:func:`ergoprobe.budget.check_run`), an error
    naming the configuration file the setting came from, else the scene's."""
    from ergoprobe.budget import check_run

    try:
        check_run(scene, cfg)
    except ConfigError as exc:
        if exc.source is not None:
            raise
        raise ConfigError(exc.message, source=str(config_file or scene.source), key=exc.key) from None


def _team_changes(cfg: RunConfig, probes: int | None, array: str | None) -> dict[str, Any]:
    """``--probes N`` and ``--array NAME|FILE``: the team world with those settings."""
    if probes is None and array is None:
        return {}
    import dataclasses

    from ergoprobe.worlds.team import array_from_arg

    extra = dict(cfg.extra)
    try:
        if probes is not None:
            extra["probes"] = dataclasses.replace(cfg.settings("probes"), count=probes, starts=None)
        if array is not None:
            extra["array"] = array_from_arg(array)
    except ConfigError as exc:
        arg = "--probes" if exc.key and exc.key.startswith("probes") else "--array"
        raise ConfigError(exc.message, source=exc.source or "argument", key=arg) from None
    return {"world": "team", "extra": extra}


def _print_metrics(m: dict[str, Any], name: str, seed: int, out: Path) -> None:
    """The run's summary lines: shape quality, then 3D or arm figures where the run has them."""
    det = sum(d is not None for d in m["detection_times"])
    print(
        f"{name} seed {seed}: IoU {_fmt(m['iou'])}  area error {_fmt(_pct(m['area_error']), 1)} %  "
        f"Hausdorff {_fmt(m['hausdorff'])}  detected {det}/{m['n_objects']}  "
        f"contacts {m['n_contacts']}/{m['n_samples']}  "
        f"outside {m['fraction_outside_domain']:.3f}  wall {m['wall_time_s']:.1f} s  -> {out}"
    )
    if "volume_iou" in m:
        holes = "".join(
            f"  torus hole {'open' if h['hole_open'] else 'closed'} (P at centre {h['P_centre']:.2f})"
            for h in m.get("torus_holes", [])
        )
        print(
            f"  3D: volume IoU {_fmt(m['volume_iou'])}  volume error {_fmt(_pct(m['volume_error']), 1)} %  "
            f"mean surface distance {_fmt(m['surface_distance_mean'], 4)}{holes}"
        )
    if "contact_detection" in m:
        cd = m["contact_detection"]
        print(
            f"  arm: contact recall {_fmt(cd['recall'])}  false positives {_fmt(cd['false_positive_rate'], 4)}  "
            f"latency {_fmt(cd['latency_ms_median'], 0)} ms  tip error {m['ee_position_error_mm_median']:.1f} mm  "
            f"real time x{m['real_time_factor']:.2f}"
        )


def _fmt(v: float | None, digits: int = 3) -> str:
    return "n/a" if v is None else f"{v:.{digits}f}"


def _pct(v: float | None) -> float | None:
    return None if v is None else 100 * v


def _live_view(scene: Scene, cfg: RunConfig) -> tuple[Any, Any]:
    """The live window and its ``on_tick`` hook, or ``(None, None)`` (said in one line) without a display."""
    from ergoprobe.plot.live import LiveHook, LiveView, open_display

    plt, why = open_display()
    if plt is None:
        print(f"ergoprobe: --live: {why}; running without the live view", file=sys.stderr)
        return None, None
    view = LiveView(scene, plt)
    return view, LiveHook(view, cfg.steps)


def _cmd_config(args: argparse.Namespace) -> int:
    from ergoprobe.config_text import check_file, defaults_text

    if args.action == "check":
        if args.file is None:
            raise ConfigError("config check needs a FILE", source="argument", key="FILE")
        print(check_file(args.file))
        return 0
    if args.file is not None:
        raise ConfigError(f"unexpected {args.file}; did you mean: ergoprobe config check FILE", source="argument")
    if not args.defaults:
        raise ConfigError("give --defaults or check FILE", source="argument", key="config")
    sys.stdout.write(defaults_text(args.format))
    return 0


def _cmd_reproduce(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from ergoprobe import experiments
    from ergoprobe.config import RunConfig, load_config
    from ergoprobe.experiments.config import ExperimentConfig

    if args.list:
        for name in experiments.EXPERIMENTS:
            print(f"{name:<12}  {experiments.get(name).TITLE}")
        return 0
    for name in args.names:
        experiments.get(name)  # unknown names fail before anything runs
    command = " ".join(["ergoprobe", *argv])
    cfg = ExperimentConfig(
        out=args.out,
        quick=args.quick,
        duration=args.duration,
        seeds=args.seeds,
        jobs=args.jobs,
        scheduler=_scheduler_arg(args.scheduler),
        base=load_config(args.config) if args.config else RunConfig(),
        command=command,
        verbose=not args.quiet,
    )
    results = experiments.run_all(args.names, cfg)
    n = sum(len(r["claims"]) for r in results.values())
    held = sum(c["holds"] for r in results.values() for c in r["claims"])
    for name, r in results.items():
        files = ", ".join(f["path"] for f in r["files"])
        print(f"{name}: {sum(c['holds'] for c in r['claims'])}/{len(r['claims'])} claims hold  ({files})")
    print(f"{held}/{n} claims hold -> {cfg.out / 'report.md'}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from ergoprobe.bench import BenchConfig, run_bench, table
    from ergoprobe.record import atomic_write_json

    res = run_bench(BenchConfig.make(args.quick), log=(lambda _m: None) if args.quiet else print)
    res["command"] = "ergoprobe bench" + (" --quick" if args.quick else "")
    atomic_write_json(args.json, res)
    print(table(res))
    print(f"wrote {args.json} ({res['bench_wall_s']:.0f} s)")
    return 0


def _sensing_arg(name: str) -> object:
    """The sensing table of the preset ``--sensing NAME``."""
    from ergoprobe.world.sensing import SensingConfig

    try:
        return SensingConfig.named(name)
    except ConfigError as exc:
        raise ConfigError(exc.message, source="argument", key="--sensing") from None


def _with_sensing(cfg: object, name: str | None) -> object:
    """``cfg`` with the sensing preset ``name`` (unchanged for ``None``)."""
    return cfg if name is None else cfg.replace(sensing=_sensing_arg(name))  # type: ignore[attr-defined]


def _cmd_compare(args: argparse.Namespace) -> int:
    from ergoprobe.config import RunConfig, load_config
    from ergoprobe.experiments.compare import CompareConfig, format_table, run
    from ergoprobe.record import prepare_output_dir

    names = tuple(n.strip() for n in args.controllers.split(",") if n.strip())
    try:
        cc = CompareConfig(
            scene=args.scene,
            trials=args.trials,
            duration=args.duration,
            controllers=names,
            seed=args.seed,
            jobs=args.jobs,
            scheduler=_scheduler_arg(args.scheduler),
            out=args.out or Path("runs") / f"compare-{Path(args.scene).stem}",
            run=_with_sensing(load_config(args.config) if args.config else RunConfig(), args.sensing),
            progress=not args.quiet,
        )
    except ConfigError as exc:
        if exc.source is None:
            raise ConfigError(exc.message, source="argument", key=f"--{exc.key}" if exc.key else None) from None
        raise
    prepare_output_dir(cc.out)  # a folder that cannot be written fails now, not after the trials
    res = run(cc)
    print(format_table(res.summary))
    print(f"{res.n_run} trials run, {len(res.rows) - res.n_run} already done -> {res.out}")
    for name in ("trials.csv", "summary.json") + ((res.figure.name,) if res.figure else ()):
        print(f"  wrote {res.out / name}")
    return 0


def _scheduler_arg(text: str | None) -> str | None:
    """``--scheduler``, checked (one line naming the option when it is neither an address nor local:N)."""
    from ergoprobe.executor import check_scheduler

    if text is None:
        return None
    try:
        return check_scheduler(text)
    except ConfigError as exc:
        raise ConfigError(exc.message, source="argument", key="--scheduler") from None


def _cmd_sweep(args: argparse.Namespace) -> int:
    from ergoprobe.executor import ExecutorConfig
    from ergoprobe.sweep import RESULTS, load_spec, run_sweep

    if args.spec.is_dir():
        if not args.plot:
            raise ConfigError("is a directory: give --plot to redraw its figure, or a spec file", source=str(args.spec))
        from ergoprobe.plot.sweep import plot_sweep

        print(f"wrote {plot_sweep(args.spec)}")
        return 0
    if args.plot:
        raise ConfigError("--plot redraws a sweep directory; give the directory, not the spec", source="argument")
    ex = ExecutorConfig(jobs=args.jobs, scheduler=_scheduler_arg(args.scheduler))
    ex.resolved()  # a bad ERGOPROBE_SCHEDULER fails before anything runs
    spec = load_spec(args.spec)
    out = args.out or Path("runs") / f"sweep-{args.spec.stem}"
    res = run_sweep(
        spec, out, ex, keep_arrays=args.keep_arrays, progress=not args.quiet, retry_failed=args.retry_failed
    )
    n = len(res.rows)
    print(
        f"{n} runs on {ex.describe()}: {res.n_run} run now, {n - res.n_run} already done, "
        f"{res.n_failed} failed -> {res.out}"
    )
    for r in res.rows:
        if r["status"] != "ok":
            print(f"  {r['status']} {r['run_id']}: {r['error']}")
    for f in (res.out / RESULTS, res.figure):
        if f is not None:
            print(f"  wrote {f}")
    return 0


def _bounds_arg(text: str) -> np.ndarray:
    """``"x0 x1 y0 y1[ z0 z1]"`` (spaces or commas) as an ``(n, 2)`` box."""
    parts = text.replace(",", " ").split()
    try:
        vals = [float(v) for v in parts]
    except ValueError:
        raise ConfigError(f"must be 4 or 6 numbers, got {text!r}", source="argument", key="--bounds") from None
    b = np.array(vals).reshape(-1, 2) if len(vals) in (4, 6) else None
    if b is None or not np.all(np.isfinite(b)) or np.any(b[:, 1] <= b[:, 0]):
        raise ConfigError(
            f"must be 4 or 6 finite numbers, each low below its high, got {text!r}", source="argument", key="--bounds"
        )
    return b


def _cmd_estimate(args: argparse.Namespace) -> int:
    from ergoprobe.config import RunConfig, load_config
    from ergoprobe.logs import load_log
    from ergoprobe.offline import estimate_log
    from ergoprobe.plot.replay import plot_replay
    from ergoprobe.record import prepare_output_dir
    from ergoprobe.world.scene import load_scene

    bounds = _bounds_arg(args.bounds) if args.bounds is not None else None
    scene = load_scene(args.scene) if args.scene is not None else None
    cfg = load_config(args.config) if args.config else RunConfig()
    log = load_log(args.log)
    if bounds is not None and bounds.shape[0] != log.dim:
        raise ConfigError(f"a {log.dim}D log needs {2 * log.dim} numbers", source="argument", key="--bounds")
    out = args.out or Path("runs") / f"estimate-{args.log.stem}"
    result = estimate_log(log, cfg, bounds=bounds, scene=scene)
    prepare_output_dir(out)
    result.save(out)
    plot_replay(result, out / "summary.png")
    m = result.metrics
    line = f"{args.log.name}: {m['n_samples']} readings, {m['n_contacts']} contacts, level {m['estimate_level']:.2f}"
    if "iou" in m:
        line += f"  IoU {m['iou']:.3f}  area error {100 * m['area_error']:.1f} %"
    print(f"{line}  wall {m['wall_time_s']:.1f} s  -> {out}")
    for name in ("summary.png", "metrics.json", "result.npz"):
        print(f"  wrote {out / name}")
    return 0


def _exit_now_if_busy(status: int) -> None:
    """Leave at once (after flushing) while a call beside the main thread still runs: it
    cannot be stopped, and OpenBLAS may hang at interpreter exit while a thread is in it."""
    from ergoprobe._threads import calls_running

    if calls_running():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ergoprobe`` console script."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "scenes":
            return _cmd_scenes()
        if args.command == "config":
            return _cmd_config(args)
        if args.command == "run":
            return _cmd_run(args)
        if args.command == "bench":
            return _cmd_bench(args)
        if args.command == "reproduce":
            return _cmd_reproduce(args, list(sys.argv[1:] if argv is None else argv))
        if args.command == "compare":
            return _cmd_compare(args)
        if args.command == "sweep":
            return _cmd_sweep(args)
        if args.command == "estimate":
            return _cmd_estimate(args)
        if args.command == "export":
            return _cmd_export(args)
        if args.command == "plot":
            if not (args.run_dir / "result.npz").exists():
                raise ConfigError("not a run directory (no result.npz)", source=str(args.run_dir))
            for f in _draw(args.run_dir, args.animate):
                print(f"wrote {f}")
            return 0
    except ConfigError as exc:
        print(f"ergoprobe: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ergoprobe: interrupted", file=sys.stderr)
        _exit_now_if_busy(130)
        return 130
    except BrokenPipeError:
        # the reader of the output left (``ergoprobe run ... | head -2``): what the command
        # writes to files is written already; no traceback, and none at exit either
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as the shell reports a command killed by it
    return 0  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
