"""The runs behind the experiments: what defines one (:class:`RunSpec`), seeded random
starts, and a resumable, parallel executor that saves each run under ``runs/<name>-<seed>/``.

A run folder is finished when its ``spec.json`` (written last, atomically) equals the spec
asked for; a finished run is loaded instead of simulated again, so an interrupted
``reproduce`` picks up where it stopped. Depends on :mod:`ergoprobe.sim`.
"""

from __future__ import annotations

import json
import multiprocessing
import sys
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ergoprobe import __version__
from ergoprobe.config import RunConfig, config_from_dict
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


def _simulate_one(ident: dict[str, Any], run_dir: str) -> dict[str, Any]:
    """Worker: simulate one run, save it, write ``spec.json`` last; return its metrics.

    Linear algebra runs on one thread whatever ``--jobs`` is: the summation order of a
    threaded BLAS can change the last bits of a result, and the closed loop amplifies them,
    so one thread makes a run the same in a pool and in this process.
    """
    from ergoprobe.sim import simulate

    scene = scene_from_dict(ident["scene"], source="run spec")
    config = config_from_dict(ident["run"], source="run spec")
    result = simulate(scene, config, seed=ident["seed"])  # on config.threads BLAS threads
    out = Path(run_dir)
    result.save(out)
    atomic_write_json(out / "spec.json", ident)
    return result.metrics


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


def execute(specs: Sequence[RunSpec], runs_dir: Path, jobs: int = 1, verbose: bool = True) -> dict[str, int]:
    """Simulate the runs that are not finished yet, ``jobs`` at a time.

    Parameters
    ----------
    specs
        Runs wanted (duplicates allowed).
    runs_dir
        Folder of the run folders.
    jobs
        Worker processes; 1 runs in this process.
    verbose
        Print one line per finished run to stderr.

    Returns
    -------
    dict
        ``{"reused": n, "simulated": m}``.
    """
    todo = [s for s in unique_specs(specs) if not is_finished(s, runs_dir)]
    n_all = len(unique_specs(specs))
    reused = n_all - len(todo)
    if verbose and todo:
        print(f"runs: {n_all} wanted, {reused} already finished, {len(todo)} to simulate", file=sys.stderr)
    t0 = time.perf_counter()

    def report(i: int, spec: RunSpec, m: dict[str, Any]) -> None:
        if verbose:
            print(
                f"  [{i}/{len(todo)}] {spec.key}: IoU {m['iou']:.3f}, area error {100 * m['area_error']:.1f} %, "
                f"{m['wall_time_s']:.1f} s  (elapsed {time.perf_counter() - t0:.0f} s)",
                file=sys.stderr,
            )

    if jobs <= 1 or len(todo) <= 1:
        for i, s in enumerate(todo, 1):
            report(i, s, _simulate_one(s.identity(), str(runs_dir / s.key)))
    else:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=ctx) as ex:
            pending = {ex.submit(_simulate_one, s.identity(), str(runs_dir / s.key)): s for s in todo}
            done_n = 0
            try:
                while pending:
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for f in done:
                        s = pending.pop(f)
                        done_n += 1
                        report(done_n, s, f.result())
            except BaseException:
                for f in pending:
                    f.cancel()
                raise
    return {"reused": reused, "simulated": len(todo)}


def load_result(spec: RunSpec, runs_dir: Path) -> RunResult:
    """The saved run (arrays, configuration, metrics)."""
    return RunResult.load(runs_dir / spec.key)


def load_metrics(spec: RunSpec, runs_dir: Path) -> dict[str, Any]:
    """Only the saved run's ``metrics.json``."""
    return json.loads((runs_dir / spec.key / "metrics.json").read_text())
