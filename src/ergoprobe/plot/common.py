"""Shared drawing helpers: posterior heatmaps, true and estimated boundaries, trajectories.

Colours follow the paper: posterior in a blue-to-red map, trajectory magenta, true shape
green, estimate white (black is lost on the red interior). Depends on matplotlib.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from ergoprobe.grid import Grid
from ergoprobe.world.scene import Scene, scene_from_dict

CMAP = "jet"
TRAJ = "magenta"
TRUE = "limegreen"
EST = "white"


def scene_of(config: dict[str, Any]) -> Scene:
    """Rebuild the scene stored in a run's configuration."""
    return scene_from_dict(config["scene"], source="run config")


def draw_posterior(ax: plt.Axes, P: np.ndarray, grid: Grid, vmax: float | None = 1.0) -> Any:
    """Posterior ``P(y=1|x)`` as a heatmap on a 2D grid."""
    b = grid.bounds
    return ax.imshow(
        P.T,
        origin="lower",
        extent=(b[0, 0], b[0, 1], b[1, 0], b[1, 1]),
        cmap=CMAP,
        vmin=0.0,
        vmax=vmax,
        interpolation="bilinear",
        aspect="equal",
    )


def true_phi(scene: Scene, cells: int = 300) -> np.ndarray:
    """``phi`` of ``scene`` on the ``(cells, cells)`` grid :func:`draw_true` contours."""
    g = Grid.regular(scene.bounds, cells)
    return scene.sdf(g.points).reshape(g.shape)


def draw_true(ax: plt.Axes, scene: Scene, cells: int = 300, phi: np.ndarray | None = None, **kw: Any) -> None:
    """True object boundaries (the zero level set of ``phi``).

    ``phi`` is :func:`true_phi` of the scene, to draw one scene on many axes without
    evaluating its signed distance again (``(cells, cells)``; computed when ``None``).
    """
    g = Grid.regular(scene.bounds, cells)
    phi = true_phi(scene, cells) if phi is None else phi
    ax.contour(g.axes[0], g.axes[1], phi.T, levels=[0.0], colors=TRUE, linewidths=kw.pop("lw", 2.0), **kw)


def draw_estimate(ax: plt.Axes, mask: np.ndarray, grid: Grid, **kw: Any) -> None:
    """Estimated boundary, the contour of the estimated solid ``mask``."""
    m = np.asarray(mask, dtype=float)
    if 0 < m.sum() < m.size:
        ax.contour(grid.axes[0], grid.axes[1], m.T, levels=[0.5], colors=EST, linewidths=kw.pop("lw", 1.5), **kw)


def draw_traj(ax: plt.Axes, pos: np.ndarray, color: str = TRAJ, **kw: Any) -> None:
    """Probe trajectory (magenta by default); its start as a square and end as a circle."""
    if len(pos) == 0:
        return
    ax.plot(pos[:, 0], pos[:, 1], color=color, lw=kw.pop("lw", 0.8), **kw)
    ax.plot(pos[0, 0], pos[0, 1], "s", color=color, ms=6, mec="k", mew=0.5)
    ax.plot(pos[-1, 0], pos[-1, 1], "o", color=color, ms=5, mec="k", mew=0.5)


#: Colours of a team's further probes (the first one keeps :data:`TRAJ`).
TEAM_COLOURS = ("tab:orange", "tab:cyan", "tab:olive", "tab:pink", "tab:brown", "tab:purple", "tab:gray")


def body_paths(x: np.ndarray, run: dict[str, Any], dim: int) -> list[np.ndarray]:
    """``(T, dim)`` positions of every body of a run's true states ``x`` ``(T, n_x)``: one
    for the point probe or the arm, one per probe of a team (``world`` team or array)."""
    if run.get("world") not in ("team", "array"):
        return [x[:, :dim]]
    B = x.shape[1] // (2 * dim)
    return [x[:, 2 * dim * b : 2 * dim * b + dim] for b in range(B)]


def body_colour(b: int) -> str:
    """The colour of body ``b``'s path."""
    return TRAJ if b == 0 else TEAM_COLOURS[(b - 1) % len(TEAM_COLOURS)]


def style_axes(ax: plt.Axes, scene: Scene, title: str | None = None) -> None:
    """Workspace limits, equal aspect, axis labels."""
    b = scene.bounds
    ax.set_xlim(b[0, 0], b[0, 1])
    ax.set_ylim(b[1, 0], b[1, 1])
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    if title:
        ax.set_title(title, fontsize=9)


def snapshot_index(snap_t: np.ndarray, t: float) -> int:
    """Index of the last snapshot at or before ``t``."""
    return int(max(0, np.searchsorted(snap_t, t + 1e-9) - 1))


def save_png(fig: plt.Figure, path: str | Path, dpi: int = 110) -> Path:
    """Write ``fig`` to ``path`` atomically: drawn in memory, then written through
    :func:`ergoprobe.record.atomic_write_bytes` (a full disk leaves the earlier file whole
    and is a one-line :class:`~ergoprobe.errors.OutputError`). The format follows the suffix."""
    import io

    from ergoprobe.record import atomic_write_bytes

    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".").lower() or "png", dpi=dpi)
    atomic_write_bytes(path, buf.getvalue())
    return path
