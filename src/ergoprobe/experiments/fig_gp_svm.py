"""Fig. gp_svm in ``reproduce``: the same shapes estimated with the GP and with the SVM.

An adapter from :class:`ExperimentConfig` onto :class:`~ergoprobe.experiments.gp_svm.GPSVMConfig`:
the disc, triangle and clover, each run with both estimators for the reproduce run length
(30 s, 10 s with ``--quick``, or ``--duration``). Writes ``fig_gp_svm.png`` and keeps the runs
under ``DIR/gp_svm/``; a second call with the same settings and version redraws the figure
from them instead of simulating. Depends on :mod:`ergoprobe.experiments.gp_svm`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ergoprobe import __version__
from ergoprobe._threads import one_blas_thread
from ergoprobe.experiments import gp_svm
from ergoprobe.experiments.claims import Claim
from ergoprobe.experiments.config import ExperimentConfig
from ergoprobe.record import atomic_write_json

TITLE = "Fig. gp_svm: GP and SVM shape representations"
#: Median IoU over the shapes the GP estimate must reach.
GP_IOU_MIN = 0.85
#: "Both methods provide similar results": largest IoU difference between GP and SVM on a shape.
IOU_GAP_MAX = 0.1
#: Why the similarity claim fails (measured on the full run; docs/experiments.md).
GAP_WHY = (
    "loop differs: each shape is one run from the scene's own start, and the SVM loop's triangle run from its "
    "start is one of its worst (IoU 0.82 against 0.80-0.99 over 10 random starts, median 0.96; "
    "docs/estimation.md); the GP's run reaches 0.94. A one-run comparison, the paper's too (shown, not measured)"
)


def gp_svm_config(config: ExperimentConfig) -> gp_svm.GPSVMConfig:
    """The GP-vs-SVM experiment ``config`` asks for (the reproduce run length, seed 0)."""
    return gp_svm.GPSVMConfig(out=config.out, duration=config.run_duration, seed=0, quick=False, run=config.base)


def identity(gc: gp_svm.GPSVMConfig) -> dict[str, Any]:
    """JSON-ready mapping that defines the runs (``gp_svm/spec.json``)."""
    return json.loads(
        json.dumps(
            {
                "version": __version__,
                "scenes": list(gc.scenes),
                "duration": gc.duration,
                "seed": gc.seed,
                "run": gc.run.to_dict(),
            },
            default=lambda o: o.tolist() if isinstance(o, np.ndarray) else str(o),
        )
    )


def reusable_summary(gc: gp_svm.GPSVMConfig, ident: dict[str, Any]) -> dict[str, Any] | None:
    """The saved summary when the saved runs are these runs (same spec, every run on disk), else ``None``."""
    try:
        if json.loads((gc.out / "gp_svm" / "spec.json").read_text()) != ident:
            return None
        summary = json.loads((gc.out / "gp_svm.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    dirs = [Path(d) for by_est in summary.get("runs", {}).values() for d in by_est.values()]
    if not dirs or not all((d / "result.npz").exists() and (d / "metrics.json").exists() for d in dirs):
        return None
    return summary


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Run (or reuse) both estimators on every shape, draw ``fig_gp_svm.png``, return numbers and claims."""
    gc = gp_svm_config(config)
    ident = identity(gc)
    config.out.mkdir(parents=True, exist_ok=True)
    summary = reusable_summary(gc, ident)
    reused = summary is not None
    if summary is not None:
        gp_svm.redraw(gc.out)
    else:
        (gc.out / "gp_svm" / "spec.json").unlink(missing_ok=True)  # runs being replaced are not these
        with one_blas_thread():  # one BLAS thread per run, as every run of reproduce
            summary = gp_svm.run(gc)
        atomic_write_json(gc.out / "gp_svm" / "spec.json", ident)
    met = summary["metrics"]
    shapes = list(met)
    iou = {e: np.array([met[s][e]["iou"] for s in shapes]) for e in gp_svm.ESTIMATORS}
    gap = np.abs(iou["gp"] - iou["svm"])
    med_gp = float(np.median(iou["gp"]))
    per_shape = "; ".join(f"{s}: GP {met[s]['gp']['iou']:.2f}, SVM {met[s]['svm']['iou']:.2f}" for s in shapes)
    dur = gc.duration
    numbers = {
        "duration_s": dur,
        "seed": gc.seed,
        "metrics": met,
        "median_iou": {e: float(np.median(v)) for e, v in iou.items()},
        "max_iou_gap": float(gap.max()),
        "reused": reused,
    }
    claims = [
        Claim(
            "The GP representation also estimates the shapes (Fig. gp_svm)",
            "shown, not measured",
            f"GP IoU {', '.join(f'{v:.3f}' for v in iou['gp'])} on {', '.join(shapes)} after {dur:g} s",
            med_gp,
            ">=",
            GP_IOU_MIN,
            f"median GP IoU >= {GP_IOU_MIN}",
        ),
        Claim(
            "GP and SVM give similar final shape estimates (Fig. gp_svm)",
            "similar results in final shape estimates (shown, not measured)",
            per_shape,
            float(gap.max()),
            "<=",
            IOU_GAP_MAX,
            f"largest |IoU_GP - IoU_SVM| over the shapes <= {IOU_GAP_MAX}",
            why=GAP_WHY,
        ),
    ]
    ms = ", ".join(f"{met[s]['gp']['estimator_update_ms_median']:.0f}" for s in shapes)
    caption = (
        f"The same shapes ({', '.join(shapes)}) explored by eSAC for {dur:g} s with the GP (target: its predictive "
        "variance mixed with the boundary likelihood) and with the SVM (target: its Platt posterior): final "
        "estimate and target density side by side, IoU and area error in the titles. "
        f"Median GP update {ms} ms."
    )
    return {
        "title": TITLE,
        "numbers": numbers,
        "files": [{"path": gp_svm.FIGURE, "caption": caption}],
        "claims": [c.to_dict() for c in claims],
        "notes": [
            "The paper does not give the shapes of Matsubara & Shibata (2016); we use a disc, a triangle and the "
            "clover (smooth, cornered, concave), each from the scene's start with seed 0.",
            "The runs are saved under `gp_svm/` with their final "
            "target densities; the next call with the same settings redraws the figure without simulating"
            + (" (this one did)." if reused else "."),
        ],
    }
