"""Estimation quality over many starts: the closed loop is chaotic, so compare settings here.

A change in the last bit of one contact moves a single run's IoU by a few hundredths, so a
setting is judged by the median over random starts, not by one run. For every variant and
shape this runs the built-in scene from its own start (seed 0) and from ``--seeds`` starts
drawn uniformly from the free workspace (the starts of ``ergoprobe reproduce``), then prints
a table and writes JSON. Runs are saved under ``--out`` and reused on a second call.

    python benchmarks/quality.py                          # default vs the paper's level, 10 starts
    python benchmarks/quality.py --variant k15 '{"K": 15}' --seeds 20 --jobs 2
    python benchmarks/quality.py --shapes clover --errors docs/img   # + where each start errs

Each variant is a name and a JSON mapping of ``RunConfig`` keys laid over the defaults.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from ergoprobe.config import config_from_dict
from ergoprobe.experiments.runs import RunSpec, execute, load_metrics, load_result
from ergoprobe.record import atomic_write_json
from ergoprobe.world.scene import load_scene, random_start

SHAPES = ("square", "circle", "triangle", "diamond", "clover")
DEFAULT_VARIANTS = {"default": {}, "paper-level": {"estimate_level": 0.5}}


def specs_for(name: str, changes: dict, shape: str, seeds: int, duration: float) -> tuple[RunSpec, list[RunSpec]]:
    """The default-start run and the random-start runs of one variant and shape."""
    cfg = config_from_dict({"duration": duration, **changes}, source=f"variant {name}")
    scene = load_scene(shape)
    own = RunSpec(f"{name}-{shape}-own", scene, cfg, 0)
    return own, [RunSpec(f"{name}-{shape}-rs", random_start(scene, s), cfg, s) for s in range(seeds)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variant", nargs=2, action="append", metavar=("NAME", "JSON"), help="a setting to measure")
    ap.add_argument("--shapes", default=",".join(SHAPES))
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("runs/quality"))
    ap.add_argument("--json", type=Path, default=Path("quality.json"))
    ap.add_argument("--errors", type=Path, metavar="DIR", help="also draw errors_<variant>_<shape>.png of the starts")
    a = ap.parse_args(argv)
    variants = {n: json.loads(j) for n, j in a.variant} if a.variant else DEFAULT_VARIANTS
    shapes = a.shapes.split(",")
    t0 = time.perf_counter()
    plan = {(v, s): specs_for(v, ch, s, a.seeds, a.duration) for v, ch in variants.items() for s in shapes}
    execute([x for own, rs in plan.values() for x in (own, *rs)], a.out, a.jobs, verbose=False)
    results: dict = {"seeds": a.seeds, "duration": a.duration, "variants": variants, "shapes": {}}
    print(f"| variant | shape | own start IoU | median IoU [min, max] over {a.seeds} starts | median area error |")
    print("|---|---|---:|---:|---:|")
    for (v, s), (own, rs) in plan.items():
        m_own = load_metrics(own, a.out)
        ms = [load_metrics(r, a.out) for r in rs]
        iou = np.array([m["iou"] for m in ms])
        ae = np.array([m["area_error"] for m in ms])
        row = {
            "own_iou": m_own["iou"],
            "own_area_error": m_own["area_error"],
            "iou_median": float(np.median(iou)),
            "iou_min": float(iou.min()),
            "iou_max": float(iou.max()),
            "area_error_median": float(np.median(ae)),
            "iou": iou.tolist(),
            "area_error": ae.tolist(),
        }
        results["shapes"].setdefault(v, {})[s] = row
        print(
            f"| {v} | {s} | {row['own_iou']:.3f} | {row['iou_median']:.3f} [{row['iou_min']:.3f}, "
            f"{row['iou_max']:.3f}] | {100 * row['area_error_median']:.1f} % |"
        )
    if a.errors is not None:
        from ergoprobe.plot.errors import plot_error_maps

        a.errors.mkdir(parents=True, exist_ok=True)
        for (v, s), (_, rs) in plan.items():
            path = a.errors / f"errors_{v}_{s}.png"
            plot_error_maps([load_result(r, a.out) for r in rs], [f"start {r.seed}" for r in rs], path)
            print(f"wrote {path}", file=sys.stderr)
    results["wall_s"] = time.perf_counter() - t0
    atomic_write_json(a.json, results)
    print(f"\n{results['wall_s']:.0f} s wall -> {a.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
