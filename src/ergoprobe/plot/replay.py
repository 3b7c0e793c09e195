"""The figure of an offline estimate (``ergoprobe estimate LOG``): the final posterior with
the recorded readings and the estimated boundary, and the true shape where a scene was
given. In 3D, three axis-aligned slices through the estimate's centre. Reads a saved
:class:`~ergoprobe.record.RunResult`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ergoprobe.grid import Grid
from ergoprobe.plot.common import TRUE, draw_estimate, draw_posterior, draw_true, plt, save_png, scene_of
from ergoprobe.record import RunResult


def _readings(ax: plt.Axes, X: np.ndarray, y: np.ndarray, axes: tuple[int, int] = (0, 1)) -> None:
    i, j = axes
    free, hit = X[y == 0], X[y == 1]
    ax.plot(free[:, i], free[:, j], ".", color="0.85", ms=0.8, alpha=0.5, label="free reading")
    ax.plot(hit[:, i], hit[:, j], ".", color="red", ms=2.0, label="contact reading")


def _title(result: RunResult) -> str:
    m = result.metrics
    head = f"{Path(str(result.config.get('log', 'log'))).name}: {m.get('n_samples', 0)} readings, "
    head += f"{m.get('n_contacts', 0)} contacts; estimate P >= {m.get('estimate_level', 0.5):.2f}"
    if "volume_iou" in m:
        head += f"\nvolume IoU {m['volume_iou']:.3f}, volume error {100 * m['volume_error']:.1f} %"
    elif "iou" in m:
        head += f"\nIoU {m['iou']:.3f}, area error {100 * m['area_error']:.1f} %"
    return head


def plot_replay(result: RunResult, path: str | Path | None = None):
    """Draw the final estimate of a replayed log; the figure is returned (and saved to ``path``)."""
    a, cfg = result.arrays, result.config
    bounds = np.asarray(cfg["bounds"], dtype=float)
    eg = Grid(bounds, tuple(cfg["eval_grid"]))
    scene = scene_of(cfg) if cfg.get("scene") else None
    X, y = a["sample_pos"], a["y"]
    if eg.n == 2:
        fig, axs = plt.subplots(1, 1, figsize=(5.6, 5.2), constrained_layout=True)
        axs = [axs]
        im = draw_posterior(axs[0], a["est_P"], eg)
        if scene is not None:
            draw_true(axs[0], scene)
        draw_estimate(axs[0], a["est_mask"], eg)
        _readings(axs[0], X, y)
        axs[0].set_xlim(*bounds[0])
        axs[0].set_ylim(*bounds[1])
        axs[0].set_aspect("equal")
        axs[0].set_xlabel("x")
        axs[0].set_ylabel("y")
    else:
        fig, axs = plt.subplots(1, 3, figsize=(13.5, 4.8), constrained_layout=True)
        im = _slices(axs, a, eg, scene)
    fig.colorbar(im, ax=list(axs), shrink=0.8, label="P(contact | x)")
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color="white", lw=1.5, label="estimate"),
        Line2D([], [], color="red", marker=".", lw=0, label="contact reading"),
        Line2D([], [], color="0.85", marker=".", lw=0, label="free reading"),
    ]
    if scene is not None:
        handles.insert(1, Line2D([], [], color=TRUE, lw=2, label="true shape"))
    axs[0].legend(handles=handles, loc="upper left", fontsize=7, framealpha=0.85)
    fig.suptitle(_title(result), fontsize=10)
    if path is not None:
        save_png(fig, path)
        plt.close(fig)
    return fig


def _slices(axs, a: dict[str, np.ndarray], eg: Grid, scene) -> object:
    """Mid-slices of a 3D estimate normal to z, y and x; readings within a cell of each."""
    mask = a["est_mask"]
    centre = [
        int(np.mean(np.nonzero(mask.any(axis=tuple(j for j in range(3) if j != i)))[0]))
        if mask.any()
        else eg.shape[i] // 2
        for i in range(3)
    ]
    im = None
    for ax, normal in zip(axs, (2, 1, 0), strict=True):
        keep = [i for i in range(3) if i != normal]
        sl = [slice(None)] * 3
        sl[normal] = centre[normal]
        g2 = Grid(eg.bounds[keep], tuple(eg.shape[i] for i in keep))
        im = draw_posterior(ax, a["est_P"][tuple(sl)], g2)
        draw_estimate(ax, mask[tuple(sl)], g2)
        level = eg.axes[normal][centre[normal]]
        near = np.abs(a["sample_pos"][:, normal] - level) <= eg.spacing[normal]
        _readings(ax, a["sample_pos"][near], a["y"][near], tuple(keep))
        if scene is not None:
            pts = np.zeros((g2.size, 3))
            pts[:, keep] = g2.points
            pts[:, normal] = level
            phi = scene.sdf(pts).reshape(g2.shape)
            if phi.min() < 0 < phi.max():
                ax.contour(g2.axes[0], g2.axes[1], phi.T, levels=[0.0], colors=TRUE, linewidths=2.0)
        ax.set_title(f"{'xyz'[normal]} = {level:.3f}", fontsize=9)
        ax.set_xlabel("xyz"[keep[0]])
        ax.set_ylabel("xyz"[keep[1]])
        ax.set_aspect("equal")
    return im
