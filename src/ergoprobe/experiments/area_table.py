"""Fig. baxterExp's numbers: area error of the circle, the triangle and the square beside
the paper's 2.5 / 7.5 / 10 % (Baxter robot), in simulation without noise, with sensor
noise (3 % flips) and position noise (0.02 units, the robot's odometry error), and with the
``robot`` sensing preset, each the median and range over seeds with random starts. Writes
``table_area_error.md``.
Depends on :mod:`ergoprobe.experiments.sweeps`.
"""

from __future__ import annotations

from typing import Any

from ergoprobe.experiments.claims import Claim, fmt_spread, spread
from ergoprobe.experiments.config import ExperimentConfig
from ergoprobe.experiments.runs import RunSpec, execute, load_metrics
from ergoprobe.experiments.sweeps import NOISE, POSITION_NOISE, sweep
from ergoprobe.record import atomic_write_bytes

TITLE = "Fig. baxterExp: area error"
#: The paper's area errors on the Baxter robot (upper bounds, "within").
PAPER = {"circle": 0.025, "triangle": 0.075, "square": 0.10}


#: Why an area claim of each sweep fails where it does (docs/estimation.md, "Area errors under noise").
WHY = {
    "clean": "",
    "noisy": (
        "loop differs: under independent flips and position noise, free readings a hair outside a surface are "
        "scattered into it; smoothing the positions along the path leaves a third of the noise on free readings and "
        "0.6 of it at contacts. Where only free readings delimit a surface the innermost of the many passes beside "
        "it lies inside it, and the boundary follows it there; the far move of one smoothed error and the detached "
        "pieces dropped correct most of that, not all (docs/tuning.md). Single starts differ by several percent, so "
        "the median of 10 chaotic starts moves with any change of the loop; the paper's numbers are one run each "
        "on the real robot"
    ),
    "robot": (
        "loop differs: under --sensing robot the error is mostly the slow drift, shared by free readings and contacts "
        "close in time, which moves a whole stretch of the boundary at once (a bulge where it moved contacts out, "
        "a bite where it moved free readings in), and single starts differ by several percent either way "
        "(docs/estimation.md); the arm itself meets the paper (claims of baxter). The paper's numbers are one run "
        "each on the real robot"
    ),
}

#: The sweeps of the table: key, ``sweep``'s ``noisy`` argument, the claims' wording.
SWEEPS: tuple[tuple[str, bool | str, str], ...] = (
    ("clean", False, "no noise"),
    ("noisy", True, "with noise"),
    ("robot", "robot", "with --sensing robot"),
)


def plan(config: ExperimentConfig) -> list[RunSpec]:
    """The runs this experiment reads."""
    return [s for shape in PAPER for _, noisy, _ in SWEEPS for s in sweep(config, shape, noisy)]


def table_markdown(rows: dict[str, dict[str, Any]], n: int, duration: float) -> str:
    """The Markdown table of :func:`run`'s ``numbers``."""
    head = (
        f"Area error `|A_est - A_true| / A_true` and IoU at {duration:g} s, median [min, max] over {n} runs "
        "from random starts (start drawn from the seed).\n"
        f"Noisy: sensor flips {100 * NOISE:g} % (false positives and negatives) and position noise "
        f"{POSITION_NOISE:g} workspace units (about 1 cm on the paper's table) on the probe state the "
        "estimator and controller see. Robot: `--sensing robot`, a Baxter-class arm's offset, drift, "
        "jitter, contact latency and fault rates (docs/estimation.md#sensing-errors).\n\n"
        "| shape | paper (Baxter) | "
        + " | ".join(f"area error, {k} | IoU, {k} | below paper?" for k, _, _ in SWEEPS)
        + " |\n|---|---|"
        + "---|---|---|" * len(SWEEPS)
        + "\n"
    )
    lines = []
    for shape, r in rows.items():
        cells = [
            f"{fmt_spread(r[k]['area_error'], 100, 1, ' %')} | {fmt_spread(r[k]['iou'])} | "
            f"{'yes' if r[k]['below_paper'] else 'no'}"
            for k, _, _ in SWEEPS
        ]
        lines.append(f"| {shape} | {100 * PAPER[shape]:.1f} % | " + " | ".join(cells) + " |")
    foot = (
        "\n\n'below paper?' compares the median with the paper's value. The paper's numbers are from one run "
        "per shape on the real robot; ours are simulation.\n"
    )
    return head + "\n".join(lines) + foot


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Simulate (or reuse) the sweeps and write ``table_area_error.md``."""
    execute(plan(config), config.runs_dir, config.executor, config.verbose)
    rows: dict[str, dict[str, Any]] = {}
    claims = []
    for shape, paper in PAPER.items():
        rows[shape] = {}
        for key, noisy, words in SWEEPS:
            ms = [load_metrics(s, config.runs_dir) for s in sweep(config, shape, noisy)]
            ae = spread([m["area_error"] for m in ms])
            iou = spread([m["iou"] for m in ms])
            c = Claim(
                f"Area error of the {shape} below the paper's ({words})",
                f"within {100 * paper:.1f} % (Baxter)",
                f"median {fmt_spread(ae, 100, 1, ' %')} over {ae['n']} runs; IoU {fmt_spread(iou)}",
                ae["median"],
                "<",
                paper,
                f"median < {100 * paper:.1f} %",
                why=WHY[key],
            )
            rows[shape][key] = {"area_error": ae, "iou": iou, "below_paper": c.holds}
            claims.append(c)
    path = config.out / "table_area_error.md"
    atomic_write_bytes(path, table_markdown(rows, config.n_seeds, config.run_duration).encode())
    return {
        "title": TITLE,
        "numbers": rows,
        "files": [{"path": path.name, "caption": "Area error and IoU of the Baxter shapes, with and without noise."}],
        "claims": [c.to_dict() for c in claims],
        "notes": [
            "The paper's 2.5 / 7.5 / 10 % come from the real Baxter robot (joint-torque collision detection, "
            "odometry error, coarse discretisation); the noisy sweeps stand in for that with sensor flips and "
            "position noise, and the robot sweep with the `--sensing robot` preset, partly estimated "
            "(docs/estimation.md#sensing-errors), not a calibrated model of the paper's robot."
        ],
    }
