"""Fig. 1 (A): the square estimated over time, and Gamma dropping after the first contact
and settling. One figure run (the paper's start) plus the square's seed sweep.
Depends on :mod:`ergoprobe.experiments.sweeps`; draws with :mod:`ergoprobe.plot.summary`.
"""

from __future__ import annotations

from typing import Any

from ergoprobe.experiments.claims import Claim, fmt_spread, spread
from ergoprobe.experiments.config import ExperimentConfig
from ergoprobe.experiments.runs import RunSpec, execute, load_result
from ergoprobe.experiments.sweeps import figure_run, sweep
from ergoprobe.record import RunResult, times_text

TITLE = "Fig. 1: estimating a square"
#: Gamma must fall below this share of its pre-contact value (the true area) ...
DROP = 0.5
#: ... and vary by less than this share of it over the last third of the run.
SETTLE = 0.1


def plan(config: ExperimentConfig) -> list[RunSpec]:
    """The runs this experiment reads."""
    return [figure_run(config, "square"), *sweep(config, "square")]


def gamma_numbers(result: RunResult) -> dict[str, float]:
    """Gamma before the first contact, at the end, and its range over the last third.

    Returns
    -------
    dict
        ``gamma_before`` (the empty estimate's Gamma, the true area), ``gamma_final``,
        ``drop`` (``gamma_final / gamma_before``), ``settle`` (range of Gamma over the last
        third of the run divided by ``gamma_before``), ``first_contact_s``.
    """
    a = result.arrays
    st, g = a["snap_t"], a["snap_gamma"]
    g0 = float(g[0])
    last = st >= st[-1] * 2.0 / 3.0
    first = result.metrics.get("first_contact_s")
    return {
        "first_contact_s": float("nan") if first is None else float(first),
        "gamma_before": g0,
        "gamma_final": float(g[-1]),
        "drop": float(g[-1] / g0) if g0 > 0 else float("nan"),
        "settle": float((g[last].max() - g[last].min()) / g0) if g0 > 0 else float("nan"),
    }


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Simulate (or reuse) the runs, draw ``fig1_square.png``, return numbers, files and claims."""
    from ergoprobe.plot.summary import plot_summary

    fig_spec, sweep_specs = figure_run(config, "square"), sweep(config, "square")
    execute([fig_spec, *sweep_specs], config.runs_dir, config.executor, config.verbose)
    res = load_result(fig_spec, config.runs_dir)
    path = config.out / "fig1_square.png"
    plot_summary(res, path)
    fig_n = gamma_numbers(res) | {"iou": res.metrics["iou"], "area_error": res.metrics["area_error"]}
    sw = [gamma_numbers(load_result(s, config.runs_dir)) for s in sweep_specs]
    drop, settle = spread([x["drop"] for x in sw]), spread([x["settle"] for x in sw])
    first = spread([x["first_contact_s"] for x in sw])
    dur = config.run_duration
    claims = [
        Claim(
            "Gamma drops after the first contact (Fig. 1)",
            "drops quickly after first contact",
            f"Gamma_end / Gamma_before_contact: median {fmt_spread(drop, digits=3)} over {drop['n']} starts; "
            f"figure run {fig_n['drop']:.3f} (first contact {fig_n['first_contact_s']:.2f} s)",
            drop["median"],
            "<=",
            DROP,
            f"median ratio <= {DROP}",
        ),
        Claim(
            "Gamma then settles (Fig. 1)",
            "remains at an equilibrium",
            f"range of Gamma over the last third / Gamma_before_contact: median {fmt_spread(settle)}; "
            f"figure run {fig_n['settle']:.3f}",
            settle["median"],
            "<=",
            SETTLE,
            f"median range <= {SETTLE}",
        ),
    ]
    return {
        "title": TITLE,
        "numbers": {"figure_run": fig_n, "sweep": {"drop": drop, "settle": settle, "first_contact_s": first}},
        "files": [
            {
                "path": path.name,
                "caption": (
                    f"The square (green) at t = {times_text(dur)} from the paper's start (0.1, 0.1), "
                    "seed 0: posterior P(contact | x) (colour), the trajectory since the previous panel (magenta, "
                    "square at the window's start, circle at the snapshot) and the estimate P >= 0.5 (white). "
                    f"Below: Gamma(t) (black; the first contact dashed red at {fig_n['first_contact_s']:.2f} s) "
                    f"and the IoU (blue). Final IoU {fig_n['iou']:.3f}, area error {100 * fig_n['area_error']:.1f} %."
                ),
            }
        ],
        "claims": [c.to_dict() for c in claims],
        "notes": [
            "Gamma is integrated on the 100 x 100 target grid in the snapshots (the final metrics use the "
            "200 x 200 evaluation grid). Before the first contact the estimate is empty, so Gamma equals "
            f"the true area ({fig_n['gamma_before']:.3f})."
        ],
    }
