"""The paper's Fig. 1 layout for one run: posterior snapshots with the trajectory window,
true shape and estimate on top, Gamma over time below. Reads a saved :class:`RunResult`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ergoprobe.grid import Grid
from ergoprobe.plot.common import (
    EST,
    TRAJ,
    TRUE,
    body_colour,
    body_paths,
    draw_estimate,
    draw_posterior,
    draw_traj,
    draw_true,
    plt,
    save_png,
    scene_of,
    snapshot_index,
    style_axes,
)
from ergoprobe.record import PAPER_TIMES, RunResult, snapshot_times


def plot_summary(result: RunResult, path: str | Path | None = None, times: tuple[float, ...] = PAPER_TIMES):
    """Fig. 1-style summary of a 2D run.

    Parameters
    ----------
    result
        A finished run (saved or in memory).
    path
        Where to write the PNG; the figure is returned either way.
    times
        Snapshot times in seconds (clipped to the run's duration).
    """
    scene = scene_of(result.config)
    if scene.dim != 2:
        raise ValueError("plot_summary draws 2D runs; use ergoprobe.plot.view3d for 3D")
    a, m = result.arrays, result.metrics
    tg = Grid(scene.bounds, tuple(result.config["target_grid"]))
    duration = float(result.config["run"]["duration"])
    ts = snapshot_times(duration, times)
    paths = body_paths(a["x"], result.config.get("run", {}), 2)  # a team: one path per probe
    t = a["t"]
    fig = plt.figure(figsize=(2.6 * len(ts), 5.6), constrained_layout=True)
    gs = fig.add_gridspec(2, len(ts), height_ratios=[2.2, 1])
    prev = 0.0
    im = None
    for i, ti in enumerate(ts):
        ax = fig.add_subplot(gs[0, i])
        j = snapshot_index(a["snap_t"], ti)
        im = draw_posterior(ax, a["snap_P"][j], tg)
        draw_true(ax, scene)
        draw_estimate(ax, a["snap_mask"][j], tg)
        sel = (t >= prev) & (t <= ti)
        for b, pos in enumerate(paths):
            draw_traj(ax, pos[sel], color=body_colour(b))
        style_axes(ax, scene, f"t = {ti:g} s")
        if i:
            ax.set_ylabel("")
        prev = ti
    if im is not None:
        fig.colorbar(im, ax=fig.axes[: len(ts)], shrink=0.8, pad=0.01, label="P(contact | x)")
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color=TRUE, lw=2, label="true shape"),
        Line2D([], [], color=EST, lw=1.5, label="estimate"),
        Line2D([], [], color=TRAJ, lw=1, marker="s", mec="k", ms=5, label="trajectory (start of window)"),
        Line2D([], [], color=TRAJ, lw=0, marker="o", mec="k", ms=5, label="probe at snapshot"),
    ]
    fig.axes[0].legend(handles=handles, loc="upper left", fontsize=6.5, framealpha=0.85)
    ax = fig.add_subplot(gs[1, :])
    ax.plot(a["snap_t"], a["snap_gamma"], color="k", lw=1.5, label=r"$\Gamma(t)$")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(r"$\Gamma$ [area]")
    first = m.get("first_contact_s")
    if first is not None:
        ax.axvline(first, color="tab:red", ls="--", lw=1, label=f"first contact ({first:.2f} s)")
    ax.set_xlim(0, duration)
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(a["snap_t"], a["snap_iou"], color="tab:blue", lw=1, alpha=0.7, label="IoU")
    ax2.set_ylabel("IoU", color="tab:blue")
    ax2.set_ylim(0, 1)
    lines = ax.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
    ax.legend(lines, [ln.get_label() for ln in lines], loc="center right", fontsize=8)
    fig.suptitle(
        f"{scene.name}: IoU {m.get('iou', np.nan):.3f}, area error {100 * m.get('area_error', np.nan):.1f} %, "
        f"{m.get('n_contacts', 0)} contacts in {m.get('n_samples', 0)} samples"
        + (f"; estimate P(contact | x) >= {m['estimate_level']:.2f}" if "estimate_level" in m else ""),
        fontsize=10,
    )
    if path is not None:
        save_png(fig, path, dpi=110)
        plt.close(fig)
    return fig
