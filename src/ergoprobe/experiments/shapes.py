"""Fig. diffShapes: the diamond and the clover over time, and the estimation quality of
the square, the diamond and the clover at the end (median over seeds, random starts);
how much of the estimate is shaped while the probe touches nothing.
Depends on :mod:`ergoprobe.experiments.sweeps` and :mod:`ergoprobe.experiments.analysis`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ergoprobe.experiments.analysis import gamma_change_split
from ergoprobe.experiments.claims import Claim, fmt_spread, spread
from ergoprobe.experiments.config import ExperimentConfig
from ergoprobe.experiments.runs import RunSpec, execute, load_metrics, load_result
from ergoprobe.experiments.sweeps import figure_run, sweep
from ergoprobe.record import RunResult, times_text

TITLE = "Fig. diffShapes: diamond and clover"
FIGURE_SCENES = ("diamond", "clover")
SWEEP_SCENES = ("square", "diamond", "clover")
#: IoU at the end of the run (median over seeds) the issue asks for.
IOU_MIN = 0.9
#: The paper's window of non-contact shaping: "continuous contact motion does not begin until around 6 seconds".
PAPER_WINDOW_S = 6.0
#: Why the free-motion claim fails where it does (measured on the full run; docs/experiments.md).
FREE_MOTION_WHY = (
    "loop differs: our probe first touches the diamond and the clover after 0.3 s (median over the starts; "
    "0.5 s from the figure start) and is in contact in all but about 2 s of the snapshot intervals before 6 s, "
    "where the paper's continuous contact begins around 6 s; contact does the shaping (Gamma -0.063 over the "
    "intervals with contact, -0.0006 over those without, medians), and the contact-free share straddles zero. "
    "The paper's target and level 0.5 (examples/paper-settings.yaml) change nothing here (first contact 0.3 s, "
    "-0.065 against -0.0001)"
)


def plan(config: ExperimentConfig) -> list[RunSpec]:
    """The runs this experiment reads."""
    specs = [figure_run(config, s) for s in FIGURE_SCENES]
    for s in SWEEP_SCENES:
        specs += sweep(config, s)
    return specs


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Simulate (or reuse) the runs, draw ``fig_shapes.png``, return numbers, files and claims."""
    from ergoprobe.plot.shapes import plot_shapes

    execute(plan(config), config.runs_dir, config.executor, config.verbose)
    figs = [load_result(figure_run(config, s), config.runs_dir) for s in FIGURE_SCENES]
    path = config.out / "fig_shapes.png"
    labels = [
        f"{s}: IoU {r.metrics['iou']:.2f}, area err. {100 * r.metrics['area_error']:.0f} %"
        for s, r in zip(FIGURE_SCENES, figs, strict=True)
    ]
    plot_shapes(figs, labels, path)
    numbers: dict[str, Any] = {"figure_runs": _figure_numbers(figs), "sweep": {}}
    claims = []
    windows: list[dict[str, float]] = []
    n_over = 0
    for s in SWEEP_SCENES:
        entry, window = _sweep_numbers(config, s)
        if s in FIGURE_SCENES:
            windows += window
        numbers["sweep"][s] = entry
        n_over += entry["n_overshoot"]
        claims.append(_iou_claim(s, entry, config.run_duration))
    claims.append(_free_motion_claim(windows))
    return {
        "title": TITLE,
        "numbers": numbers,
        "files": [_figure_file(path, config.run_duration)],
        "claims": [c.to_dict() for c in claims],
        "notes": _notes(config, n_over),
    }


def _figure_numbers(figs: list[RunResult]) -> dict[str, dict[str, Any]]:
    """Per figure scene: IoU, area error, first contact and the split Gamma change of its run."""
    out: dict[str, dict[str, Any]] = {}
    for s, r in zip(FIGURE_SCENES, figs, strict=True):
        out[s] = {
            "iou": r.metrics["iou"],
            "area_error": r.metrics["area_error"],
            "first_contact_s": r.metrics["first_contact_s"],
            "gamma_change": gamma_change_split(r),
        }
    return out


def _sweep_numbers(config: ExperimentConfig, s: str) -> tuple[dict[str, Any], list[dict[str, float]]]:
    """The sweep of scene ``s``: its numbers entry and each run's split Gamma change up to ``PAPER_WINDOW_S``."""
    specs = sweep(config, s)
    ms = [load_metrics(sp, config.runs_dir) for sp in specs]
    iou = spread([m["iou"] for m in ms])
    ae = spread([m["area_error"] for m in ms])
    results = [load_result(sp, config.runs_dir) for sp in specs]
    split = [gamma_change_split(r) for r in results]
    window = [gamma_change_split(r, PAPER_WINDOW_S) for r in results]
    # estimate that transiently covers more than the empty estimate misses (it spilled over the workspace)
    overshoot = sum(bool(r.arrays["snap_gamma"].max() > r.arrays["snap_gamma"][0] + 1e-12) for r in results)
    entry = {
        "iou": iou,
        "area_error": ae,
        "gamma_change_free": spread([x["free"] for x in split]),
        "gamma_change_contact": spread([x["contact"] for x in split]),
        "window_s": PAPER_WINDOW_S,
        "window_gamma_change_free": spread([x["free"] for x in window]),
        "window_gamma_change_contact": spread([x["contact"] for x in window]),
        "window_free_time": spread([x["free_time"] for x in window]),
        "first_contact_s": spread([m["first_contact_s"] for m in ms]),
        "n_overshoot": overshoot,
    }
    return entry, window


def _iou_claim(s: str, entry: dict[str, Any], dur: float) -> Claim:
    """The claim that scene ``s`` is estimated: median IoU of its sweep at the end of the run."""
    iou, ae = entry["iou"], entry["area_error"]
    return Claim(
        f"The {s} is estimated (IoU at {dur:g} s)",
        "converges onto the shape (visual)",
        f"IoU median {fmt_spread(iou)}, area error {fmt_spread(ae, 100, 1, ' %')} over {iou['n']} starts",
        iou["median"],
        ">=",
        IOU_MIN,
        f"median IoU >= {IOU_MIN}",
    )


def _free_motion_claim(windows: list[dict[str, float]]) -> Claim:
    """The claim that contact-free motion lowers Gamma before continuous contact (the paper's first
    ``PAPER_WINDOW_S`` seconds; median over the figure scenes' sweeps).

    The paper's statement is about that window ("continuous contact motion does not begin until
    around 6 seconds ... through non-contact motion, the algorithm is able to estimate the
    shapes"); after it, the estimate is refined by contact, which the claim is not about.
    """
    w = PAPER_WINDOW_S
    fc = spread([x["free"] for x in windows])
    cc = spread([x["contact"] for x in windows])
    ft = spread([x["free_time"] for x in windows])
    return Claim(
        f"Non-contact motion reshapes the estimate in the first {w:g} s (diffShapes)",
        f"shapes estimated through non-contact motion before continuous contact (~{w:g} s)",
        f"net change of Gamma from the first contact to {w:g} s summed over the contact-free snapshot intervals: "
        f"median {fmt_spread(fc, digits=4)} over {fc['n']} diamond and clover runs "
        f"({fmt_spread(ft, digits=1, unit=' s')} of such intervals); over the intervals with contact: "
        f"{fmt_spread(cc, digits=4)}",
        fc["median"],
        "<",
        0.0,
        "median change < 0",
        why=FREE_MOTION_WHY,
    )


def _figure_file(path: Path, dur: float) -> dict[str, str]:
    """The figure's entry in the files list, with its caption."""
    rows = " and ".join(FIGURE_SCENES)
    return {
        "path": path.name,
        "caption": (
            f"The {rows} from the paper's start (0.1, 0.1), seed 0, at t = {times_text(dur)}: "
            "posterior (colour), trajectory since the previous panel (magenta), true shape (green), "
            "estimate P >= 0.5 (white); the final estimates are boxed as in the paper."
        ),
    }


def _notes(config: ExperimentConfig, n_over: int) -> list[str]:
    """The notes: sweep runs whose estimate overshot, and how the starts are drawn."""
    return [
        f"In {n_over} of {len(SWEEP_SCENES) * config.n_seeds} sweep runs Gamma rose at some snapshot above "
        "its value for the empty estimate: the estimate briefly spilled over much of the workspace (an early "
        "fit on few samples) and free-space readings then removed it; those runs dominate the range of the "
        "contact-free Gamma change, which is why the claim uses the median.",
        f"The IoU claims use {config.n_seeds} runs per shape, each from a start drawn uniformly from the free "
        "workspace by its seed (without noise the seed alone would change nothing); the figure uses the "
        "paper's start.",
    ]
