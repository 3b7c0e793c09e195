"""Teams of probes and tactile arrays (issue 15, after the paper's closing remark on sensor
arrays): time until the estimate reaches IoU 0.9 against the total number of sensing points,
teams of 1, 2, 4 and 8 probes and the arrays, centralized against decentralized eSAC, on the
clover (and the torus in the full mode). Writes ``fig_team.png``.

Depends on :mod:`ergoprobe.worlds.team` and :mod:`ergoprobe.plot.team`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ergoprobe.experiments.claims import Claim, spread
from ergoprobe.experiments.config import ExperimentConfig
from ergoprobe.experiments.runs import RunSpec, execute, load_metrics, load_result
from ergoprobe.world.scene import load_scene

TITLE = "Teams of probes and tactile arrays"
#: The IoU whose first time is reported (``--quick``'s 3 s runs: a lower one).
IOU_GOAL, QUICK_GOAL = 0.9, 0.5
#: Variants: name -> (probes, array, share_every seconds).
FULL_VARIANTS: dict[str, tuple[int, str | None, float]] = {
    "x1": (1, None, 0.0),
    "x2": (2, None, 0.0),
    "x4": (4, None, 0.0),
    "x8": (8, None, 0.0),
    "x4-decentral": (4, None, 1.0),
    "ring8": (1, "ring8", 0.0),
}
QUICK_VARIANTS: dict[str, tuple[int, str | None, float]] = {
    "x1": (1, None, 0.0),
    "x2": (2, None, 0.0),
    "x2-decentral": (2, None, 0.5),
}
#: scene -> (full duration, quick duration); the torus only in the full mode.
SCENES = {"clover": (15.0, 3.0), "torus": (40.0, None)}
FULL_SEEDS, QUICK_SEEDS = 3, 1
#: 3D variants (the 2D arrays have 3D namesakes only for ring8; cross7 is 3D's own).
TORUS_VARIANTS = {"x1": (1, None, 0.0), "x4": (4, None, 0.0), "cross7": (1, "cross7", 0.0)}


def _variants(scene: str, quick: bool) -> dict[str, tuple[int, str | None, float]]:
    if quick:
        return QUICK_VARIANTS
    return TORUS_VARIANTS if scene == "torus" else FULL_VARIANTS


def _length(config: ExperimentConfig, scene: str) -> float | None:
    full, quick = SCENES[scene]
    base = quick if config.quick else full
    return None if base is None else float(config.duration if config.duration is not None else base)


def plan(config: ExperimentConfig) -> list[RunSpec]:
    """Every variant on every scene of the mode, seeds ``0 .. n - 1`` (the spread starts
    come from the seed)."""
    n = int(config.seeds) if config.seeds is not None else (QUICK_SEEDS if config.quick else FULL_SEEDS)
    from ergoprobe.worlds.team import ArrayConfig, TeamConfig

    specs = []
    for scene_name in SCENES:
        duration = _length(config, scene_name)
        if duration is None:
            continue
        scene = load_scene(scene_name)
        for name, (count, array, share) in _variants(scene_name, config.quick).items():
            extra = {"probes": TeamConfig(count=count, share_every=share), "array": ArrayConfig(array)}
            cfg = config.base.replace(world="team", duration=duration, extra=extra)
            specs += [RunSpec(f"{scene_name}-team-{name}", scene, cfg, s) for s in range(n)]
    return specs


def time_to(t: np.ndarray, iou: np.ndarray, goal: float = IOU_GOAL) -> float:
    """First snapshot time with ``iou >= goal`` (``inf`` if never)."""
    hit = np.flatnonzero(np.asarray(iou) >= goal)
    return float(t[hit[0]]) if hit.size else float("inf")


def _numbers(specs: list[RunSpec], config: ExperimentConfig, goal: float) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for spec in specs:
        row = out.setdefault(spec.name, {"times": [], "ious": []})
        a = load_result(spec, config.runs_dir).arrays
        m = load_metrics(spec, config.runs_dir)
        row["times"].append(time_to(a["snap_t"], a["snap_iou"], goal))
        row["ious"].append(float(m["volume_iou"] if "volume_iou" in m else m["iou"]))
        row["sensing_points"] = int(m["team"]["sensing_points"])
    for row in out.values():
        row["time_to_goal_median"] = float(np.median(row["times"]))
        row["iou"] = spread(row.pop("ious"))
    return out


def _claims(numbers: dict[str, dict[str, Any]], quick: bool, goal: float) -> list[Claim]:
    big = "clover-team-x2" if quick else "clover-team-x4"
    one, many = numbers["clover-team-x1"], numbers[big]
    ratio = many["time_to_goal_median"] / one["time_to_goal_median"]
    claims = [
        Claim(
            "More probes sharing one estimate reach the shape sooner",
            "(an array 'would reduce the error' by larger coverage)",
            f"time to IoU {goal} on the clover, median: {many['time_to_goal_median']:g} s with "
            f"{many['sensing_points']} probes against {one['time_to_goal_median']:g} s with one",
            ratio,
            "<",
            1.0,
            "time ratio < 1",
        )
    ]
    return claims


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Simulate (or reuse) the team runs, draw ``fig_team.png``."""
    from ergoprobe.plot.team import plot_team

    specs = plan(config)
    execute(specs, config.runs_dir, config.n_jobs, config.verbose)
    goal = QUICK_GOAL if config.quick else IOU_GOAL
    numbers = _numbers(specs, config, goal)
    path = plot_team(numbers, goal, config.out / "fig_team.png")
    return {
        "title": TITLE,
        "numbers": {"goal_iou": goal, "variants": numbers},
        "files": [{"path": path.name, "caption": f"Median time to IoU {goal} against sensing points."}],
        "claims": [c.to_dict() for c in _claims(numbers, config.quick, goal)],
        "notes": [
            "Teams start near the scene's start (probes.spread = near); decentralized runs share c_k "
            "every share_every seconds (docs/team.md). A run that never reaches the goal counts as infinite."
        ],
    }


__all__ = ["plan", "run", "time_to"]
