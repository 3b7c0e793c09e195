"""Fig. gp_svm: per shape, the GP and the SVM side by side, each with its final estimate
(posterior, estimated and true boundaries) and its final target density with the
trajectory. Reads the runs of :mod:`ergoprobe.experiments.gp_svm`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ergoprobe.grid import Grid
from ergoprobe.plot.common import (
    EST,
    TRAJ,
    TRUE,
    draw_estimate,
    draw_posterior,
    draw_true,
    plt,
    save_png,
    scene_of,
    style_axes,
    true_phi,
)
from ergoprobe.record import RunResult

NAMES = {"gp": "GP", "svm": "SVM"}
TARGETS = {"gp": "GP target: variance + boundary", "svm": "SVM target: posterior"}


def plot_gp_svm(runs: Mapping[str, Mapping[str, RunResult]], path: str | Path | None = None):
    """One row per shape: GP estimate, GP target, SVM estimate, SVM target.

    Parameters
    ----------
    runs
        ``runs[shape][estimator]`` for estimators ``"gp"`` and ``"svm"``; each run carries
        ``arrays["target_final"]``, the final target density on its target grid.
    path
        Where to write the PNG (atomically).

    Returns
    -------
    pathlib.Path or matplotlib.figure.Figure
        ``path`` when given, else the open figure.
    """
    shapes = list(runs)
    ests = [e for e in ("gp", "svm") if all(e in runs[s] for s in shapes)]
    fig, axes = plt.subplots(
        len(shapes), 2 * len(ests), figsize=(3.1 * 2 * len(ests), 3.0 * len(shapes)), squeeze=False,
        constrained_layout=True,
    )  # fmt: skip
    im_p = im_t = None
    for r, shape in enumerate(shapes):
        phi = None  # the true shape's phi, evaluated once per shape (a 240-gon's is slow)
        for c, est in enumerate(ests):
            res = runs[shape][est]
            scene = scene_of(res.config)
            phi = true_phi(scene) if phi is None else phi
            a, m = res.arrays, res.metrics
            eg = Grid(scene.bounds, tuple(res.config["eval_grid"]))
            tg = Grid(scene.bounds, tuple(res.config["target_grid"]))
            ax = axes[r, 2 * c]
            im_p = draw_posterior(ax, a["est_P"], eg)
            draw_true(ax, scene, phi=phi)
            draw_estimate(ax, a["est_mask"], eg)
            style_axes(
                ax, scene, f"{shape}, {NAMES[est]}: IoU {m['iou']:.3f}\narea error {100 * m['area_error']:.1f} %"
            )
            ax = axes[r, 2 * c + 1]
            T = a["target_final"]
            b = tg.bounds
            im_t = ax.imshow(
                (T / T.max()).T, origin="lower", extent=(b[0, 0], b[0, 1], b[1, 0], b[1, 1]), cmap="viridis",
                vmin=0, vmax=1, interpolation="bilinear",
            )  # fmt: skip
            pos = a["x"][:, :2]
            ax.plot(pos[:, 0], pos[:, 1], color=TRAJ, lw=0.4, alpha=0.5)
            draw_true(ax, scene, phi=phi, lw=0.8, linestyles="dashed")
            style_axes(ax, scene, f"{TARGETS[est]}\n{m['n_contacts']} contacts in {m['sim_time_s']:g} s")
    for (r, c), ax in np.ndenumerate(axes):
        if r < len(shapes) - 1:
            ax.set_xlabel("")
        if c:
            ax.set_ylabel("")
    if im_p is not None:
        fig.colorbar(im_p, ax=axes[:, 0::2].ravel().tolist(), shrink=0.5, label="P(contact | x)", location="left")
    if im_t is not None:
        fig.colorbar(im_t, ax=axes[:, 1::2].ravel().tolist(), shrink=0.5, label="target / its max", location="right")
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color=TRUE, lw=2, label="true shape"),
        Line2D([], [], color=EST, lw=1.5, label="estimate"),
        Line2D([], [], color=TRAJ, lw=1, label="trajectory"),
    ]
    leg = axes[0, 0].legend(handles=handles, loc="upper left", fontsize=6.5, framealpha=0.85)
    leg.get_frame().set_facecolor("0.85")
    fig.suptitle("eSAC with two shape representations: GP (uncertainty target) and SVM (posterior target)", fontsize=10)
    if path is None:
        return fig
    save_png(fig, path)
    plt.close(fig)
    return Path(path)
