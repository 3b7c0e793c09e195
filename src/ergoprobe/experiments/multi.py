"""Fig. mult_obj: three objects, no prior on how many there are. Every object must be found
(touched), and late in the run the probe must share its contacts among all of them.
One figure run (the paper's start) and a seed sweep with random starts.
Depends on :mod:`ergoprobe.experiments.sweeps`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ergoprobe.experiments.claims import Claim, fmt_spread, spread
from ergoprobe.experiments.config import ExperimentConfig
from ergoprobe.experiments.runs import RunSpec, execute, load_metrics, load_result
from ergoprobe.experiments.sweeps import figure_run, sweep
from ergoprobe.record import RunResult, times_text

TITLE = "Fig. mult_obj: several objects"
#: The paper's window in which the time is shared among the objects, as shares of 30 s.
LATE = (11.0 / 30.0, 1.0)
#: Least share of the late contacts every object must get.
SHARE_MIN = 0.1
#: The paper finds the last object between 2 and 6 s. Judged on the sweep's median: the paper's objects
#: are "allocated randomly" and its start is not given, and one run from one start is chaotic (from
#: (0.1, 0.1) the last first contact moves from 9.95 to 3.21 s when only the actuator limit changes).
PAPER_ALL_FOUND_S = 6.0
#: Why the claim fails (measured on the full run; docs/experiments.md).
ALL_FOUND_WHY = (
    "loop differs: the paper's 6 s is one run; over 10 random starts our loop's median is longer (9.9 s with the "
    "actuator limit 4). The paper's target and level 0.5 "
    "(examples/paper-settings.yaml) give the paper's run from (0.1, 0.1), first contacts at 1.12, 4.10 and "
    "5.15 s, but a median of 21.2 s over the random starts (4 of 10 never touch all three in 30 s): "
    "our uniform share is what finds the objects not found yet"
)


def plan(config: ExperimentConfig) -> list[RunSpec]:
    """The runs this experiment reads."""
    return [figure_run(config, "multi"), *sweep(config, "multi")]


def late_contact_shares(result: RunResult) -> list[float]:
    """Share of the contact steps on each object in the late window ``LATE`` of the run."""
    a = result.arrays
    t, hit = a["t"], a["object_hit"]
    dur = float(t[-1] + float(result.config["run"]["dt"]))
    sel = (t >= LATE[0] * dur) & (t <= LATE[1] * dur) & (hit >= 0)
    n_obj = len(result.metrics["detection_times"])
    counts = np.bincount(hit[sel].astype(int), minlength=n_obj)
    total = counts.sum()
    return [float(c / total) if total else 0.0 for c in counts]


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Simulate (or reuse) the runs, draw ``fig_multi.png``, return numbers, files and claims."""
    from ergoprobe.plot.shapes import plot_multi

    fig_spec, sweep_specs = figure_run(config, "multi"), sweep(config, "multi")
    execute([fig_spec, *sweep_specs], config.runs_dir, config.executor, config.verbose)
    res = load_result(fig_spec, config.runs_dir)
    path = config.out / "fig_multi.png"
    plot_multi(res, path)
    m = res.metrics
    shares = late_contact_shares(res)
    ms = [load_metrics(s, config.runs_dir) for s in sweep_specs]
    sweep_shares = [min(late_contact_shares(load_result(s, config.runs_dir))) for s in sweep_specs]
    dur = config.run_duration
    det = ", ".join("never" if d is None else f"{d:.2f} s" for d in m["detection_times"])
    numbers = _numbers(m, shares, ms, sweep_shares)
    claims = _claims(m, ms, numbers, sweep_shares, det, dur)
    return {
        "title": TITLE,
        "numbers": numbers,
        "files": [_figure_file(path, dur, det)],
        "claims": [c.to_dict() for c in claims],
        "notes": [
            "An object is found when the probe first touches it (true contact). Contact shares count control "
            f"steps in contact per object in {_late_window(dur)}."
        ],
    }


def _late_window(dur: float) -> str:
    """The late window ``LATE`` of a run of ``dur`` seconds, as text."""
    return f"{LATE[0] * dur:.0f}-{dur:g} s"


def _numbers(
    m: dict[str, Any], shares: list[float], ms: list[dict[str, Any]], sweep_shares: list[float]
) -> dict[str, Any]:
    """The figure run's numbers (metrics ``m``, late ``shares``) and the sweep's (metrics ``ms``,
    smallest late share per run ``sweep_shares``)."""
    all_found = [bool(x["all_detected"]) for x in ms]
    t_all = spread([x["time_all_detected"] for x in ms if x["all_detected"]])
    return {
        "figure_run": {
            "detection_times": m["detection_times"],
            "time_all_detected": m["time_all_detected"],
            "late_contact_shares": shares,
            "iou": m["iou"],
            "per_object_iou": [o["iou"] for o in m["per_object"]],
        },
        "sweep": {
            "fraction_all_detected": float(np.mean(all_found)) if all_found else float("nan"),
            "time_all_detected": t_all,
            "min_late_share": spread(sweep_shares),
            "iou": spread([x["iou"] for x in ms]),
        },
    }


def _claims(
    m: dict[str, Any],
    ms: list[dict[str, Any]],
    numbers: dict[str, Any],
    sweep_shares: list[float],
    det: str,
    dur: float,
) -> list[Claim]:
    """Every object found, the last one within 6 s, and the late contacts shared among all."""
    all_found = [bool(x["all_detected"]) for x in ms]
    t_all = numbers["sweep"]["time_all_detected"]
    shares = numbers["figure_run"]["late_contact_shares"]
    frac = numbers["sweep"]["fraction_all_detected"]
    # a run that never found every object counts as later than any that did
    t_runs = [float("inf") if x["time_all_detected"] is None else float(x["time_all_detected"]) for x in ms]
    return [
        Claim(
            "Every object is found, with no prior on their number (Fig. mult_obj)",
            "all three found",
            f"all {m['n_objects']} objects touched in {sum(all_found)} of {len(all_found)} runs from random starts "
            f"(time to the last one: median {fmt_spread(t_all, digits=1, unit=' s')}); figure run: {det}",
            frac,
            ">=",
            1.0,
            "all runs find every object",
        ),
        Claim(
            "The last object is found within 6 s (Fig. mult_obj)",
            "first at ~1 s, the other two between 2 and 6 s",
            f"time to the last object from random starts: median {fmt_spread(t_all, digits=1, unit=' s')} "
            f"({sum(t <= PAPER_ALL_FOUND_S for t in t_runs)} of {len(t_runs)} runs within "
            f"{PAPER_ALL_FOUND_S:g} s); figure run: first contacts at {det}",
            float(np.median(t_runs)) if t_runs else float("nan"),
            "<=",
            PAPER_ALL_FOUND_S,
            f"median time to the last object <= {PAPER_ALL_FOUND_S:g} s",
            why=ALL_FOUND_WHY,
        ),
        Claim(
            "Late in the run the time is shared among all objects (Fig. mult_obj)",
            "distributes the time amongst the three shapes (11-30 s)",
            f"smallest share of the contacts in {_late_window(dur)} on one object: figure run {min(shares):.2f}, "
            f"random starts median {fmt_spread(numbers['sweep']['min_late_share'], digits=2)}",
            float(np.median(sweep_shares)) if sweep_shares else float("nan"),
            ">=",
            SHARE_MIN,
            f"median smallest share >= {SHARE_MIN}",
        ),
    ]


def _figure_file(path: Path, dur: float, det: str) -> dict[str, str]:
    """The figure's entry in the files list, with its caption (first contacts ``det``)."""
    return {
        "path": path.name,
        "caption": (
            f"Three objects (a disc, a rotated square, a triangle; numbered in the first panel) at t = "
            f"{times_text(dur)} from the start (0.1, 0.1), seed 0; the estimator is not told how "
            "many objects there are. Below: Gamma(t), the first contact with each object (dashed) and the "
            f"contact steps per object (ticks). First contacts: {det}."
        ),
    }
