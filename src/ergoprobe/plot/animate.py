"""Animated GIF of a saved 2D run: posterior, estimate and a trailing trajectory window.

Depends on matplotlib (its Pillow writer; Pillow is a matplotlib dependency).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter

from ergoprobe.grid import Grid
from ergoprobe.plot.common import CMAP, EST, TRAJ, draw_true, plt, scene_of, style_axes
from ergoprobe.record import RunResult, atomic_write_bytes


def animate_run(result: RunResult, path: str | Path, fps: int = 8, trail: float = 2.0) -> Path:
    """Write an animated GIF, one frame per saved snapshot.

    Parameters
    ----------
    result
        A 2D run.
    path
        Output ``.gif``.
    fps
        Frames per second.
    trail
        Seconds of trajectory shown behind the probe.
    """
    scene = scene_of(result.config)
    a = result.arrays
    tg = Grid(scene.bounds, tuple(result.config["target_grid"]))
    b = scene.bounds
    fig, ax = plt.subplots(figsize=(4.2, 4.2), constrained_layout=True)
    im = ax.imshow(
        a["snap_P"][0].T,
        origin="lower",
        extent=(b[0, 0], b[0, 1], b[1, 0], b[1, 1]),
        cmap=CMAP,
        vmin=0,
        vmax=1,
        interpolation="bilinear",
    )
    draw_true(ax, scene)
    (line,) = ax.plot([], [], color=TRAJ, lw=1)
    (dot,) = ax.plot([], [], "o", color=TRAJ, mec="k", ms=5)
    style_axes(ax, scene)
    holder: dict[str, object] = {"cs": None}
    t = a["t"]
    pos = a["x"][:, :2]

    def frame(i: int):
        ti = a["snap_t"][i]
        im.set_data(a["snap_P"][i].T)
        if holder["cs"] is not None:
            holder["cs"].remove()  # type: ignore[attr-defined]
            holder["cs"] = None
        m = a["snap_mask"][i].astype(float)
        if 0 < m.sum() < m.size:
            holder["cs"] = ax.contour(tg.axes[0], tg.axes[1], m.T, levels=[0.5], colors=EST, linewidths=1.2)
        sel = (t >= ti - trail) & (t <= ti)
        line.set_data(pos[sel, 0], pos[sel, 1])
        k = int(np.searchsorted(t, ti, side="right") - 1)
        dot.set_data([pos[k, 0]], [pos[k, 1]])
        ax.set_title(f"{scene.name}  t = {ti:.1f} s  IoU {a['snap_iou'][i]:.2f}", fontsize=9)
        return im, line, dot

    anim = FuncAnimation(fig, frame, frames=len(a["snap_t"]), blit=False)
    path = Path(path)
    with tempfile.TemporaryDirectory() as scratch:  # the writer needs a file name; the target gets bytes
        tmp = Path(scratch) / "run.gif"
        anim.save(tmp, writer=PillowWriter(fps=fps))
        plt.close(fig)
        atomic_write_bytes(path, tmp.read_bytes())
    return path
