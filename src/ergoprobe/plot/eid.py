"""Fig. 1B: the final posterior and target beside the expected information density (EID) of
the known square, with their correlations. Depends on matplotlib.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ergoprobe.grid import Grid
from ergoprobe.plot.common import draw_estimate, draw_true, plt, save_png, style_axes
from ergoprobe.world.scene import Scene


def _image(ax: plt.Axes, Z: np.ndarray, grid: Grid, cmap: str = "jet", vmax: float | None = None):
    b = grid.bounds
    return ax.imshow(
        Z.T,
        origin="lower",
        extent=(b[0, 0], b[0, 1], b[1, 0], b[1, 1]),
        cmap=cmap,
        vmin=0.0,
        vmax=vmax,
        interpolation="bilinear",
        aspect="equal",
    )


def plot_eid(
    scene: Scene,
    grid: Grid,
    posterior: np.ndarray,
    mask: np.ndarray,
    target: np.ndarray,
    eid: np.ndarray,
    numbers: Mapping[str, float],
    path: str | Path,
) -> None:
    """Three panels: final posterior, final target density, EID of the known square.

    Parameters
    ----------
    scene
        The square scene.
    grid
        Grid of the three fields.
    posterior, mask, target, eid
        ``grid.shape`` fields: ``P(y=1|x)``, the estimated solid, the target density and
        the EID (both densities normalised to integrate to 1).
    numbers
        ``r_posterior``, ``r_target`` (Pearson), ``s`` (sensor scale),
        ``corner_ratio_posterior``, ``corner_ratio_eid``.
    path
        Output PNG.
    """
    fig, axes = plt.subplots(1, 3, figsize=(13.2, 4.6), constrained_layout=True)
    im = _image(axes[0], posterior, grid, vmax=1.0)
    draw_estimate(axes[0], mask, grid)
    fig.colorbar(im, ax=axes[0], shrink=0.85, label="P(contact | x)")
    style_axes(axes[0], scene, "final posterior P(y=1|x), estimate (white)")
    im = _image(axes[1], target, grid, vmax=float(np.quantile(target, 0.999)))
    fig.colorbar(im, ax=axes[1], shrink=0.85, label="target density [1/area]")
    style_axes(
        axes[1],
        scene,
        f"final target density\nPearson r with EID = {numbers['r_target']:.2f}",
    )
    im = _image(axes[2], eid, grid, vmax=float(eid.max()))
    fig.colorbar(im, ax=axes[2], shrink=0.85, label="EID [1/area]")
    style_axes(
        axes[2],
        scene,
        f"EID of the known square (s = {numbers['s']:g})\n"
        f"corner / mid-edge: EID {numbers['corner_ratio_eid']:.2f}, "
        f"posterior {numbers['corner_ratio_posterior']:.2f}",
    )
    for ax in axes:
        draw_true(ax, scene, lw=1.2, linestyles="--")
    axes[0].plot([], [], color="limegreen", ls="--", label="true square")
    axes[0].plot([], [], color="white", label="estimate")
    axes[0].legend(loc="upper left", fontsize=7, facecolor="0.3", labelcolor="white")
    fig.suptitle(
        f"posterior vs expected information density: Pearson r = {numbers['r_posterior']:.2f} (posterior), "
        f"{numbers['r_target']:.2f} (target)",
        fontsize=10,
    )
    save_png(fig, path, dpi=110)
    plt.close(fig)
