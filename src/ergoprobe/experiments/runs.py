"""The runs behind the experiments: what defines one (:class:`RunSpec`), and :func:`execute`,
which simulates the unfinished ones on :mod:`ergoprobe.executor` and saves each under
``runs/<name>-<seed>/``.

A run folder is finished when its ``spec.json`` (written last, atomically) equals the spec
asked for; a finished run is loaded instead of simulated again, so an interrupted
``reproduce`` picks up where it stopped. Depends on :mod:`ergoprobe.sim`.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ergoprobe import __version__
from ergoprobe.config import RunConfig, config_from_dict
from ergoprobe.executor import ExecutorConfig, run_tasks, write_line
from ergoprobe.record import RunResult, atomic_write_json
from ergoprobe.world.scene import Scene, scene_from_dict


@dataclass(frozen=True, eq=False)
class RunSpec:
    """One closed-loop run: a scene, a configuration and a seed.

    Attributes
    ----------
    name
        Run family, e.g. ``"square-rs"``; the folder is ``runs/<name>-<seed>``.
    scene
        The world, start included.
    config
        The run configuration.
    seed
        Seed of the run's generator.
    """

    name: str
    scene: Scene
    config: RunConfig
    seed: int

    @property
    def key(self) -> str:
        """Folder name ``<name>-<seed>``."""
        return f"{self.name}-{self.seed}"

    def identity(self) -> dict[str, Any]:
        """JSON-ready mapping that defines the run (what ``spec.json`` holds)."""
        return json.loads(
            json.dumps(
                {
                    "version": __version__,
                    "seed": int(self.seed),
                    "scene": self.scene.to_dict(),
                    "run": self.config.to_dict(),
                },
                default=_plain,
            )
        )


def _plain(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.integer | np.floating | np.bool_):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def is_finished(spec: RunSpec, runs_dir: Path) -> bool:
    """Whether ``runs_dir/<key>`` holds this exact run, finished."""
    f = runs_dir / spec.key / "spec.json"
    if not f.exists():
        return False
    try:
        return json.loads(f.read_text()) == spec.identity()
    except (OSError, json.JSONDecodeError):
        return False


def _simulate_one(ident: dict[str, Any]) -> RunResult:
    """Worker: simulate one run from its identity (the caller saves it).

    Linear algebra runs on one thread whatever ``--jobs`` is: the summation order of a
    threaded BLAS can change the last bits of a result, and the closed loop amplifies them,
    so one thread makes a run the same in a pool, on a Dask worker and in this process.
    """
    from ergoprobe.sim import simulate

    scene = scene_from_dict(ident["scene"], source="run spec")
    config = config_from_dict(ident["run"], source="run spec")
    return simulate(scene, config, seed=ident["seed"])  # on config.threads BLAS threads


def save_run(result: RunResult, ident: dict[str, Any], run_dir: Path) -> None:
    """Write the run's files, ``spec.json`` (the completion marker) last."""
    result.save(run_dir)
    atomic_write_json(run_dir / "spec.json", ident)


def unique_specs(specs: Iterable[RunSpec]) -> list[RunSpec]:
    """Specs with duplicates (same folder) removed; the same folder with two definitions is an error."""
    seen: dict[str, RunSpec] = {}
    for s in specs:
        if s.key in seen:
            if seen[s.key].identity() != s.identity():
                raise ValueError(f"two different runs named {s.key}")
            continue
        seen[s.key] = s
    return list(seen.values())


def execute(
    specs: Sequence[RunSpec], runs_dir: Path, jobs: int | ExecutorConfig = 1, verbose: bool = True
) -> dict[str, int]:
    """Simulate the runs that are not finished yet, on local processes or a Dask cluster.

    Parameters
    ----------
    specs
        Runs wanted (duplicates allowed).
    runs_dir
        Folder of the run folders.
    jobs
        Worker processes (1 runs in this process), or where to run (:class:`ExecutorConfig`).
    verbose
        A progress bar and one line per finished run on stderr.

    Returns
    -------
    dict
        ``{"reused": n, "simulated": m}``.
    """
    ex = jobs if isinstance(jobs, ExecutorConfig) else ExecutorConfig(jobs=max(1, int(jobs)))
    todo = [s for s in unique_specs(specs) if not is_finished(s, runs_dir)]
    n_all = len(unique_specs(specs))
    reused = n_all - len(todo)
    if verbose and todo:
        print(f"runs: {n_all} wanted, {reused} already finished, {len(todo)} to simulate", file=sys.stderr)
    t0 = time.perf_counter()
    idents = [s.identity() for s in todo]
    n_done = 0

    def done(i: int, result: RunResult) -> None:
        nonlocal n_done
        save_run(result, idents[i], runs_dir / todo[i].key)
        n_done += 1
        if verbose:
            m = result.metrics
            write_line(
                f"  [{n_done}/{len(todo)}] {todo[i].key}: IoU {m['iou']:.3f}, "
                f"area error {100 * m['area_error']:.1f} %, {m['wall_time_s']:.1f} s  "
                f"(elapsed {time.perf_counter() - t0:.0f} s)"
            )

    run_tasks(_simulate_one, idents, ex, done, desc="runs", progress=verbose)
    return {"reused": reused, "simulated": len(todo)}


def load_result(spec: RunSpec, runs_dir: Path) -> RunResult:
    """The saved run (arrays, configuration, metrics)."""
    return RunResult.load(runs_dir / spec.key)


def load_metrics(spec: RunSpec, runs_dir: Path) -> dict[str, Any]:
    """Only the saved run's ``metrics.json``."""
    return json.loads((runs_dir / spec.key / "metrics.json").read_text())
