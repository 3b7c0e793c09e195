"""Fig. diffShapes: several runs as rows of posterior snapshots, the final estimate boxed.
Also used for Fig. mult_obj (one row plus a detection-time strip). Depends on matplotlib.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ergoprobe.plot.common import TRUE, plt, save_png, scene_of
from ergoprobe.plot.panels import box_axes, legend_handles, snapshot_panel, true_field
from ergoprobe.record import PAPER_TIMES, RunResult, snapshot_times


def _row(fig: plt.Figure, gs, row: int, result: RunResult, times: list[float], label: str):
    axes, im, prev = [], None, 0.0
    scene = scene_of(result.config)
    truth = true_field(scene)
    for i, t in enumerate(times):
        ax = fig.add_subplot(gs[row, i])
        im = snapshot_panel(ax, result, t, prev, scene=scene, truth=truth)
        if i:
            ax.set_ylabel("")
        else:
            ax.set_ylabel(f"{label}\ny")
        prev = t
        axes.append(ax)
    return axes, im


def _final_time(result: RunResult) -> float:
    return float(result.arrays["snap_t"][-1] + float(result.config["run"]["dt"]))


def plot_shapes(
    results: Sequence[RunResult], labels: Sequence[str], path: str | Path, times: tuple[float, ...] = PAPER_TIMES
) -> None:
    """Rows of snapshots (one row per run) at ``times``, the last panel of each row boxed.

    Parameters
    ----------
    results
        Saved 2D runs of equal length.
    labels
        Row labels, e.g. ``"diamond: IoU 0.93"``.
    path
        Output PNG.
    times
        Snapshot times, seconds (clipped to the run's length; the end is always drawn).
    """
    dur = _final_time(results[0])
    ts = snapshot_times(dur, times)
    fig = plt.figure(figsize=(2.5 * len(ts) + 0.8, 2.75 * len(results) + 0.5), constrained_layout=True)
    gs = fig.add_gridspec(len(results), len(ts))
    rows = []
    im = None
    for r, (res, lab) in enumerate(zip(results, labels, strict=True)):
        axes, im = _row(fig, gs, r, res, ts, lab)
        rows.append(axes)
    fig.colorbar(im, ax=fig.axes, shrink=0.7, pad=0.01, label="P(contact | x)")
    rows[0][0].legend(handles=legend_handles(), loc="upper left", fontsize=6, framealpha=0.85)
    fig.suptitle("posterior, trajectory window and estimate over time; final estimate boxed", fontsize=10)
    for axes in rows:
        box_axes(axes[-1])
        axes[-1].set_title(f"t = {ts[-1]:g} s (final)", fontsize=9, weight="bold")
    save_png(fig, path, dpi=110)
    plt.close(fig)


def plot_multi(result: RunResult, path: str | Path, times: tuple[float, ...] = PAPER_TIMES) -> None:
    """Fig. mult_obj: one row of snapshots and, below, each object's first-contact time.

    Parameters
    ----------
    result
        A saved 2D run with several objects.
    path
        Output PNG.
    times
        Snapshot times, seconds.
    """
    scene = scene_of(result.config)
    a, m = result.arrays, result.metrics
    dur = _final_time(result)
    ts = snapshot_times(dur, times)
    fig = plt.figure(figsize=(2.5 * len(ts) + 0.8, 5.4), constrained_layout=True)
    gs = fig.add_gridspec(2, len(ts), height_ratios=[2.3, 1])
    axes, im = _row(fig, gs, 0, result, ts, "multi")
    fig.colorbar(im, ax=axes, shrink=0.8, pad=0.01, label="P(contact | x)")
    names = [o.type_name for o in scene.objects]
    # label each object in the first panel
    for j, o in enumerate(scene.objects):
        c = o.bbox().mean(axis=1)
        axes[0].text(c[0], c[1], str(j + 1), color=TRUE, ha="center", va="center", fontsize=9, weight="bold")
    ax = fig.add_subplot(gs[1, :])
    ax.plot(a["snap_t"], a["snap_gamma"], color="k", lw=1.5, label=r"$\Gamma(t)$")
    colors = plt.get_cmap("tab10").colors
    hit = a["object_hit"]
    gmax = max(float(a["snap_gamma"].max()), 1e-9)
    for j, d in enumerate(m["detection_times"]):
        # contact steps of object j as a rug below zero, the first one as a dashed line
        tj = a["t"][hit == j]
        ax.plot(tj, np.full(len(tj), -(0.08 + 0.08 * j) * gmax), "|", color=colors[j], ms=5)
        lab = f"object {j + 1} ({names[j]}): first contact " + (f"{d:.2f} s" if d is not None else "never")
        if d is not None:
            ax.axvline(d, color=colors[j], ls="--", lw=1.2, label=lab)
        else:
            ax.plot([], [], color=colors[j], ls="--", label=lab)
    ax.set_xlim(0, dur)
    ax.set_ylim(-(0.12 + 0.08 * len(scene.objects)) * gmax, 1.05 * gmax)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(r"$\Gamma$ [area]")
    ax.grid(alpha=0.3)
    handles = ax.get_legend_handles_labels()[0] + legend_handles()
    ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0, facecolor="0.7"
    )
    ax.set_title("Gamma over time; first contact per object (dashed), contacts per object (ticks below 0)", fontsize=8)
    fig.suptitle(
        f"three objects, no prior on their number: {m['n_detected']}/{m['n_objects']} detected, IoU {m['iou']:.3f}",
        fontsize=10,
    )
    save_png(fig, path, dpi=110)
    plt.close(fig)
