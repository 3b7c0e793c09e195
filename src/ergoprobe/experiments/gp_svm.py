"""Paper Fig. gp_svm: eSAC is modular in the shape representation. The same shapes are
estimated with the GP (target: its uncertainty, after Matsubara & Shibata 2016) and with the
SVM (target: its posterior); the figure shows the final estimates and targets side by side.

The paper does not give the shapes of Matsubara & Shibata; we use three built-in scenes that
cover their kinds: a disc (smooth, convex), a triangle (corners) and a clover (concave).
Each run is saved (with its final target density) so that the figure can be redrawn
without simulating. Depends on :mod:`ergoprobe.sim`; the figure on :mod:`ergoprobe.plot`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ergoprobe.config import RunConfig
from ergoprobe.errors import ConfigError
from ergoprobe.estimate.base import shape_mask
from ergoprobe.estimate.target import posterior_target
from ergoprobe.record import RunResult, atomic_write_json

ESTIMATORS = ("gp", "svm")
FIGURE = "fig_gp_svm.png"


@dataclass(frozen=True)
class GPSVMConfig:
    """What the experiment runs.

    Attributes
    ----------
    out
        Directory for ``fig_gp_svm.png``, ``gp_svm.json`` and the runs (``gp_svm/``).
    scenes
        Built-in scene names or scene files.
    duration
        Simulated seconds per run (the paper's 30 s).
    seed
        Seed of every run.
    quick
        Short runs (``quick_duration``) for CI.
    quick_duration
        Seconds per run when ``quick``.
    run
        The base run configuration; ``estimator`` and ``duration`` are set per run.
    """

    out: Path = Path("reproduce")
    scenes: tuple[str, ...] = ("circle", "triangle", "clover")
    duration: float = 30.0
    seed: int = 0
    quick: bool = False
    quick_duration: float = 8.0
    run: RunConfig = field(default_factory=RunConfig)

    def __post_init__(self) -> None:
        if not self.scenes:
            raise ConfigError("needs at least one scene", key="scenes")
        for name in ("duration", "quick_duration"):
            v = getattr(self, name)
            if not v > 0:
                raise ConfigError(f"must be positive, got {v!r}", key=name)


def run_one(scene_name: str, estimator: str, config: GPSVMConfig) -> RunResult:
    """One closed-loop run; ``arrays["target_final"]`` is the final target density on the target grid."""
    from ergoprobe.sim import build, simulate_full
    from ergoprobe.world.scene import load_scene

    scene = load_scene(scene_name)
    duration = config.quick_duration if config.quick else config.duration
    cfg = dataclasses.replace(config.run, estimator=estimator, duration=duration)
    comp = build(scene, cfg)
    result, explorer = simulate_full(scene, cfg, seed=config.seed, components=comp)
    est, tg = explorer.estimator, comp.target_grid
    if est.fitted_:
        P = est.grid_proba(tg)
        level = float(result.arrays["snap_level"][-1])  # the run's last level on this grid
        target = posterior_target(est.target(tg, P), shape_mask(P, level), tg, cfg.target)
    else:
        target = posterior_target(est.target(tg), None, tg, cfg.target)
    result.arrays["target_final"] = target.astype("float32")
    return result


def run(config: GPSVMConfig | None = None) -> dict[str, Any]:
    """Run every scene with both estimators, save the runs and draw ``fig_gp_svm.png``.

    Returns
    -------
    dict
        ``figure`` (path), ``runs`` (scene -> estimator -> run directory) and ``metrics``
        (scene -> estimator -> IoU, area error, update time), also written to ``gp_svm.json``.
    """
    config = config or GPSVMConfig()
    out = Path(config.out)
    runs: dict[str, dict[str, RunResult]] = {}
    dirs: dict[str, dict[str, str]] = {}
    metrics: dict[str, dict[str, dict[str, float]]] = {}
    for scene_name in config.scenes:
        stem = Path(scene_name).stem
        runs[stem], dirs[stem], metrics[stem] = {}, {}, {}
        for est in ESTIMATORS:
            res = run_one(scene_name, est, config)
            d = res.save(out / "gp_svm" / f"{stem}-{est}")
            runs[stem][est], dirs[stem][est] = res, str(d)
            m = res.metrics
            metrics[stem][est] = {
                "iou": m["iou"],
                "area_error": m["area_error"],
                "estimator_update_ms_median": m["estimator_update_ms_median"],
                "n_contacts": m["n_contacts"],
            }
    from ergoprobe.plot.gp_svm import plot_gp_svm

    figure = plot_gp_svm(runs, out / FIGURE)
    duration = config.quick_duration if config.quick else config.duration
    summary = {"figure": str(figure), "duration": duration, "seed": config.seed, "runs": dirs, "metrics": metrics}
    atomic_write_json(out / "gp_svm.json", summary)
    return summary


def redraw(out: str | Path) -> Path:
    """Draw ``fig_gp_svm.png`` again from the runs saved by :func:`run` in ``out``."""
    import json

    from ergoprobe.plot.gp_svm import plot_gp_svm

    out = Path(out)
    summary = json.loads((out / "gp_svm.json").read_text())
    runs = {s: {e: RunResult.load(d) for e, d in by_est.items()} for s, by_est in summary["runs"].items()}
    return plot_gp_svm(runs, out / FIGURE)
