"""Fig. baxterExp on a simulated Baxter arm (MuJoCo, extra ``arm``): the circle, the triangle
and the square probed by the arm with contact felt through joint torques and odometry
error; area errors against the paper's 2.5 / 7.5 / 10 %, contact detection against
MuJoCo's true contacts. Writes ``fig_baxter.png``.

Seed 0 starts at each scene's own start; the other seeds start at a free position drawn
from the seed. Depends on :mod:`ergoprobe.worlds.arm` and :mod:`ergoprobe.plot.baxter`.
"""

from __future__ import annotations

from typing import Any

from ergoprobe.experiments.area_table import PAPER
from ergoprobe.experiments.claims import Claim, fmt_spread, spread
from ergoprobe.experiments.config import ExperimentConfig
from ergoprobe.experiments.fig1b_eid import polygon_corner_edge_ratio
from ergoprobe.experiments.runs import RunSpec, execute, load_metrics, load_result
from ergoprobe.grid import Grid
from ergoprobe.record import RunResult
from ergoprobe.world.scene import load_scene, random_start

TITLE = "Fig. baxterExp on a simulated Baxter arm"
#: Why the corner claim fails where it does (measured on the full run; docs/experiments.md).
CORNER_WHY = (
    "loop differs: the posterior is high outside a corner only while the corner is unsearched (the paper's own "
    "explanation); our probe searches them, and a fitted SVM posterior rounds searched corners (Fig. 1's square: "
    "see that claim). On the arm the ratio of each of the five 60 s runs moves with every change of the loop "
    "(between 0.4 and 1.5 at the end over the changes measured; docs/experiments.md)"
)
#: The paper's Baxter runs: 60 s per shape; seeds per shape (and ``--quick``'s).
FULL_DURATION, FULL_SEEDS = 60.0, 5
QUICK_DURATION, QUICK_SEEDS = 10.0, 1
#: Detection quality the arm must reach (recall over contact events; false positives over free readings).
RECALL_MIN, FPR_MAX = 0.95, 0.01
#: The shape whose final posterior "extends outwards along the three corners".
CORNER_SHAPE = "triangle"


def requires() -> None:
    """Fail before any run when MuJoCo is missing (a one-line error naming the extra)."""
    from ergoprobe.worlds.arm.world import import_mujoco

    import_mujoco()


def _length(config: ExperimentConfig) -> tuple[float, int]:
    d = config.duration if config.duration is not None else (QUICK_DURATION if config.quick else FULL_DURATION)
    n = int(config.seeds) if config.seeds is not None else (QUICK_SEEDS if config.quick else FULL_SEEDS)
    return float(d), n


def plan(config: ExperimentConfig) -> list[RunSpec]:
    """The arm runs: every paper shape, seeds ``0 .. n - 1``."""
    duration, n = _length(config)
    cfg = config.base.replace(world="arm", duration=duration)
    specs = []
    for shape in PAPER:
        sc = load_scene(shape)
        specs += [RunSpec(f"{shape}-arm", sc if s == 0 else random_start(sc, s), cfg, s) for s in range(n)]
    return specs


def _numbers(ms: list[dict[str, Any]]) -> dict[str, Any]:
    det = [m["contact_detection"] for m in ms]
    return {
        "area_error": spread([m["area_error"] for m in ms]),
        "iou": spread([m["iou"] for m in ms]),
        "recall": spread([d["recall"] for d in det if d["recall"] is not None]),
        "false_positive_rate": spread([d["false_positive_rate"] for d in det]),
        "latency_ms": spread([d["latency_ms_median"] for d in det if d["latency_ms_median"] is not None]),
        "ee_position_error_mm": spread([m["ee_position_error_mm_median"] for m in ms]),
        "real_time_factor": spread([m["real_time_factor"] for m in ms]),
    }


def corner_ratio(result: RunResult) -> float:
    """Final posterior just outside the corners over that outside the edge midpoints
    (:func:`~ergoprobe.experiments.fig1b_eid.polygon_corner_edge_ratio`) of a run of one polygon."""
    from ergoprobe.plot.common import scene_of

    scene = scene_of(result.config)
    grid = Grid(scene.bounds, tuple(result.config["target_grid"]))
    return polygon_corner_edge_ratio(result.arrays["snap_P"][-1].astype(float), scene.objects[0].vertices, grid)


def _corner_claim(ratios: dict[str, Any]) -> Claim:
    """The triangle's final posterior is higher outside its corners than outside its edges (median over seeds)."""
    return Claim(
        f"The {CORNER_SHAPE}'s posterior extends outwards along its corners (Fig. baxterExp)",
        "extends outwards along the three corners (visual)",
        f"final posterior just outside the corners / outside the edge midpoints: median {fmt_spread(ratios, digits=2)} "
        f"over {ratios['n']} arm runs",
        ratios["median"],
        ">",
        1.0,
        "median ratio > 1",
        why=CORNER_WHY,
    )


def _claims(numbers: dict[str, dict[str, Any]]) -> list[Claim]:
    claims = []
    for shape, paper in PAPER.items():
        ae = numbers[shape]["area_error"]
        claims.append(
            Claim(
                f"Area error of the {shape} on the arm below the paper's",
                f"within {100 * paper:.1f} % (Baxter)",
                f"median {fmt_spread(ae, 100, 1, ' %')} over {ae['n']} runs; IoU {fmt_spread(numbers[shape]['iou'])}",
                ae["median"],
                "<",
                paper,
                f"median < {100 * paper:.1f} %",
            )
        )
    recall = [v["recall"]["min"] for v in numbers.values()]
    fpr = [v["false_positive_rate"]["max"] for v in numbers.values()]
    claims.append(
        Claim(
            "Collisions are detected from joint torques",
            "rapidly changing torques at the joints near the end-effector",
            f"contact-event recall at least {min(recall):.3f} in every run (momentum observer)",
            float(min(recall)),
            ">=",
            RECALL_MIN,
            f"worst recall >= {RECALL_MIN}",
        )
    )
    claims.append(
        Claim(
            "Few false collisions in free motion",
            "(implied: the estimates match)",
            f"false-positive rate at most {max(fpr):.4f} of free readings in every run",
            max(fpr),
            "<=",
            FPR_MAX,
            f"worst false-positive rate <= {FPR_MAX}",
        )
    )
    return claims


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Simulate (or reuse) the arm runs, render the arm, draw ``fig_baxter.png``."""
    from ergoprobe.plot.baxter import plot_baxter
    from ergoprobe.worlds.arm.render import render_states
    from ergoprobe.worlds.arm.world import Arm

    specs = plan(config)
    execute(specs, config.runs_dir, config.executor, config.verbose)
    duration, n = _length(config)
    numbers = {
        shape: _numbers([load_metrics(s, config.runs_dir) for s in specs if s.name == f"{shape}-arm"])
        for shape in PAPER
    }
    ratios = spread([corner_ratio(load_result(s, config.runs_dir)) for s in specs if s.name == f"{CORNER_SHAPE}-arm"])
    numbers[CORNER_SHAPE]["corner_ratio"] = ratios
    firsts = {shape: load_result(specs[i * n], config.runs_dir) for i, shape in enumerate(PAPER)}
    shape = list(PAPER)[-1]  # the square's seed-0 run, rendered at its end
    spec = specs[(len(PAPER) - 1) * n]
    frames = render_states(Arm(spec.scene, spec.config), firsts[shape].arrays["arm_qpos"][-1:])
    image = frames if isinstance(frames, str) else frames[0]
    path = plot_baxter(firsts, image, config.out / "fig_baxter.png")
    notes = [
        f"{n} runs of {duration:g} s per shape on the simulated arm (seed 0 from the scene's start, the others "
        "from random starts); contact only from the joint-torque residual, encoders with a fixed bias and noise "
        "(docs/arm.md)."
    ]
    if isinstance(image, str):
        notes.append(f"fig_baxter.png has no rendered panel: {image}.")
    return {
        "title": TITLE,
        "numbers": {"duration": duration, "seeds": n, "shapes": numbers},
        "files": [{"path": path.name, "caption": "The arm at the end and each shape's final posterior and estimate."}],
        "claims": [c.to_dict() for c in [*_claims(numbers), _corner_claim(ratios)]],
        "notes": notes,
    }


__all__ = ["plan", "requires", "run"]
