"""Estimation quality over many starts: the closed loop is chaotic, so compare settings here.

A change in the last bit of one contact moves a single run's IoU by a few hundredths, so a
setting is judged by the median over random starts, not by one run. For every variant and
shape this runs the built-in scene from its own start (seed 0) and from ``--seeds`` starts
drawn uniformly from the free workspace (the starts of ``ergoprobe reproduce``), then prints
a table and writes JSON. Runs are saved under ``--out`` and reused on a second call.

    python benchmarks/quality.py                          # default vs the paper's level, 10 starts
    python benchmarks/quality.py --variant k15 '{"K": 15}' --seeds 20 --jobs 2
    python benchmarks/quality.py --shapes clover --errors docs/img   # + where each start errs
    python benchmarks/quality.py --shapes held-out                 # the held-out shapes
    python benchmarks/quality.py --shapes tuned-3d,held-out-3d --duration 40 --seeds 5   # 3D
    python benchmarks/quality.py --scheduler tcp://HOST:8786       # the runs on a Dask cluster

Each variant is a name and a JSON mapping of ``RunConfig`` keys laid over the defaults.
``--shapes`` takes built-in scene names and the names of :data:`HELD_OUT`, shapes made for
judging settings that were tuned on the paper's shapes: no setting is ever tuned on them.
``paper`` and ``held-out`` name the two 2D sets; ``tuned-3d`` (the torus, which the 3D
settings were tuned on) and ``held-out-3d`` (:data:`HELD_OUT_3D`, meshes need trimesh) the
3D ones. ``--noisy`` adds the noisy sweep of
``ergoprobe reproduce`` (3 % flips, position noise 0.02) or ``--sensing robot`` to every
variant: each variant is run under both, instead of clean.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from ergoprobe.config import config_from_dict
from ergoprobe.errors import ConfigError
from ergoprobe.executor import ExecutorConfig
from ergoprobe.experiments.runs import RunSpec, execute, load_metrics, load_result
from ergoprobe.record import atomic_write_json
from ergoprobe.recorder import RULES
from ergoprobe.world.scene import Scene, load_scene, random_start
from ergoprobe.world.shapes import Box, Circle, Ellipse, Polygon

SHAPES = ("square", "circle", "triangle", "diamond", "clover")
DEFAULT_VARIANTS = {"default": {}, "paper-level": {"estimate_level": 0.5}}
#: The noisy sweep of ``ergoprobe reproduce`` and the robot preset, laid over a variant by ``--noisy``.
NOISY = {"noisy": {"noise": 0.03, "position_noise": 0.02}, "robot": {"sensing": "robot"}}


def _regular(c: tuple[float, float], r: float, k: int, phase: float = 0.0) -> np.ndarray:
    a = phase + np.arange(k) * 2 * np.pi / k
    return np.stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a)], 1)


def _star(c: tuple[float, float], r_out: float, r_in: float, k: int = 5) -> np.ndarray:
    a = np.pi / 2 + np.arange(2 * k) * np.pi / k
    r = np.where(np.arange(2 * k) % 2 == 0, r_out, r_in)
    return np.stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a)], 1)


def _held_out() -> dict[str, Scene]:
    """2D shapes never tuned on, unlike the paper's five: a star, a thin bar, an L, a rotated
    ellipse, a hexagon and a pair of objects, each in the unit workspace, start (0.1, 0.1)."""
    start, b = np.array([0.1, 0.1]), np.array([[0.0, 1.0], [0.0, 1.0]])
    L = np.array([[0.32, 0.3], [0.68, 0.3], [0.68, 0.42], [0.45, 0.42], [0.45, 0.7], [0.32, 0.7]])
    objs = {
        "star": (Polygon(_star((0.5, 0.5), 0.22, 0.1)),),
        "bar": (Box(np.array([0.5, 0.5]), np.array([0.44, 0.07]), 30.0),),
        "ell": (Polygon(L),),
        "ellipse": (Ellipse(np.array([0.5, 0.5]), np.array([0.2, 0.1]), -35.0),),
        "hexagon": (Polygon(_regular((0.5, 0.5), 0.17, 6, 0.2)),),
        "pair": (Circle(np.array([0.32, 0.62]), 0.1), Box(np.array([0.66, 0.38]), np.array([0.18, 0.14]), 15.0)),
    }
    return {k: Scene(b, v, start, f"held-out {k}", "held out from tuning") for k, v in objs.items()}


HELD_OUT = _held_out()
#: 3D solids never tuned on (the 3D settings were tuned on the torus alone): made from
#: trimesh's primitives, rotated off the axes, plus analytic ones and a two-object scene.
HELD_OUT_3D = ("ball", "box3", "capsule", "cylinder", "annulus", "pair3")
SETS = {"paper": SHAPES, "held-out": tuple(HELD_OUT), "tuned-3d": ("torus",), "held-out-3d": HELD_OUT_3D}


def _rotated(tm, degrees: tuple[float, float, float]):
    """``tm`` rotated by ``degrees`` about x, y and z in turn, about its centroid."""
    from trimesh.transformations import euler_matrix

    tm = tm.copy()
    tm.apply_translation(-tm.centroid)
    tm.apply_transform(euler_matrix(*np.radians(degrees), axes="sxyz"))
    return tm


def _mesh_solids() -> dict:
    """The trimesh solids of :data:`HELD_OUT_3D` (unit-workspace sizes, centred at 0)."""
    import trimesh

    c = trimesh.creation
    return {
        "box3": _rotated(c.box(extents=(0.34, 0.24, 0.16)), (25.0, -20.0, 35.0)),
        "capsule": _rotated(c.capsule(height=0.3, radius=0.09, count=(24, 24)), (60.0, 0.0, 30.0)),
        "cylinder": _rotated(c.cylinder(radius=0.13, height=0.22, sections=48), (35.0, 40.0, 0.0)),
        "annulus": _rotated(c.annulus(r_min=0.09, r_max=0.2, height=0.12, sections=64), (0.0, 30.0, 20.0)),
    }


def held_out_3d(shape: str, mesh_dir: Path) -> Scene:
    """A scene of :data:`HELD_OUT_3D` in the unit cube, start (0.1, 0.1, 0.1); its mesh is
    written to ``mesh_dir`` (STL) the first time, so that the runs' scene files name it."""
    from ergoprobe.world.mesh import load_mesh
    from ergoprobe.world.shapes import Sphere

    start, b, mid = np.full(3, 0.1), np.array([[0.0, 1.0]] * 3), np.full(3, 0.5)
    if shape == "ball":
        objs: tuple = (Sphere(mid, 0.17),)
    elif shape == "pair3":
        box = Box(np.array([0.67, 0.63, 0.5]), np.array([0.2, 0.18, 0.26]))
        objs = (Sphere(np.array([0.32, 0.35, 0.5]), 0.12), box)
    else:
        path = mesh_dir / f"{shape}.stl"
        if not path.is_file():
            mesh_dir.mkdir(parents=True, exist_ok=True)
            _mesh_solids()[shape].export(str(path))
        objs = (load_mesh(path, translate=mid),)
    return Scene(b, objs, start, f"held-out {shape}", "held out from tuning (3D)")


def scene_of(shape: str, mesh_dir: Path = Path("runs/quality/meshes")) -> Scene:
    """A held-out shape by name, else a built-in scene."""
    if shape in HELD_OUT_3D:
        return held_out_3d(shape, mesh_dir)
    return HELD_OUT[shape] if shape in HELD_OUT else load_scene(shape)


def specs_for(
    name: str, changes: dict, shape: str, seeds: int, duration: float, mesh_dir: Path
) -> tuple[RunSpec, list[RunSpec]]:
    """The default-start run and the random-start runs of one variant and shape."""
    cfg = config_from_dict({"duration": duration, **changes}, source=f"variant {name}")
    scene = scene_of(shape, mesh_dir)
    own = RunSpec(f"{name}-{shape}-own", scene, cfg, 0)
    return own, [RunSpec(f"{name}-{shape}-rs", random_start(scene, s), cfg, s) for s in range(seeds)]


def shape_row(m_own: dict, ms: list[dict]) -> dict:
    """One variant and shape: the run's own estimate over the starts, and every level rule's
    (``metrics["estimates"]``, from the same runs)."""
    iou = np.array([m["iou"] for m in ms])
    ae = np.array([m["area_error"] for m in ms])
    rules = {
        r: {k: [m["estimates"][r][k] for m in ms if "estimates" in m] for k in ("iou", "area_error")} for r in RULES
    }
    return {
        "own_iou": m_own["iou"],
        "own_area_error": m_own["area_error"],
        "iou_median": float(np.median(iou)),
        "iou_min": float(iou.min()),
        "iou_max": float(iou.max()),
        "area_error_median": float(np.median(ae)),
        "iou": iou.tolist(),
        "area_error": ae.tolist(),
        "rules": rules,
    }


def print_sets(results: dict, variants: dict, shapes: list[str]) -> None:
    """Per variant and set of shapes: the median IoU over all its starts, the worst shape's
    median and the worst start (also into ``results["sets"]``)."""
    head = "| variant | set | estimate | median IoU, all starts | worst shape median | worst start | median area err. |"
    print("\n" + head)
    print("|---|---|---|---:|---:|---:|---:|")
    for v in variants:
        for name, members in SETS.items():
            rows = [results["shapes"][v][s] for s in members if s in shapes]
            if not rows:
                continue
            for rule in ("run", *RULES):
                per = [r if rule == "run" else r["rules"][rule] for r in rows]
                if any(not p["iou"] for p in per):
                    continue
                summ = {
                    "iou_median": float(np.median(np.concatenate([p["iou"] for p in per]))),
                    "worst_shape_median": float(min(np.median(p["iou"]) for p in per)),
                    "iou_min": float(min(np.min(p["iou"]) for p in per)),
                    "area_error_median": float(np.median(np.concatenate([p["area_error"] for p in per]))),
                    "shapes": len(rows),
                }
                results.setdefault("sets", {}).setdefault(v, {}).setdefault(name, {})[rule] = summ
                print(
                    f"| {v} | {name} ({len(rows)}) | {rule} | {summ['iou_median']:.3f} | "
                    f"{summ['worst_shape_median']:.3f} | {summ['iou_min']:.3f} | "
                    f"{100 * summ['area_error_median']:.1f} % |"
                )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variant", nargs=2, action="append", metavar=("NAME", "JSON"), help="a setting to measure")
    ap.add_argument("--shapes", default="paper", help="comma-separated shapes or sets (paper, held-out)")
    ap.add_argument("--noisy", action="store_true", help="also each variant with the noisy sweep and --sensing robot")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--scheduler", default=None, help="Dask scheduler tcp://HOST:PORT or local:N (default: processes)")
    ap.add_argument("--out", type=Path, default=Path("runs/quality"))
    ap.add_argument("--json", type=Path, default=Path("quality.json"))
    ap.add_argument("--errors", type=Path, metavar="DIR", help="also draw errors_<variant>_<shape>.png of the starts")
    a = ap.parse_args(argv)
    try:
        ex = ExecutorConfig(jobs=a.jobs, scheduler=a.scheduler)
    except ConfigError as exc:
        ap.error(f"--{exc.key}: {exc.message}")
    variants = {n: json.loads(j) for n, j in a.variant} if a.variant else DEFAULT_VARIANTS
    if a.noisy:
        variants = {f"{v}+{k}" if k else v: {**ch, **nz} for v, ch in variants.items() for k, nz in NOISY.items()}
    shapes = [x for s in a.shapes.split(",") for x in SETS.get(s, (s,))]
    t0 = time.perf_counter()
    plan = {
        (v, s): specs_for(v, ch, s, a.seeds, a.duration, a.out / "meshes") for v, ch in variants.items() for s in shapes
    }
    execute([x for own, rs in plan.values() for x in (own, *rs)], a.out, ex, verbose=False)
    results: dict = {"seeds": a.seeds, "duration": a.duration, "variants": variants, "shapes": {}}
    print(
        f"| variant | shape | own start IoU | median IoU [min, max] over {a.seeds} starts | median area error | "
        + " | ".join(f"{r}: median IoU [min] / area error" for r in RULES)
        + " |"
    )
    print("|---|---|---:|---:|---:|" + "---:|" * len(RULES))
    for (v, s), (own, rs) in plan.items():
        row = shape_row(load_metrics(own, a.out), [load_metrics(r, a.out) for r in rs])
        results["shapes"].setdefault(v, {})[s] = row
        cells = [
            f"{np.median(x['iou']):.3f} [{np.min(x['iou']):.3f}] / {100 * np.median(x['area_error']):.1f} %"
            for x in row["rules"].values()
        ]
        print(
            f"| {v} | {s} | {row['own_iou']:.3f} | {row['iou_median']:.3f} [{row['iou_min']:.3f}, "
            f"{row['iou_max']:.3f}] | {100 * row['area_error_median']:.1f} % | " + " | ".join(cells) + " |"
        )
    print_sets(results, variants, shapes)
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
