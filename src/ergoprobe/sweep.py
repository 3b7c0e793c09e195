"""Parameter sweeps (``ergoprobe sweep``): a YAML spec of scenes, seeds and swept settings,
run on :mod:`ergoprobe.executor` (local processes or a Dask cluster) into a result directory.

Every run is a pure function of (scene, configuration, seed); its ``run_id`` is a hash of
the three, so a rerun on the same directory skips finished runs and a grown spec adds only
its new ones. Files: ``sweep.json`` (the spec), ``runs/<run_id>/`` (``metrics.json``,
``config.json``, ``result.npz`` with ``keep_arrays``, and ``run.json``, the completion
marker, last), ``results.csv`` (one row per run) and ``sweep.png``
(:mod:`ergoprobe.plot.sweep`). Depends on :mod:`ergoprobe.sim` and :mod:`ergoprobe.config`.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import hashlib
import io
import itertools
import json
import math
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ergoprobe.config import RunConfig, config_from_dict
from ergoprobe.errors import ConfigError
from ergoprobe.executor import ExecutorConfig, run_tasks
from ergoprobe.record import atomic_write_bytes, atomic_write_json
from ergoprobe.world.scene import load_scene, random_start, scene_from_dict

SPEC_KEYS = ("scenes", "seeds", "duration", "base", "grid", "random", "samples", "seed", "metrics")
RANDOM_KEYS = ("low", "high", "log")
#: Stream of the random-parameter generator, apart from every run's own.
SWEEP_STREAM = 0x5357
#: Metrics drawn in ``sweep.png`` unless the spec names others.
DEFAULT_PLOT_METRICS = ("iou", "area_error")
SPEC_FILE, RESULTS, FIGURE = "sweep.json", "results.csv", "sweep.png"
#: How often (seconds) ``results.csv`` is rewritten while a sweep runs.
CSV_EVERY_S = 2.0


@dataclass(frozen=True)
class RandomRange:
    """A swept setting drawn uniformly (in ``log`` space when ``log``) from ``[low, high]``."""

    low: float
    high: float
    log: bool = False

    def draw(self, u: float) -> float:
        """The value at quantile ``u`` in ``[0, 1)``."""
        if self.log:
            return float(math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low))))
        return float(self.low + u * (self.high - self.low))


@dataclass(frozen=True)
class SweepSpec:
    """A sweep, as its spec file says (see :func:`spec_from_dict` for the keys).

    Attributes
    ----------
    scenes
        Built-in scene names or scene files (paths resolved against the spec's folder).
    seeds
        Seeds; seed ``s`` draws the start as ``reproduce`` does (:func:`random_start`).
    duration
        Simulated seconds per run (``None``: the base configuration's).
    base
        Run configuration mapping every run starts from.
    grid
        Dotted setting -> values; every combination is run.
    random
        Dotted setting -> :class:`RandomRange`; ``samples`` draws, each combined with every
        grid point.
    samples
        Number of random draws (0 without ``random``).
    seed
        Seed of the random draws (not of the runs).
    metrics
        Metrics drawn in ``sweep.png``.
    source
        The spec file, for messages.
    """

    scenes: tuple[str, ...]
    seeds: tuple[int, ...] = (0,)
    duration: float | None = None
    base: Mapping[str, Any] = field(default_factory=dict)
    grid: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)
    random: Mapping[str, RandomRange] = field(default_factory=dict)
    samples: int = 0
    seed: int = 0
    metrics: tuple[str, ...] = DEFAULT_PLOT_METRICS
    source: str = "sweep spec"

    @property
    def params(self) -> tuple[str, ...]:
        """The swept settings: grid keys, then random keys."""
        return (*self.grid, *self.random)

    def to_dict(self) -> dict[str, Any]:
        """The spec as a mapping :func:`spec_from_dict` reads back."""
        d: dict[str, Any] = {"scenes": list(self.scenes), "seeds": list(self.seeds), "base": dict(self.base)}
        if self.duration is not None:
            d["duration"] = self.duration
        if self.grid:
            d["grid"] = {k: list(v) for k, v in self.grid.items()}
        if self.random:
            d["random"] = {k: dataclasses.asdict(r) for k, r in self.random.items()}
            d["samples"] = self.samples
        return {**d, "seed": self.seed, "metrics": list(self.metrics)}

    def frame(self) -> dict[str, Any]:
        """What two specs sharing a directory must agree on (scenes, seeds, grid values and
        samples may grow)."""
        return {
            "base": json.loads(json.dumps(dict(self.base))),
            "duration": self.duration,
            "params": list(self.params),
            "random": {k: dataclasses.asdict(r) for k, r in self.random.items()},
            "seed": self.seed,
        }


# -- the spec file ------------------------------------------------------------------------------
def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep spec (YAML or JSON); scene files are found next to it."""
    p = Path(path)
    src = str(p)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read the file ({exc.strerror})", source=src) from None
    import yaml

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ConfigError(f"not valid YAML{at}: {getattr(exc, 'problem', exc)}", source=src) from None
    if not isinstance(data, Mapping):
        raise ConfigError(f"the file must hold a mapping with keys {', '.join(SPEC_KEYS)}", source=src)
    return spec_from_dict(data, source=src, root=p.parent)


def spec_from_dict(data: Mapping[str, Any], source: str = "sweep spec", root: Path | None = None) -> SweepSpec:
    """A :class:`SweepSpec` from a mapping, every key and value checked.

    Keys: ``scenes`` (list, required), ``seeds`` (a count or a list, default 1), ``duration``,
    ``base`` (run configuration), ``grid`` (``{dotted.key: [values]}``), ``random``
    (``{dotted.key: {low, high, log}}``) with ``samples``, ``seed`` and ``metrics``.
    """

    def bad(key: str, msg: str) -> ConfigError:
        return ConfigError(msg, source=source, key=key)

    for key in data:
        if key not in SPEC_KEYS:
            raise bad(str(key), f"unknown key; allowed: {', '.join(SPEC_KEYS)}")
    scenes = _scenes(data.get("scenes"), source, root)
    seeds = _seeds(data.get("seeds", 1), bad)
    duration = data.get("duration")
    if duration is not None and (isinstance(duration, bool) or not isinstance(duration, int | float) or duration <= 0):
        raise bad("duration", f"must be a positive number of seconds, got {duration!r}")
    base = data.get("base") or {}
    if not isinstance(base, Mapping):
        raise bad("base", f"must be a run configuration mapping, got {base!r}")
    config_from_dict({**base, **({"duration": duration} if duration is not None else {})}, source=f"{source}: base")
    grid = _grid(data.get("grid") or {}, base, bad)
    rand = _random(data.get("random") or {}, base, bad)
    for key in set(grid) & set(rand):
        raise bad(f"random.{key}", "is also in grid; sweep a setting one way")
    samples = data.get("samples", 0 if not rand else None)
    if rand and (isinstance(samples, bool) or not isinstance(samples, int) or samples < 1):
        raise bad("samples", f"must be a whole number >= 1 with random, got {samples!r}")
    if not rand and samples:
        raise bad("samples", "needs random settings to draw")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise bad("seed", f"must be a whole number >= 0, got {seed!r}")
    metrics = data.get("metrics", list(DEFAULT_PLOT_METRICS))
    if not isinstance(metrics, list) or not metrics or not all(isinstance(m, str) for m in metrics):
        raise bad("metrics", f"must be a non-empty list of metric names, got {metrics!r}")
    return SweepSpec(
        scenes, seeds, duration, dict(base), grid, rand, samples or 0, seed, tuple(metrics), source
    )  # fmt: skip


def _scenes(value: Any, source: str, root: Path | None) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(s, str) for s in value):
        raise ConfigError(
            f"must be a non-empty list of scene names or files, got {value!r}", source=source, key="scenes"
        )
    if len(set(value)) != len(value):
        raise ConfigError("a scene is named twice", source=source, key="scenes")
    out = []
    for name in value:
        path = (root / name) if root is not None else Path(name)
        out.append(str(path) if path.exists() else name)
    for name in out:
        try:
            load_scene(name)
        except ConfigError as exc:
            raise ConfigError(str(exc), source=source, key="scenes") from None
    return tuple(out)


def _seeds(value: Any, bad: Any) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool) and value >= 1:
        return tuple(range(value))
    ok = isinstance(value, list) and value and all(isinstance(s, int) and not isinstance(s, bool) for s in value)
    if not ok or min(value) < 0 or len(set(value)) != len(value):
        raise bad("seeds", f"must be a count >= 1 or a list of distinct whole numbers >= 0, got {value!r}")
    return tuple(value)


def _grid(value: Any, base: Mapping[str, Any], bad: Any) -> dict[str, tuple[Any, ...]]:
    if not isinstance(value, Mapping):
        raise bad("grid", f"must map settings to lists of values, got {value!r}")
    out = {}
    for key, vals in value.items():
        check_setting(str(key), base, f"grid.{key}", bad)
        scalar = (int, float, str, bool, type(None))
        if not isinstance(vals, list) or not vals or not all(isinstance(v, scalar) for v in vals):
            raise bad(f"grid.{key}", f"must be a non-empty list of numbers, strings, true/false or null, got {vals!r}")
        if len({json.dumps(v) for v in vals}) != len(vals):
            raise bad(f"grid.{key}", "a value is given twice")
        out[str(key)] = tuple(vals)
    return out


def _random(value: Any, base: Mapping[str, Any], bad: Any) -> dict[str, RandomRange]:
    if not isinstance(value, Mapping):
        raise bad("random", f"must map settings to {{low, high, log}}, got {value!r}")
    out = {}
    for key, r in value.items():
        where = f"random.{key}"
        check_setting(str(key), base, where, bad)
        if not isinstance(r, Mapping) or not {"low", "high"} <= set(r) or not set(r) <= set(RANDOM_KEYS):
            raise bad(where, f"must be a mapping with low, high and optionally log, got {r!r}")
        lo, hi, log = r["low"], r["high"], r.get("log", False)
        num = all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in (lo, hi))
        if not num or not lo < hi:
            raise bad(where, f"low and high must be finite numbers with low < high, got {lo!r}, {hi!r}")
        if not isinstance(log, bool) or (log and lo <= 0):
            raise bad(where, "log must be true or false, and with log true low must be > 0")
        out[str(key)] = RandomRange(float(lo), float(hi), log)
    return out


def check_setting(key: str, base: Mapping[str, Any], where: str, bad: Any) -> None:
    """A dotted ``key`` names one setting of :class:`RunConfig` (e.g. ``esac.T``), not a table."""
    obj: Any = RunConfig()
    parts = key.split(".")
    for depth, part in enumerate(parts):
        names = [f.name for f in dataclasses.fields(obj) if f.name != "extra"] if dataclasses.is_dataclass(obj) else []
        if part in names:
            obj = getattr(obj, part)
        elif depth == 0:
            try:
                obj = obj.settings(part)  # a table of a component registered outside ergoprobe
            except ConfigError:
                raise bad(where, f"unknown setting; allowed: {', '.join(names)}") from None
        else:
            head = ".".join(parts[:depth])
            raise bad(where, f"unknown setting; {head} has: {', '.join(names)}" if names else f"{head} is no table")
    if dataclasses.is_dataclass(obj):
        raise bad(where, f"is a table; sweep one of its settings, e.g. {key}.{dataclasses.fields(obj)[0].name}")
    sub: Any = base
    for part in parts[:-1]:
        sub = sub.get(part) if isinstance(sub, Mapping) else None
        if sub is not None and not isinstance(sub, Mapping | str):
            raise bad(where, f"base sets {part} to {sub!r}, not a table")


# -- the runs -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep, everything a worker needs (plain data, picklable).

    Attributes
    ----------
    run_id
        ``<scene>-<hash>``: the folder name and the row's id.
    scene
        The scene as given in the spec.
    seed
        Run seed (and start seed).
    params
        Swept setting -> value.
    identity
        ``{"scene": mapping with the start, "seed", "run": configuration mapping}``.
    keep_arrays
        Also return the arrays (``result.npz``).
    """

    run_id: str
    scene: str
    seed: int
    params: Mapping[str, Any]
    identity: Mapping[str, Any]
    keep_arrays: bool = False

    @property
    def key(self) -> str:
        """The full hash of :attr:`identity` (``run.json`` holds it)."""
        return _hash(self.identity)


def _hash(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()


def param_points(spec: SweepSpec) -> list[dict[str, Any]]:
    """Every combination of grid values with every random draw; draw ``j`` depends only on
    (``spec.seed``, ``j``), so more samples keep the first ones."""
    grid = [dict(zip(spec.grid, vals, strict=True)) for vals in itertools.product(*spec.grid.values())]
    draws = []
    for j in range(spec.samples if spec.random else 1):
        rng = np.random.default_rng([SWEEP_STREAM, spec.seed, j])
        draws.append({k: r.draw(float(rng.uniform())) for k, r in spec.random.items()})
    return [{**g, **d} for g in grid for d in draws]


def with_settings(base: Mapping[str, Any], params: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with each dotted setting of ``params`` set (a preset name becomes ``{preset: name}``)."""
    out = copy.deepcopy(dict(base))
    for key, val in params.items():
        *head, last = key.split(".")
        d = out
        for part in head:
            sub = d.get(part)
            d[part] = {"preset": sub} if isinstance(sub, str) else dict(sub or {})
            d = d[part]
        d[last] = val
    return out


def plan(spec: SweepSpec, keep_arrays: bool = False) -> list[SweepRun]:
    """Every run of the sweep: scene-major, then parameter points, then seeds."""
    base = dict(spec.base) | ({"duration": spec.duration} if spec.duration is not None else {})
    points = param_points(spec)
    runs = []
    for name in spec.scenes:
        scene = load_scene(name)
        stem = re.sub(r"[^A-Za-z0-9_-]+", "_", Path(name).stem) or "scene"
        starts = {s: random_start(scene, s).to_dict() for s in spec.seeds}
        for params in points:
            run = json.loads(json.dumps(with_settings(base, params)))
            for s in spec.seeds:
                ident = {"scene": starts[s], "seed": s, "run": run}
                runs.append(SweepRun(f"{stem}-{_hash(ident)[:12]}", name, s, params, ident, keep_arrays))
    return runs


def one_line(exc: BaseException) -> str:
    """``Type: first line of the message``."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


def simulate_run(run: SweepRun) -> dict[str, Any]:
    """Worker: simulate one run; a run that raises comes back as ``status: failed`` with its error.

    Returns
    -------
    dict
        ``status``, ``error``, ``metrics``, ``config`` and ``npz`` (bytes with ``keep_arrays``).
    """
    from ergoprobe.sim import simulate

    try:
        scene = scene_from_dict(run.identity["scene"], source=f"run {run.run_id}")
        cfg = config_from_dict(run.identity["run"], source=f"run {run.run_id}")
        result = simulate(scene, cfg, seed=run.seed)
    except Exception as exc:
        return {"status": "failed", "error": one_line(exc)}
    npz = None
    if run.keep_arrays:
        buf = io.BytesIO()
        np.savez_compressed(buf, **result.arrays)
        npz = buf.getvalue()
    return {"status": "ok", "error": None, "metrics": result.metrics, "config": result.config, "npz": npz}


def save_run(out: Path, run: SweepRun, res: Mapping[str, Any]) -> None:
    """Write a run's files atomically, ``run.json`` (the completion marker) last."""
    d = out / "runs" / run.run_id
    if res["status"] == "ok":
        if res.get("npz") is not None:
            atomic_write_bytes(d / "result.npz", res["npz"])
        atomic_write_json(d / "config.json", res["config"])
        atomic_write_json(d / "metrics.json", res["metrics"])
    record = {"run_id": run.run_id, "scene": run.scene, "seed": run.seed, "params": dict(run.params)}
    atomic_write_json(d / "run.json", {**record, "key": run.key, "status": res["status"], "error": res["error"]})


def load_row(out: Path, run: SweepRun, retry_failed: bool = False) -> dict[str, Any] | None:
    """The finished run's row from its files, or ``None`` when it must (still) run."""
    d = out / "runs" / run.run_id
    try:
        rec = json.loads((d / "run.json").read_text())
        if rec.get("key") != run.key or (retry_failed and rec["status"] != "ok"):
            return None
        metrics = json.loads((d / "metrics.json").read_text()) if rec["status"] == "ok" else {}
    except (OSError, json.JSONDecodeError, KeyError):
        return None  # not there or damaged: run (again)
    return {"run_id": run.run_id, "scene": run.scene, "seed": run.seed, **run.params, "metrics": metrics,
            "status": rec["status"], "error": rec["error"]}  # fmt: skip


def is_timing(column: str) -> bool:
    """Whether a metric column is a wall-clock timing (differs between two runs of one spec)."""
    return column in ("wall_time_s", "real_time_factor") or column.endswith("_ms_median")


def _scalar(v: Any) -> bool:
    return v is None or isinstance(v, bool | int | float | str)


def results_csv(rows: Sequence[Mapping[str, Any]], params: Sequence[str]) -> str:
    """``results.csv``: ``run_id, scene, seed``, the swept settings, every scalar metric (in
    order of first appearance), ``status, error``; floats written exactly (``repr``)."""
    metric_cols: dict[str, None] = {}
    for r in rows:
        for k, v in r["metrics"].items():
            if _scalar(v):
                metric_cols.setdefault(k)
    cols = ["run_id", "scene", "seed", *params, *metric_cols, "status", "error"]

    def cell(v: Any) -> Any:
        if v is None:
            return ""
        if isinstance(v, bool):
            return "true" if v else "false"
        return repr(v) if isinstance(v, float) else v

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        m = r["metrics"]
        w.writerow([cell(m.get(c) if c in metric_cols else r.get(c)) for c in cols])
    return buf.getvalue()


def read_results(out: Path) -> list[dict[str, str]]:
    """The rows of ``out/results.csv`` (strings)."""
    path = Path(out) / RESULTS
    if not path.exists():
        raise ConfigError(f"not a sweep directory (no {RESULTS})", source=str(out))
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


# -- the sweep ----------------------------------------------------------------------------------
@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    out : pathlib.Path
        The result directory.
    rows : list of dict
        Every run's row, in plan order.
    n_run : int
        Runs simulated by this call (the others were finished in ``out``).
    n_failed : int
        Rows whose run raised.
    figure : pathlib.Path or None
        ``sweep.png``, if drawn.
    """

    out: Path
    rows: list[dict[str, Any]]
    n_run: int
    n_failed: int
    figure: Path | None = None


def check_dir(out: Path, spec: SweepSpec) -> None:
    """Refuse a directory holding a sweep of another spec (a spec that only grew is welcome)."""
    path = out / SPEC_FILE
    if not path.exists():
        return
    try:
        old = json.loads(path.read_text())["frame"]
    except (OSError, json.JSONDecodeError, KeyError, TypeError):
        raise ConfigError("is damaged; use another --out or remove it", source=str(path)) from None
    if old != json.loads(json.dumps(spec.frame())):
        diff = [k for k in spec.frame() if json.loads(json.dumps(spec.frame()[k])) != old.get(k)]
        verb = "differs" if len(diff) == 1 else "differ"
        raise ConfigError(
            f"holds a sweep of a different spec ({', '.join(diff)} {verb}; only scenes, seeds, grid values and "
            "samples may grow); use another --out or remove the directory",
            source=str(path),
        )


def run_sweep(
    spec: SweepSpec,
    out: Path,
    executor: ExecutorConfig | None = None,
    keep_arrays: bool = False,
    progress: bool = True,
    figure: bool = True,
    retry_failed: bool = False,
) -> SweepResult:
    """Run (or resume) a sweep into ``out``: the runs not finished yet, then ``results.csv``
    and ``sweep.png``. Interrupted, it still writes ``results.csv`` of the finished runs.

    Parameters
    ----------
    spec
        The sweep.
    out
        Result directory (refused if it holds another spec's sweep).
    executor
        Where the runs go (default: every core of this machine).
    keep_arrays
        Also save each run's ``result.npz``.
    progress
        A progress bar over finished runs.
    figure
        Draw ``sweep.png``.
    retry_failed
        Run again the runs that raised before.
    """
    out = Path(out)
    check_dir(out, spec)
    runs = plan(spec, keep_arrays)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / SPEC_FILE, {"spec": spec.to_dict(), "frame": spec.frame(), "runs": len(runs)})
    rows: dict[int, dict[str, Any]] = {}
    for i, r in enumerate(runs):
        if (row := load_row(out, r, retry_failed)) is not None:
            rows[i] = row
    todo = [i for i in range(len(runs)) if i not in rows]
    last = [time.monotonic()]

    def write_csv() -> None:
        text = results_csv([rows[i] for i in sorted(rows)], spec.params)
        atomic_write_bytes(out / RESULTS, text.encode())
        last[0] = time.monotonic()

    def done(j: int, res: dict[str, Any]) -> None:
        run = runs[todo[j]]
        save_run(out, run, res)
        row = load_row(out, run)
        if row is None:  # pragma: no cover - the files were just written
            raise RuntimeError(f"run {run.run_id}: its files do not read back")
        rows[todo[j]] = row
        if time.monotonic() - last[0] > CSV_EVERY_S:
            write_csv()

    def lost(j: int, exc: BaseException) -> None:  # its workers kept dying: a row, run again next time
        run = runs[todo[j]]
        rows[todo[j]] = {"run_id": run.run_id, "scene": run.scene, "seed": run.seed, **run.params, "metrics": {},
                         "status": "lost", "error": one_line(exc)}  # fmt: skip

    try:
        run_tasks(simulate_run, [runs[i] for i in todo], executor or ExecutorConfig(), done, lost,
                  desc=f"sweep {out.name}", progress=progress)  # fmt: skip
    finally:
        write_csv()
    ordered = [rows[i] for i in range(len(runs))]
    fig = None
    if figure:
        from ergoprobe.plot.sweep import plot_sweep

        fig = plot_sweep(out)
    return SweepResult(out, ordered, len(todo), sum(r["status"] != "ok" for r in ordered), fig)
