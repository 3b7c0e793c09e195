"""Reporting rules compared on the same runs: each run's final Explorer kept, then re-scored.

The reported estimate (the level rule, the move onto the contacts, the tangent-line step)
does not steer the probe, so every rule can be scored on one set of runs, paired, exactly:
this simulates the runs of ``benchmarks/quality.py`` (same names, starts and seeds) once,
keeps each run's final :class:`~ergoprobe.explorer.Explorer` (pickled under ``--out``), and
scores each ``--rule NAME JSON`` on them. A rule sets reporting constants of
:mod:`ergoprobe.explorer` (``FAR_SHIFT``, ``SURFACE_CLIP``, ``TANGENT_LEVEL``,
``TANGENT_PRIOR``, ``LOCAL_PRIOR``, ``NOISY_LEVEL``, ``NOISY_BLUR``, ``SURFACE_PRIOR``,
``SMOOTHED_FAR_SHIFT``, ``PIECE_REACH``, ``UNVISITED_CLOSING``, ``UNVISITED_CLEARANCE``),
reporting keys of the run configuration (``level_width``, ``tangent_width``, ...) and the
level rule (``mode``: ``"surface"``, ``"contacts"`` or a level):

    python benchmarks/rescore.py --shapes paper,held-out --rule default '{}' \\
        --rule contact-level '{"TANGENT_LEVEL": 0}' --jobs 2

The default rule's numbers are those of ``quality.py`` on the same shapes (the same runs).
``--sweep noisy`` or ``--sweep robot`` takes that sweep of ``quality.py --noisy``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pickle
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import quality

from ergoprobe import explorer as explorer_module
from ergoprobe.experiments.runs import RunSpec
from ergoprobe.metrics import area_error, iou
from ergoprobe.sim import eval_grid_for, simulate_full

#: The constants of :mod:`ergoprobe.explorer` a rule may set: they change only the reported estimate.
CONSTANTS = (
    "FAR_SHIFT",
    "SURFACE_CLIP",
    "TANGENT_LEVEL",
    "TANGENT_PRIOR",
    "LOCAL_PRIOR",
    "NOISY_LEVEL",
    "NOISY_BLUR",
    "SURFACE_PRIOR",
    "SMOOTHED_FAR_SHIFT",
    "PIECE_REACH",
    "UNVISITED_CLOSING",
    "UNVISITED_CLEARANCE",
)
#: The run configuration keys a rule may set, for the same reason.
CONFIG_KEYS = ("level_width", "tangent_width", "tangent_width_3d", "contact_level_width_3d")
_DEFAULTS = {k: getattr(explorer_module, k) for k in CONSTANTS}


def check_rule(name: str, rule: dict[str, Any]) -> None:
    """Reject a key that is neither a reporting constant, a reporting key nor ``mode``."""
    bad = sorted(set(rule) - set(CONSTANTS) - set(CONFIG_KEYS) - {"mode"})
    if bad:
        allowed = ", ".join((*CONSTANTS, *CONFIG_KEYS, "mode"))
        raise SystemExit(f"rescore.py: error: --rule {name}: unknown key(s) {', '.join(bad)}; allowed: {allowed}")


def keep(spec: RunSpec, out: Path) -> Path:
    """Simulate ``spec`` on one BLAS thread unless its Explorer is kept already; the pickle's path."""
    path = out / f"{spec.key}.pkl"
    if not path.exists():
        from threadpoolctl import threadpool_limits

        with threadpool_limits(spec.config.threads):
            _, ex = simulate_full(spec.scene, spec.config, spec.seed)
        tmp = path.with_suffix(".tmp")
        tmp.write_bytes(pickle.dumps({"explorer": ex, "scene": spec.scene}))
        os.replace(tmp, path)  # atomic: an interrupted call leaves no half-written run
    return path


def score(path: Path, rule: dict[str, Any]) -> tuple[float, float]:
    """``(IoU, area error)`` of the kept run's final estimate on its evaluation grid under ``rule``.

    Runs in a fresh worker per call (the constants are module state of that worker only).
    """
    for k in CONSTANTS:
        setattr(explorer_module, k, rule.get(k, _DEFAULTS[k]))
    kept = pickle.loads(path.read_bytes())
    ex, scene = kept["explorer"], kept["scene"]
    changes = {k: rule[k] for k in CONFIG_KEYS if k in rule}
    if changes:
        ex.config = dataclasses.replace(ex.config, **changes)
    grid = eval_grid_for(scene.bounds, ex.config)
    true = (scene.sdf(grid.points) <= 0).reshape(grid.shape)
    mask = ex.estimate(grid, rule.get("mode", "surface")).mask
    return iou(mask, true), area_error(mask, true)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rule", nargs=2, action="append", metavar=("NAME", "JSON"), help="a reporting rule to score")
    ap.add_argument("--shapes", default="paper", help="comma-separated shapes or sets (paper, held-out, tuned-3d, ...)")
    ap.add_argument("--sweep", choices=("clean", *quality.NOISY), default="clean")
    ap.add_argument("--changes", default="{}", help="JSON run configuration changes of the kept runs (e.g. a team)")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("runs/rescore"))
    a = ap.parse_args(argv)
    rules = {n: json.loads(j) for n, j in a.rule} if a.rule else {"default": {}}
    for n, r in rules.items():
        check_rule(n, r)
    changes = {**({} if a.sweep == "clean" else quality.NOISY[a.sweep]), **json.loads(a.changes)}
    shapes = [x for s in a.shapes.split(",") for x in quality.SETS.get(s, (s,))]
    a.out.mkdir(parents=True, exist_ok=True)
    specs = {s: quality.specs_for(a.sweep, changes, s, a.seeds, a.duration, a.out / "meshes")[1] for s in shapes}
    with ProcessPoolExecutor(a.jobs) as pool:
        paths = {s: list(pool.map(keep, rs, [a.out] * len(rs))) for s, rs in specs.items()}
    with ProcessPoolExecutor(a.jobs, max_tasks_per_child=1) as pool:
        jobs = {(s, n): [pool.submit(score, p, r) for p in paths[s]] for s in shapes for n, r in rules.items()}
        scores = {k: np.array([f.result() for f in fs]) for k, fs in jobs.items()}
    print(f"| shape | rule | median IoU [min] over {a.seeds} starts | median area error |")
    print("|---|---|---:|---:|")
    for (s, n), v in scores.items():
        print(f"| {s} | {n} | {np.median(v[:, 0]):.3f} [{v[:, 0].min():.3f}] | {100 * np.median(v[:, 1]):.1f} % |")
    print("\n| set | rule | median IoU, all starts | worst start | median area error |\n|---|---|---:|---:|---:|")
    for set_name in a.shapes.split(","):
        members = [s for s in quality.SETS.get(set_name, (set_name,)) if s in shapes]
        for n in rules:
            v = np.concatenate([scores[s, n] for s in members])
            med, worst, err = np.median(v[:, 0]), v[:, 0].min(), 100 * np.median(v[:, 1])
            print(f"| {set_name} | {n} | {med:.3f} | {worst:.3f} | {err:.1f} % |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
