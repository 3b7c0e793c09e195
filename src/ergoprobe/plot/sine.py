"""Fig. sine: the sine-wave surface at a few times with the contacts marked, and Gamma over
the run with the contact-free stretches shaded and the reported one annotated.
Depends on matplotlib.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ergoprobe.plot.common import plt, save_png, scene_of
from ergoprobe.plot.panels import legend_handles, snapshot_panel, true_field
from ergoprobe.record import RunResult, snapshot_times

#: The paper's Fig. sine window, seconds.
SINE_TIMES = (4.5, 5.0, 5.5, 6.0)


def plot_sine(
    result: RunResult,
    path: str | Path,
    free: Sequence[tuple[float, float]],
    reported: tuple[float, float, float, float] | None,
    times: tuple[float, ...] = SINE_TIMES,
) -> None:
    """Snapshots with contacts, then Gamma(t) with contact-free stretches.

    Parameters
    ----------
    result
        The saved sine run.
    path
        Output PNG.
    free
        Contact-free stretches ``(t0, t1)`` to shade, seconds.
    reported
        ``(t0, t1, Gamma(t0), Gamma(t1))`` of the stretch whose change is reported, or ``None``.
    times
        Snapshot times, seconds; each panel's trajectory window starts 0.5 s earlier.
    """
    a = result.arrays
    dur = float(a["snap_t"][-1] + float(result.config["run"]["dt"]))
    ts = snapshot_times(dur, times, end=False)
    fig = plt.figure(figsize=(2.9 * len(ts) + 0.8, 6.0), constrained_layout=True)
    gs = fig.add_gridspec(2, len(ts), height_ratios=[2.2, 1])
    axes, im = [], None
    scene = scene_of(result.config)
    truth = true_field(scene)
    for i, t in enumerate(ts):
        ax = fig.add_subplot(gs[0, i])
        im = snapshot_panel(ax, result, t, max(0.0, t - 0.5), contacts=True, scene=scene, truth=truth)
        if i:
            ax.set_ylabel("")
        axes.append(ax)
    fig.colorbar(im, ax=axes, shrink=0.8, pad=0.01, label="P(contact | x)")
    axes[0].legend(handles=legend_handles(contacts=True), loc="upper left", fontsize=5.5, framealpha=0.85)

    ax = fig.add_subplot(gs[1, :])
    ax.plot(a["snap_t"], a["snap_gamma"], color="k", lw=1.5, label=r"$\Gamma(t)$")
    for k, (t0, t1) in enumerate(free):
        ax.axvspan(t0, t1, color="tab:green", alpha=0.15, lw=0, label="no contact" if k == 0 else None)
    c = np.asarray(a["contact"], dtype=bool)
    g = a["snap_gamma"]
    lo = -0.06 * max(float(g.max()), 1e-9)
    ax.plot(a["t"][c], np.full(int(c.sum()), lo), "|", color="tab:red", ms=6, label="contact")
    if reported is not None:
        t0, t1, g0, g1 = reported
        rel = (g1 - g0) / g0 if g0 > 0 else 0.0
        ax.annotate(
            "",
            xy=(t1, g1),
            xytext=(t0, g0),
            arrowprops={"arrowstyle": "->", "color": "tab:blue", "lw": 2},
        )
        ax.plot([t0, t1], [g0, g1], "o", color="tab:blue", ms=4)
        ax.text(
            0.5 * (t0 + t1),
            max(g0, g1),
            f"no contact {t0:.1f}-{t1:.1f} s:\n" + rf"$\Delta\Gamma$ = {g1 - g0:+.4f} ({100 * rel:+.0f} %)",
            color="tab:blue",
            ha="center",
            va="bottom",
            fontsize=8,
        )
    for t in ts:
        ax.axvline(t, color="0.5", lw=0.6, ls=":")
    ax.set_xlim(0, dur)
    ax.set_ylim(2 * lo, 1.25 * max(float(g.max()), 1e-9))
    ax.set_xlabel("time [s]")
    ax.set_ylabel(r"$\Gamma$ [area]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=7)
    fig.suptitle("sine-wave surface: the estimate changes between contacts (dotted lines: snapshot times)", fontsize=10)
    save_png(fig, path, dpi=110)
    plt.close(fig)
