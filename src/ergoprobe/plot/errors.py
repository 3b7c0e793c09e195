"""Where estimates go wrong: the error map of each of several 2D runs of one scene.

Each panel shows the final estimate ``est_mask`` against the true shape on the evaluation
grid (grey: both solid, red: estimated solid but free, blue: solid but missed) with the
contact samples the estimator received (black) and the run's IoU and level in the title, so
that systematic errors across starts (retracted tips, bulges into untouched concavities)
show at a glance. Used by ``benchmarks/quality.py --errors``. Depends on matplotlib.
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
        2D runs (of one scene, or several).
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
    fig, axs = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.4 * rows + 0.6), squeeze=False)
    for k, (ax, res) in enumerate(zip(axs.ravel(), results, strict=False)):
        img, _ = error_image(res)
        scene = scene_of(res.config)
        b = scene.bounds
        ax.imshow(img.transpose(1, 0, 2), origin="lower", extent=(b[0, 0], b[0, 1], b[1, 0], b[1, 1]))
        draw_true(ax, scene, lw=0.8)
        X, y = res.arrays["train_X"], res.arrays["train_y"]
        ax.scatter(X[y == 1, 0], X[y == 1, 1], s=1.5, c="k", lw=0)
        m = res.metrics
        head = titles[k] if titles is not None else f"seed {res.config.get('seed', k)}"
        style_axes(ax, scene, f"{head}: IoU {m['iou']:.3f}, level {m.get('estimate_level', 0.5):.2f}")
        bb = np.stack([o.bbox() for o in scene.objects])
        ax.set_xlim(bb[:, 0, 0].min() - zoom, bb[:, 0, 1].max() + zoom)
        ax.set_ylim(bb[:, 1, 0].min() - zoom, bb[:, 1, 1].max() + zoom)
    for ax in axs.ravel()[len(results) :]:
        ax.axis("off")
    handles = [
        Patch(color=COLOURS["both"], label="estimated and true solid"),
        Patch(color=COLOURS["extra"], label="estimated solid, truly free"),
        Patch(color=COLOURS["missed"], label="true solid, missed"),
        plt.Line2D([], [], color=TRUE, lw=1, label="true boundary"),
        plt.Line2D([], [], color="k", lw=0, marker="o", ms=2, label="contact samples"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    if path is not None:
        save_png(fig, path, dpi=90)
    return fig
