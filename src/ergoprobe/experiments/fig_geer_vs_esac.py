"""Fig. e_greedy_esac in ``reproduce``: eSAC against gEER over random starts on ``multi``.

An adapter from :class:`ExperimentConfig` onto :class:`~ergoprobe.experiments.compare.CompareConfig`:
20 trials of 80 s (3 of 10 s with ``--quick``; ``--seeds`` sets the trials, ``--duration``
their length). The trials are stored the way ``ergoprobe compare`` stores them, under
``DIR/runs/compare-multi-<duration>s/``, so a second call simulates nothing; writes
``fig_geer_vs_esac.png`` and ``table_geer_vs_esac.md``. Depends on
:mod:`ergoprobe.experiments.compare`; the figure on :mod:`ergoprobe.plot.compare`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ergoprobe._threads import one_blas_thread
from ergoprobe.experiments.claims import Claim
from ergoprobe.experiments.compare import (
    DETECT_BY_S,
    FIGURE,
    CompareConfig,
    CompareResult,
    format_table,
    plan_trials,
)
from ergoprobe.experiments.compare import run as run_compare
from ergoprobe.experiments.config import ExperimentConfig
from ergoprobe.record import atomic_write_bytes

TITLE = "Fig. e_greedy_esac: eSAC vs gEER from random starts"
SCENE = "multi"
CONTROLLERS = ("esac", "geer")
#: The paper's comparison: 20 random initial conditions, 80 s each; ours with ``--quick``.
FULL_TRIALS, FULL_DURATION = 20, 80.0
QUICK_TRIALS, QUICK_DURATION = 3, 10.0
#: The paper: gEER detects at most two of the three objects.
GEER_MAX_DETECTED = 2
TABLE = "table_geer_vs_esac.md"


def compare_config(config: ExperimentConfig) -> CompareConfig:
    """The comparison ``config`` asks for (trials from ``seeds``, length from ``duration``)."""
    trials = int(config.seeds) if config.seeds is not None else (QUICK_TRIALS if config.quick else FULL_TRIALS)
    if config.duration is not None:
        duration = float(config.duration)
    else:
        duration = QUICK_DURATION if config.quick else FULL_DURATION
    return CompareConfig(
        scene=SCENE,
        trials=trials,
        duration=duration,
        controllers=CONTROLLERS,
        seed=0,
        jobs=config.n_jobs,
        scheduler=config.scheduler,
        out=config.runs_dir / f"compare-{SCENE}-{duration:g}s",
        run=config.base,
        progress=config.verbose,
    )


def drop_stale_trials(cc: CompareConfig) -> int:
    """Remove stored trials of ``cc``'s folder that another configuration (or code version) wrote.

    ``ergoprobe compare`` refuses such a folder; for ``reproduce`` the folder is a cache, and a
    stale trial is simulated again, as a stale run under ``runs/`` is.

    Returns
    -------
    int
        Trials removed.
    """
    n = 0
    for t in plan_trials(cc):
        p = t.json_path
        if not p.exists():
            continue
        try:
            key = json.loads(p.read_text()).get("key")
        except (OSError, json.JSONDecodeError):
            key = None
        if key != t.key:
            p.unlink()
            p.with_suffix(".npz").unlink(missing_ok=True)
            n += 1
    return n


def table_markdown(summary: dict[str, Any], trials: int, duration: float) -> str:
    """``table_geer_vs_esac.md``: the comparison's summary with a sentence on what it is."""
    head = (
        f"`{SCENE}` (three objects), {trials} uniformly random starts outside the objects (the same for every "
        f"controller), {duration:g} s each. 'all by 40 s': trials in which every object was touched within "
        f"{min(DETECT_BY_S, duration):g} s.\n\n"
    )
    return head + format_table(summary) + "\n"


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Run (or resume) the comparison, write the figure and the table, return numbers and claims."""
    from ergoprobe.plot.compare import plot_compare

    cc = compare_config(config)
    stale = drop_stale_trials(cc) if cc.out.exists() else 0
    with one_blas_thread():  # in-process trials (jobs 1) on one BLAS thread, as the pool's workers
        res = run_compare(cc, figure=False)
    config.out.mkdir(parents=True, exist_ok=True)
    fig = config.out / FIGURE
    plot_compare(cc.out, fig, controllers=cc.controllers, trials=cc.trials)
    atomic_write_bytes(config.out / TABLE, table_markdown(res.summary, cc.trials, cc.duration).encode())

    rows = {c: [r for r in res.rows if r["controller"] == c] for c in cc.controllers}
    max_detected = {c: max(int(r["n_detected"]) for r in rs) for c, rs in rows.items()}
    t_all = [r["time_all_detected"] for r in rows["esac"] if r["time_all_detected"] not in (None, "")]
    numbers = {
        "scene": SCENE,
        "trials": cc.trials,
        "duration_s": cc.duration,
        "controllers": list(cc.controllers),
        "summary": res.summary,
        "max_n_detected": max_detected,
        "esac_latest_time_all_detected": max(t_all) if t_all else None,
        "trials_simulated": res.n_run,
        "trials_reused": len(res.rows) - res.n_run,
        "stale_trials_removed": stale,
        "dir": str(Path(cc.out).relative_to(config.out)),
    }
    claims = _claims(cc, res.summary, rows["geer"], max_detected, t_all)
    return {
        "title": TITLE,
        "numbers": numbers,
        "files": [
            {"path": FIGURE, "caption": _caption(cc, res.summary)},
            {"path": TABLE, "caption": "Per-controller summary of the comparison"},
            {"path": f"{numbers['dir']}/trials.csv", "caption": "one row per (controller, trial)"},
        ],
        "claims": [c.to_dict() for c in claims],
        "notes": _notes(cc, res, numbers["dir"]),
    }


def _claims(
    cc: CompareConfig,
    summary: dict[str, Any],
    geer_rows: list[dict[str, Any]],
    max_detected: dict[str, int],
    t_all: list[float],
) -> list[Claim]:
    """eSAC detects every object within 40 s in every trial; gEER at most two (its trials ``geer_rows``)."""
    es, ge = summary["esac"], summary["geer"]
    by = min(DETECT_BY_S, cc.duration)
    n_geer = {k: sum(int(r["n_detected"]) == k for r in geer_rows) for k in range(4)}
    geer_hist = ", ".join(f"{v} trial{'s' * (v != 1)} with {k}" for k, v in n_geer.items() if v)
    latest = f", the last object at the latest after {max(t_all):.2f} s" if t_all else ""
    return [
        Claim(
            "eSAC detects all objects within 40 s in every trial (Fig. e_greedy_esac)",
            "all three objects within 40 s in each of 20 random trials",
            f"{es['n_all_detected_by_40s']} of {es['n_trials']} trials within {by:g} s{latest}",
            es["n_all_detected_by_40s"] / es["n_trials"],
            ">=",
            1.0,
            f"share of trials with every object touched within {by:g} s >= 1",
        ),
        Claim(
            "gEER detects at most two objects (Fig. e_greedy_esac)",
            "at most two of the three objects, refining one",
            f"at most {max_detected['geer']} object{'s' * (max_detected['geer'] != 1)} in a trial ({geer_hist}); "
            f"{ge['n_all_detected']} of {ge['n_trials']} trials found all",
            max_detected["geer"],
            "<=",
            GEER_MAX_DETECTED,
            f"most objects gEER detected in any trial <= {GEER_MAX_DETECTED}",
        ),
    ]


def _caption(cc: CompareConfig, summary: dict[str, Any]) -> str:
    """The figure's caption, with each controller's detections and median IoU."""
    es, ge = summary["esac"], summary["geer"]
    return (
        f"eSAC and gEER on `{SCENE}` from {cc.trials} random start{'s' * (cc.trials != 1)}, {cc.duration:g} s "
        "each. (A) final posterior (colour), estimate (white) and true shapes (green) of two sample trials per "
        "controller; (B) the probe's path over the first trial, contacts in black; (C) objects detected over "
        "time across the trials, median and range, 40 s dashed. eSAC found every object in "
        f"{es['n_all_detected']} of {es['n_trials']} trials (median IoU {_f(es['median_iou'])}), gEER in "
        f"{ge['n_all_detected']} (median IoU {_f(ge['median_iou'])})."
    )


def _notes(cc: CompareConfig, res: CompareResult, trials_dir: str) -> list[str]:
    """The notes: where the trials are stored, why gEER stays on one object, a short run's caveat."""
    notes = [
        "The comparison is `ergoprobe compare --scene multi --controllers esac,geer` with the same trials: "
        f"its trials are stored under `{trials_dir}/` and reused by the next call "
        f"({res.n_run} simulated now, {len(res.rows) - res.n_run} reused).",
        "gEER samples 50 candidates in a ball of radius 0.2 around the probe and tracks the one most likely to "
        "give a contact. Before its first contact this is a local random walk, and once an estimate exists the "
        "most probable candidates lie on the object already found, so it stays there: it refines one object.",
    ]
    if cc.duration < DETECT_BY_S:
        notes.append(f"The trials last {cc.duration:g} s, less than the paper's 40 s criterion.")
    return notes


def _f(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.3f}"
