"""Fig. sine: a sine-wave surface; the estimate changes while the probe touches nothing.

The paper shows the estimate improving from 4.5 to 6 s without a collision. The claim is
judged on that window when the probe touches nothing in it in our run too: its statement is
about those 1.5 s, and a stretch picked elsewhere answers another question (the first
contact-free stretch after the first contact starts a moment after one touch, when the
estimate rests on a handful of contact samples and barely moves). Where our run has contacts
in the paper's window the claim falls back on the first contact-free stretch of at least
``MIN_FREE`` seconds after the first contact (chosen by position, not by its outcome). Both are
reported, with every contact-free stretch and the net change of Gamma over all of them.
Depends on :mod:`ergoprobe.experiments.analysis`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ergoprobe.experiments.analysis import (
    Interval,
    contact_between_snapshots,
    contact_free_intervals,
    gamma_at,
    gamma_change_split,
)
from ergoprobe.experiments.claims import Claim
from ergoprobe.experiments.config import ExperimentConfig
from ergoprobe.experiments.runs import RunSpec
from ergoprobe.experiments.sweeps import figure_result, figure_run
from ergoprobe.record import RunResult

TITLE = "Fig. sine: estimating without touching"
#: Shortest contact-free stretch reported, seconds (the paper's is 1.5 s).
MIN_FREE = 1.0
PAPER_WINDOW = (4.5, 6.0)
#: Why the claim fails where it does (measured on the full run; docs/experiments.md).
SINE_WHY = (
    "loop differs: our trajectory is not the paper's; where the probe touches the surface inside 4.5-6 s the "
    "claim falls back on the first contact-free stretch, which can start a moment after the first touch, when "
    "the estimate rests on a few samples and barely moves (full run: 1.6-3.2 s, +0.2 %). Every later stretch "
    "improved Gamma, and with the paper's target and level 0.5 all four stretches do"
)


def plan(config: ExperimentConfig) -> list[RunSpec]:
    """The runs this experiment reads."""
    return [figure_run(config, "sine")]


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Simulate (or reuse) the sine run, draw ``fig_sine.png``, report Gamma over a contact-free stretch."""
    from ergoprobe.plot.sine import plot_sine

    res = figure_result(config, "sine")
    free = contact_free_intervals(res, MIN_FREE)
    first = free[0] if free else None
    numbers = _numbers(res, free)
    path = config.out / "fig_sine.png"
    rep = None if first is None else (first.t0, first.t1, first.gamma0, first.gamma1)
    plot_sine(res, path, [(iv.t0, iv.t1) for iv in free], rep)
    worst = max(free, key=lambda iv: iv.change) if free else None
    numbers["largest_rise"] = None if worst is None else {"t0": worst.t0, "t1": worst.t1, "change": worst.change}
    claims = [_claim(numbers, first, worst, len(free))]
    return {
        "title": TITLE,
        "numbers": numbers,
        "files": [_figure_file(path)],
        "claims": [c.to_dict() for c in claims],
        "notes": _notes(),
    }


def _paper_window(res: RunResult) -> dict[str, Any]:
    """Whether the paper's window is contact-free in the run, and Gamma's change over it."""
    st = res.arrays["snap_t"]
    touched = contact_between_snapshots(res)
    w0, w1 = PAPER_WINDOW
    in_w = (st[:-1] >= w0 - 1e-9) & (st[1:] <= w1 + 1e-9)
    window_free = bool(st[-1] >= w1 - 1e-6 and not touched[in_w].any())
    return {
        "contact_free": window_free,
        "gamma0": gamma_at(res, w0),
        "gamma1": gamma_at(res, w1),
        "change": gamma_at(res, w1) - gamma_at(res, w0),
    }


def _numbers(res: RunResult, free: list[Interval]) -> dict[str, Any]:
    """The run's numbers: the contact-free stretches ``free``, the reported (first) one, the paper's window."""
    first = free[0] if free else None
    paper_window = _paper_window(res)
    return {
        "first_contact_s": res.metrics["first_contact_s"],
        "iou": res.metrics["iou"],
        "intervals": [
            {"t0": iv.t0, "t1": iv.t1, "gamma0": iv.gamma0, "gamma1": iv.gamma1, "change": iv.change} for iv in free
        ],
        "n_intervals": len(free),
        "n_intervals_improving": sum(iv.change < 0 for iv in free),
        "reported": None
        if first is None
        else {
            "t0": first.t0,
            "t1": first.t1,
            "gamma0": first.gamma0,
            "gamma1": first.gamma1,
            "change": first.change,
            "relative_change": first.relative_change,
        },
        "paper_window": paper_window,
        "gamma_change": gamma_change_split(res),
    }


def _claim(numbers: dict[str, Any], first: Interval | None, worst: Interval | None, n_free: int) -> Claim:
    """The claim that the estimate improves without contact: over the paper's window when it is
    contact-free in our run, else over the first contact-free stretch of ``MIN_FREE`` seconds."""
    w0, w1 = PAPER_WINDOW
    pw = numbers["paper_window"]
    parts = [
        f"paper's window {w0:g}-{w1:g} s {'contact-free' if pw['contact_free'] else 'has contacts'} in our run, "
        f"Gamma {pw['gamma0']:.4f} -> {pw['gamma1']:.4f} ({pw['change']:+.4f})"
    ]
    if first is None:
        parts.append(f"no contact-free stretch of {MIN_FREE:g} s after the first contact")
    else:
        assert worst is not None
        parts += [
            f"first contact-free stretch >= {MIN_FREE:g} s: {first.t0:.1f}-{first.t1:.1f} s, Gamma "
            f"{first.gamma0:.4f} -> {first.gamma1:.4f} ({100 * first.relative_change:+.0f} %)",
            f"{numbers['n_intervals_improving']} of {n_free} such stretches improve Gamma, net change over all "
            f"contact-free snapshot intervals {numbers['gamma_change']['free']:+.4f}",
            f"largest change over a stretch {worst.change:+.4f} ({worst.t0:.1f}-{worst.t1:.1f} s)",
        ]
    if pw["contact_free"]:
        value = pw["change"]
    else:
        value = first.change if first is not None else float("nan")
    return Claim(
        "Non-contact motion reshapes the estimate (Fig. sine)",
        f"estimate improves from {w0:g} to {w1:g} s without a collision",
        "; ".join(parts),
        value,
        "<",
        0.0,
        f"Gamma change < 0 over {w0:g}-{w1:g} s (where it has contacts: over the first stretch)",
        why=SINE_WHY,
    )


def _figure_file(path: Path) -> dict[str, str]:
    """The figure's entry in the files list, with its caption."""
    times = "4.5, 5, 5.5 and 6 s"
    return {
        "path": path.name,
        "caption": (
            f"The sine-wave surface (green) at {times} from the start (0.5, 0.9), seed 0: posterior, "
            "trajectory over the last 0.5 s (magenta), estimate (white), contacts in that window (yellow "
            "stars) and earlier ones (black dots). Below: Gamma(t), contacts (red ticks), contact-free "
            f"stretches of at least {MIN_FREE:g} s after the first contact (green) and the change of Gamma "
            "over the first of them (blue arrow)."
        ),
    }


def _notes() -> list[str]:
    """The notes: what contact-free means, and what a positive change over a stretch means."""
    return [
        "Contact-free means the probe touched no object at any control step between two snapshots (0.1 s "
        "apart); the estimate then changed only through free-space readings. The paper's own window is "
        "reported too, but our trajectory is not the paper's, so it need not be contact-free.",
        "A positive change over a contact-free stretch means the estimate got worse without contact: with "
        "no new contact samples the estimated solid can recede (see the largest change in the claims table).",
    ]
