"""Snapshot panels shared by the reproduction figures: the posterior at time ``t``, the true
shape, the estimate and the trajectory since the previous panel, in the colours of
:mod:`ergoprobe.plot.common`. Depends on matplotlib.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.lines import Line2D

from ergoprobe.grid import Grid
from ergoprobe.plot.common import (
    EST,
    TRAJ,
    TRUE,
    draw_estimate,
    draw_posterior,
    draw_traj,
    plt,
    scene_of,
    snapshot_index,
    style_axes,
)
from ergoprobe.record import RunResult
from ergoprobe.world.scene import Scene

CONTACT = "yellow"


def target_grid(result: RunResult, scene: Scene) -> Grid:
    """The grid of the run's snapshots."""
    return Grid(scene.bounds, tuple(result.config["target_grid"]))


def true_field(scene: Scene, cells: int = 300) -> tuple[Grid, np.ndarray]:
    """The scene's boundary function on a ``cells``-per-axis grid, ``grid.shape`` (computed once per figure)."""
    g = Grid.regular(scene.bounds, cells)
    return g, scene.sdf(g.points).reshape(g.shape)


def snapshot_panel(
    ax: plt.Axes,
    result: RunResult,
    t: float,
    t_prev: float,
    contacts: bool = False,
    scene: Scene | None = None,
    truth: tuple[Grid, np.ndarray] | None = None,
) -> Any:
    """Draw the state of a run at ``t`` with the trajectory over ``[t_prev, t]``.

    Parameters
    ----------
    ax
        Target axes.
    result
        A saved 2D run.
    t, t_prev
        Snapshot time and start of the trajectory window, seconds.
    contacts
        Also mark the contacts of the window (yellow stars) and the earlier ones (small black dots).
    scene
        The run's scene (rebuilt from the run when ``None``).
    truth
        :func:`true_field` of the scene, to draw many panels without evaluating it again.

    Returns
    -------
    matplotlib.image.AxesImage
        The posterior image (for a colour bar).
    """
    scene = scene or scene_of(result.config)
    a = result.arrays
    tg = target_grid(result, scene)
    j = snapshot_index(a["snap_t"], t)
    im = draw_posterior(ax, a["snap_P"][j], tg)
    g, phi = truth if truth is not None else true_field(scene)
    ax.contour(g.axes[0], g.axes[1], phi.T, levels=[0.0], colors=TRUE, linewidths=2.0)
    draw_estimate(ax, a["snap_mask"][j], tg)
    ts, pos = a["t"], a["x"][:, :2]
    sel = (ts >= t_prev - 1e-9) & (ts <= t + 1e-9)
    draw_traj(ax, pos[sel])
    if contacts:
        c = np.asarray(a["contact"], dtype=bool)
        before = c & (ts < t_prev - 1e-9)
        inside = c & sel
        ax.plot(pos[before, 0], pos[before, 1], ".", color="k", ms=2.5, zorder=4)
        ax.plot(pos[inside, 0], pos[inside, 1], "*", color=CONTACT, mec="k", mew=0.4, ms=8, zorder=5)
    style_axes(ax, scene, f"t = {t:g} s")
    return im


def legend_handles(contacts: bool = False) -> list[Line2D]:
    """Legend entries of :func:`snapshot_panel`."""
    h = [
        Line2D([], [], color=TRUE, lw=2, label="true shape"),
        Line2D([], [], color=EST, lw=1.5, label="estimate (P >= level)"),
        Line2D([], [], color=TRAJ, lw=1, marker="s", mec="k", ms=5, label="trajectory (window start)"),
        Line2D([], [], color=TRAJ, lw=0, marker="o", mec="k", ms=5, label="probe at snapshot"),
    ]
    if contacts:
        h += [
            Line2D([], [], color=CONTACT, lw=0, marker="*", mec="k", ms=8, label="contact in window"),
            Line2D([], [], color="k", lw=0, marker=".", ms=4, label="earlier contact"),
        ]
    return h


def box_axes(ax: plt.Axes, color: str = "k", lw: float = 3.0) -> None:
    """Frame an axes with a thick border (the paper's boxed final estimate)."""
    for sp in ax.spines.values():
        sp.set_linewidth(lw)
        sp.set_edgecolor(color)
