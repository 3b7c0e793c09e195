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
from ergoprobe.experiments.runs import RunSpec, execute, load_metrics, load_result
from ergoprobe.world.scene import load_scene, random_start

TITLE = "Fig. baxterExp on a simulated Baxter arm"
#: The paper's Baxter runs: 60 s per shape; seeds per shape (and ``--quick``'s).
FULL_DURATION, FULL_SEEDS = 60.0, 5
QUICK_DURATION, QUICK_SEEDS = 10.0, 1
#: Detection quality the arm must reach (recall over contact events; false positives over free readings).
RECALL_MIN, FPR_MAX = 0.95, 0.01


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
        "claims": [c.to_dict() for c in _claims(numbers)],
        "notes": notes,
    }


__all__ = ["plan", "requires", "run"]
