"""The paper's experiments, one module each, and :func:`run_all` behind ``ergoprobe reproduce``.

Every module in :data:`EXPERIMENTS` has ``TITLE`` and ``run(config: ExperimentConfig) -> dict``
(``title``, ``numbers``, ``files`` it wrote with captions, ``claims`` as
:meth:`Claim.to_dict <ergoprobe.experiments.claims.Claim.to_dict>`, ``notes``) and may have
``plan(config) -> list[RunSpec]``, the runs it reads, so that :func:`run_all` can simulate
the runs of all experiments in one pool, and ``requires()``, which raises a
:class:`ConfigError` when an optional extra it needs is missing. Adding an experiment is one line here.
"""

from __future__ import annotations

import importlib
import sys
import time
from collections.abc import Sequence
from types import ModuleType
from typing import Any

from ergoprobe import __version__
from ergoprobe.config import RunConfig
from ergoprobe.errors import ConfigError
from ergoprobe.experiments.config import ExperimentConfig
from ergoprobe.experiments.report import load_results, write_report
from ergoprobe.experiments.runs import RunSpec, execute, load_metrics, unique_specs
from ergoprobe.world.scene import random_start

#: Experiment name -> module, in report order.
EXPERIMENTS: dict[str, str] = {
    "fig1": "ergoprobe.experiments.fig1_square",
    "fig1b": "ergoprobe.experiments.fig1b_eid",
    "shapes": "ergoprobe.experiments.shapes",
    "sine": "ergoprobe.experiments.sine",
    "multi": "ergoprobe.experiments.multi",
    "geer_vs_esac": "ergoprobe.experiments.fig_geer_vs_esac",
    "area_table": "ergoprobe.experiments.area_table",
    "gp_svm": "ergoprobe.experiments.fig_gp_svm",
    "torus": "ergoprobe.experiments.torus",
    "baxter": "ergoprobe.experiments.baxter",
    "team": "ergoprobe.experiments.team",
}


def get(name: str) -> ModuleType:
    """The module of experiment ``name``.

    Raises
    ------
    ConfigError
        Unknown name (the message lists the known ones).
    """
    if name not in EXPERIMENTS:
        raise ConfigError(f"unknown experiment {name!r}; allowed: {', '.join(EXPERIMENTS)}")
    return importlib.import_module(EXPERIMENTS[name])


def available(modules: dict[str, ModuleType], named: bool) -> dict[str, ModuleType]:
    """The experiments whose optional extras are installed (``requires()`` passes), checked
    before any run: a named experiment without its extra is an error, one of the default
    set is skipped with a line."""
    out = {}
    for name, mod in modules.items():
        try:
            if hasattr(mod, "requires"):
                mod.requires()
        except ConfigError as exc:
            if named:
                raise
            print(f"{name}: skipped, {exc.message}", file=sys.stderr)
            continue
        out[name] = mod
    return out


def config_changes(base: RunConfig) -> list[str]:
    """The settings of ``base`` that differ from the defaults, as ``"key = value"`` (dotted keys)."""
    ref, got = _flat(RunConfig().to_dict()), _flat(base.to_dict())
    return [f"{k} = {got.get(k)!r}" for k in sorted(set(ref) | set(got)) if ref.get(k) != got.get(k)]


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out |= _flat(v, f"{prefix}{k}.")
        else:
            out[f"{prefix}{k}"] = v
    return out


def run_all(names: Sequence[str] | None, config: ExperimentConfig) -> dict[str, dict[str, Any]]:
    """Run experiments (all when ``names`` is empty) and write ``report.md``.

    The runs of all the experiments are simulated first, on one executor (``config.n_jobs``
    processes, or ``config.scheduler``'s Dask cluster); finished runs in ``config.out/runs``
    are reused. Each experiment's result is saved to ``config.out/results/<name>.json``; the
    report covers every experiment whose result is there.

    Returns
    -------
    dict
        Experiment name -> its result mapping.
    """
    from ergoprobe.record import atomic_write_json

    t0 = time.perf_counter()
    chosen = list(dict.fromkeys(names or EXPERIMENTS))
    modules = available({n: get(n) for n in chosen}, named=bool(names))
    config.out.mkdir(parents=True, exist_ok=True)
    specs: list[RunSpec] = []
    for mod in modules.values():
        if hasattr(mod, "plan"):
            specs += mod.plan(config)
    stats = execute(specs, config.runs_dir, config.executor, config.verbose)
    out: dict[str, dict[str, Any]] = {}
    for name, mod in modules.items():
        t_e = time.perf_counter()
        res = dict(mod.run(config))
        res |= {
            "name": name,
            "command": config.command,
            "mode": config.mode,
            "version": __version__,
            "run_duration": config.run_duration,
            "n_seeds": config.n_seeds,
            "wall_s": time.perf_counter() - t_e,
        }
        atomic_write_json(config.results_dir / f"{name}.json", res)
        out[name] = res
        if config.verbose:
            n_hold = sum(c["holds"] for c in res["claims"])
            print(f"{name}: {n_hold}/{len(res['claims'])} claims hold", file=sys.stderr)
    header = {
        "version": __version__,
        "command": config.command,
        "mode": config.mode,
        "run_duration": config.run_duration,
        "n_seeds": config.n_seeds,
        "jobs": config.n_jobs,
        "wall_s": time.perf_counter() - t0,
        "runs": stats,
        "config_changes": config_changes(config.base),
        **({"scheduler": sched} if (sched := config.executor.resolved().scheduler) else {}),
        "sim_wall_s": sum(load_metrics(s, config.runs_dir)["wall_time_s"] for s in unique_specs(specs)),
    }
    write_report(config.out, load_results(config.results_dir, EXPERIMENTS), header)
    atomic_write_json(config.out / "reproduce.json", header)
    return out


__all__ = ["EXPERIMENTS", "ExperimentConfig", "RunSpec", "execute", "get", "random_start", "run_all"]
