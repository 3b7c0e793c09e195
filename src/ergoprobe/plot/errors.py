"""Where estimates go wrong: the error map of each of several runs of one scene.

Each panel shows the final estimate ``est_mask`` against the true shape on the evaluation
grid (grey: both solid, red: estimated solid but free, blue: solid but missed) with the
contact samples the estimator received (black) and the run's IoU and level in the title, so
that systematic errors across starts (retracted tips, bulges into untouched concavities)
show at a glance. A 3D run's panel is a view of its extra and missed voxels with the contact
samples, over the true solid's voxels in faint grey. Used by ``benchmarks/quality.py
--errors``. Depends on matplotlib.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.patches import Patch

from ergoprobe.grid import Grid
from ergoprobe.plot.common import TRUE, draw_true, plt, save_png, scene_of, style_axes
from ergoprobe.record import RunResult

#: RGB of the four cases: true positive, extra (false positive), missed, free.
COLOURS = {"both": (0.78, 0.78, 0.78), "extra": (0.85, 0.1, 0.1), "missed": (0.1, 0.25, 0.9), "free": (1, 1, 1)}


def error_image(result: RunResult) -> tuple[np.ndarray, Grid]:
    """``(Nx, Ny, 3)`` RGB error map of a 2D run's final estimate and its evaluation grid."""
    scene = scene_of(result.config)
    if scene.dim != 2:
        raise ValueError("error maps are drawn for 2D runs")
    grid = Grid(scene.bounds, tuple(result.config["eval_grid"]))
    est = np.asarray(result.arrays["est_mask"], dtype=bool)
    true = (scene.sdf(grid.points) <= 0).reshape(grid.shape)
    img = np.empty((*grid.shape, 3))
    img[:] = COLOURS["free"]
    img[est & true] = COLOURS["both"]
    img[est & ~true] = COLOURS["extra"]
    img[~est & true] = COLOURS["missed"]
    return img, grid


def error_voxels(result: RunResult) -> dict[str, np.ndarray]:
    """``{"extra", "missed", "true"}``: ``(m, 3)`` centres of a 3D run's evaluation cells that
    its final estimate holds but are free, that are solid but it misses, and that are solid."""
    scene = scene_of(result.config)
    if scene.dim != 3:
        raise ValueError("error voxels are drawn for 3D runs")
    grid = Grid(scene.bounds, tuple(result.config["eval_grid"]))
    est = np.asarray(result.arrays["est_mask"], dtype=bool).reshape(-1)
    true = scene.sdf(grid.points) <= 0
    return {"extra": grid.points[est & ~true], "missed": grid.points[~est & true], "true": grid.points[true]}


def _panel_3d(ax: plt.Axes, res: RunResult, head: str) -> None:
    """One 3D run's extra (red) and missed (blue) volume, contacts (black), truth (grey)."""
    vox = error_voxels(res)
    ax.scatter(*vox["true"].T, s=0.3, c=[COLOURS["both"]], alpha=0.15, lw=0)
    ax.scatter(*vox["extra"].T, s=2.0, c=[COLOURS["extra"]], lw=0)
    ax.scatter(*vox["missed"].T, s=2.0, c=[COLOURS["missed"]], lw=0)
    X, y = res.arrays["train_X"], res.arrays["train_y"]
    ax.scatter(*X[y == 1].T, s=1.5, c="k", lw=0)
    scene = scene_of(res.config)
    bb = np.stack([o.bbox() for o in scene.objects])
    for i, lim in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        lim(bb[:, i, 0].min() - 0.05, bb[:, i, 1].max() + 0.05)
    m = res.metrics
    ax.set_title(f"{head}: IoU {m['iou']:.3f}, volume error {100 * m['area_error']:.1f} %", fontsize=8)
    ax.tick_params(labelsize=6)


def plot_error_maps(
    results: Sequence[RunResult],
    titles: Sequence[str] | None = None,
    path: str | Path | None = None,
    columns: int = 5,
    zoom: float = 0.05,
) -> plt.Figure:
    """One error panel per run, cropped to the true objects' box grown by ``zoom``.

    Parameters
    ----------
    results
        Runs of one dimension (of one scene, or several): 2D maps or 3D views.
    titles
        One title prefix per run (default: ``seed N``).
    path
        Where to write the PNG (atomically); the figure is returned either way.
    columns
        Panels per row.
    zoom
        Margin around the objects' bounding box, workspace units.
    """
    if not results:
        raise ValueError("no runs to draw")
    rows = int(np.ceil(len(results) / columns))
    cols = min(columns, len(results))
    three = scene_of(results[0].config).dim == 3
    kw = {"subplot_kw": {"projection": "3d"}} if three else {}
    fig, axs = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.4 * rows + 0.6), squeeze=False, **kw)
    for k, (ax, res) in enumerate(zip(axs.ravel(), results, strict=False)):
        head = titles[k] if titles is not None else f"seed {res.config.get('seed', k)}"
        if three:
            _panel_3d(ax, res, head)
            continue
        img, _ = error_image(res)
        scene = scene_of(res.config)
        b = scene.bounds
        ax.imshow(img.transpose(1, 0, 2), origin="lower", extent=(b[0, 0], b[0, 1], b[1, 0], b[1, 1]))
        draw_true(ax, scene, lw=0.8)
        X, y = res.arrays["train_X"], res.arrays["train_y"]
        ax.scatter(X[y == 1, 0], X[y == 1, 1], s=1.5, c="k", lw=0)
        m = res.metrics
        style_axes(ax, scene, f"{head}: IoU {m['iou']:.3f}, level {m.get('estimate_level', 0.5):.2f}")
        bb = np.stack([o.bbox() for o in scene.objects])
        ax.set_xlim(bb[:, 0, 0].min() - zoom, bb[:, 0, 1].max() + zoom)
        ax.set_ylim(bb[:, 1, 0].min() - zoom, bb[:, 1, 1].max() + zoom)
    for ax in axs.ravel()[len(results) :]:
        ax.axis("off")
    handles = [
        Patch(color=COLOURS["both"], label="true solid" if three else "estimated and true solid"),
        Patch(color=COLOURS["extra"], label="estimated solid, truly free"),
        Patch(color=COLOURS["missed"], label="true solid, missed"),
        plt.Line2D([], [], color="k", lw=0, marker="o", ms=2, label="contact samples"),
    ]
    if not three:
        handles.insert(3, plt.Line2D([], [], color=TRUE, lw=1, label="true boundary"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    if path is not None:
        save_png(fig, path, dpi=90)
    return fig
