"""Views of a 3D run: a PNG report figure (matplotlib) and a self-contained interactive HTML
file (plotly, the JavaScript embedded: it opens without network access).

Both show the trajectory, the true surface and the estimated surface, the boundary of the
run's estimate ``{P(y=1|x) >= level}`` on the evaluation grid (:mod:`ergoprobe.isosurface`).
The PNG adds three axis-aligned slices of the posterior through the objects' centre and
the IoU and Gamma over time, in the layout of the paper's Fig. torus. Reads a saved
:class:`RunResult`. Depends on matplotlib; plotly is the optional extra ``ergoprobe[view3d]``,
imported only here and only when used.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy.ndimage import zoom

from ergoprobe.errors import ConfigError
from ergoprobe.grid import Grid
from ergoprobe.isosurface import Surface, isosurface
from ergoprobe.plot.common import CMAP, EST, TRUE, body_colour, body_paths, plt, save_png, scene_of
from ergoprobe.record import RunResult, atomic_write_bytes
from ergoprobe.world.mesh import Mesh
from ergoprobe.world.scene import Scene

EST_3D = "tab:orange"  # the estimate in the 3D panels (white is lost on a white background)


def has_plotly() -> bool:
    """True when plotly (for the HTML view) can be imported."""
    try:
        import plotly  # noqa: F401
    except ImportError:
        return False
    return True


def true_surface(scene: Scene, cells: int = 64, step: int = 1) -> Surface | None:
    """The objects' surfaces: a mesh's own triangles, the others the zero isosurface of the SDF."""
    parts: list[Surface] = []
    grid = Grid.regular(scene.bounds, cells)
    for obj in scene.objects:
        if isinstance(obj, Mesh):
            parts.append((obj.vertices, obj.faces))
            continue
        s = isosurface(obj.sdf(grid.points).reshape(grid.shape), grid, 0.0, outside=1.0, step=step)
        if s is not None:
            parts.append(s)
    return _concat(parts)


def _concat(parts: list[Surface]) -> Surface | None:
    if not parts:
        return None
    offs = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    return np.vstack([p[0] for p in parts]), np.vstack([p[1] + o for p, o in zip(parts, offs, strict=True)])


def estimate_field(result: RunResult) -> tuple[np.ndarray, Grid]:
    """The final posterior on the evaluation grid, with the cavities the estimate fills set to 1."""
    a = result.arrays
    scene_bounds = np.asarray(result.config["scene"]["bounds"], dtype=float)
    grid = Grid(scene_bounds, tuple(result.config["eval_grid"]))
    P = np.asarray(a["est_P"], dtype=float)
    mask = np.asarray(a["est_mask"], dtype=bool)
    return np.where(mask & (P < _level(result)), 1.0, P), grid


def _level(result: RunResult) -> float:
    """The run's estimate level (0.5 for results saved before it was recorded)."""
    return float(result.arrays["est_level"]) if "est_level" in result.arrays else 0.5


def surface_field(result: RunResult) -> tuple[np.ndarray, Grid]:
    """A field on the evaluation grid whose ``0.5`` isosurface is the boundary of the run's
    estimate ``est_mask``: the posterior mapped piecewise linearly so that the run's level
    ``est_level`` goes to 0.5 (0 and 1 stay), pushed to the estimate's side where the
    estimate differs from ``{P >= level}`` (filled cavities, solid kept near samples only)."""
    a = result.arrays
    field, grid = estimate_field(result)
    L = float(np.clip(_level(result), 1e-6, 1.0 - 1e-6))
    f = np.where(field < L, 0.5 * field / L, 0.5 + 0.5 * (field - L) / (1.0 - L))
    mask = np.asarray(a["est_mask"], dtype=bool)
    eps = 1e-3
    return np.where(mask, np.maximum(f, 0.5 + eps), np.minimum(f, 0.5 - eps)), grid


def estimate_surface(result: RunResult, step: int = 1) -> Surface | None:
    """The boundary of the estimated solid ``est_mask`` (see :func:`surface_field`)."""
    field, grid = surface_field(result)
    return isosurface(field, grid, 0.5, outside=0.0, step=step)


def objects_centre(scene: Scene) -> np.ndarray:
    """``(3,)`` centre of the objects' joint bounding box (where the slices are cut)."""
    bb = np.stack([o.bbox() for o in scene.objects])
    return 0.5 * (bb[:, :, 0].min(0) + bb[:, :, 1].max(0))


# -- the PNG -------------------------------------------------------------------------------------
def _draw_surface(ax: Any, surf: Surface | None, **kw: Any) -> None:
    if surf is None:
        return
    v, f = surf
    ax.plot_trisurf(v[:, 0], v[:, 1], f, v[:, 2], **kw)


def _style3d(ax: Any, scene: Scene, title: str) -> None:
    b = scene.bounds
    ax.set_xlim(*b[0])
    ax.set_ylim(*b[1])
    ax.set_zlim(*b[2])
    ax.set_box_aspect(tuple(b[:, 1] - b[:, 0]))
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    ax.set_title(title, fontsize=9)
    ax.view_init(elev=28, azim=-60)


def _slice(ax: Any, scene: Scene, field: np.ndarray, mask: np.ndarray, grid: Grid, axis: int, at: float) -> Any:
    """Posterior, true and estimated boundary on the plane ``x_axis = at``."""
    i = int(np.clip(np.searchsorted(grid.axes[axis], at), 0, grid.shape[axis] - 1))
    keep = [a for a in range(3) if a != axis]
    P = np.take(field, i, axis=axis)
    M = np.take(mask, i, axis=axis).astype(float)
    b = scene.bounds
    im = ax.imshow(
        P.T,
        origin="lower",
        extent=(b[keep[0], 0], b[keep[0], 1], b[keep[1], 0], b[keep[1], 1]),
        cmap=CMAP,
        vmin=0.0,
        vmax=1.0,
        interpolation="bilinear",
        aspect="equal",
    )
    # true boundary on a fine grid of the plane
    u = np.linspace(b[keep[0], 0], b[keep[0], 1], 240)
    w = np.linspace(b[keep[1], 0], b[keep[1], 1], 240)
    U, W = np.meshgrid(u, w, indexing="ij")
    pts = np.empty((U.size, 3))
    pts[:, axis] = grid.axes[axis][i]
    pts[:, keep[0]], pts[:, keep[1]] = U.ravel(), W.ravel()
    phi = scene.sdf(pts).reshape(U.shape)
    if phi.min() < 0 < phi.max():
        ax.contour(u, w, phi.T, levels=[0.0], colors=TRUE, linewidths=2.0)
    if 0 < M.sum() < M.size:
        ax.contour(grid.axes[keep[0]], grid.axes[keep[1]], M.T, levels=[0.5], colors=EST, linewidths=1.5)
    names = "xyz"
    ax.set_xlabel(names[keep[0]])
    ax.set_ylabel(names[keep[1]])
    ax.set_title(f"slice {names[axis]} = {grid.axes[axis][i]:.2f}", fontsize=9)
    return im


def plot_view3d(result: RunResult, path: str | Path | None = None):
    """The report figure of a 3D run (the paper's Fig. torus, plus slices and the error over time).

    Top: the trajectory on the true surface; the estimated surface with the contacts; the
    IoU and Gamma over time. Bottom: the posterior on three axis-aligned planes through the
    objects' centre, with the true (green) and estimated (white) boundaries.

    Parameters
    ----------
    result
        A finished 3D run.
    path
        Where to write the PNG; the figure is returned either way.
    """
    scene = scene_of(result.config)
    if scene.dim != 3:
        raise ValueError("plot_view3d draws 3D runs; use ergoprobe.plot.summary for 2D")
    a = result.arrays
    field, grid = estimate_field(result)
    mask = np.asarray(a["est_mask"], dtype=bool)
    contacts = a["sample_pos"][a["y"] == 1]
    true_s = true_surface(scene, cells=48)
    surf = surface_field(result)[0]
    small = zoom(surf, 0.5, order=1) if min(grid.shape) >= 32 else surf
    small_grid = Grid(grid.bounds, small.shape)
    est_s = isosurface(small, small_grid, 0.5, outside=0.0)

    fig = plt.figure(figsize=(14, 9), constrained_layout=True)
    gs = fig.add_gridspec(2, 3, height_ratios=[1.15, 1])
    ax = fig.add_subplot(gs[0, 0], projection="3d")
    _draw_surface(ax, true_s, color=TRUE, alpha=0.35, linewidth=0)
    for b, track in enumerate(body_paths(a["x"], result.config.get("run", {}), 3)):  # a team: every probe
        ax.plot(track[:, 0], track[:, 1], track[:, 2], color=body_colour(b), lw=0.6)
        ax.plot(*track[0], "s", color=body_colour(b), mec="k", ms=6)
    _style3d(ax, scene, "trajectory (magenta) and true surface (green)")
    ax = fig.add_subplot(gs[0, 1], projection="3d")
    _draw_surface(ax, est_s, color=EST_3D, alpha=0.7, linewidth=0, shade=True)
    if len(contacts):
        ax.scatter(contacts[:, 0], contacts[:, 1], contacts[:, 2], s=4, c="k", depthshade=False)
    _style3d(ax, scene, "reported estimate (orange), contacts (black)")
    _draw_over_time(fig.add_subplot(gs[0, 2]), result)
    _draw_slices(fig, gs, scene, field, mask, grid)
    fig.suptitle(_suptitle(result, scene.name), fontsize=10)
    if path is not None:
        save_png(fig, path, dpi=100)
        plt.close(fig)
    return fig


def _draw_over_time(ax: Any, result: RunResult) -> None:
    """The volume IoU and Gamma over time, with the first contact."""
    a, m = result.arrays, result.metrics
    ax.plot(a["snap_t"], a["snap_iou"], color="tab:blue", lw=1.5, label="volume IoU")
    ax.set_ylim(0, 1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("volume IoU (target grid)", color="tab:blue")
    ax.grid(alpha=0.3)
    first = m.get("first_contact_s")
    if first is not None:
        ax.axvline(first, color="tab:red", ls="--", lw=1, label=f"first contact ({first:.2f} s)")
    ax2 = ax.twinx()
    ax2.plot(a["snap_t"], a["snap_gamma"], color="k", lw=1, label=r"$\Gamma$ [volume]")
    ax2.set_ylabel(r"$\Gamma$ [volume]")
    lines = ax.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
    ax.legend(lines, [ln.get_label() for ln in lines], loc="center right", fontsize=8)
    ax.set_title("estimate over time", fontsize=9)


def _draw_slices(fig: Any, gs: Any, scene: Scene, field: np.ndarray, mask: np.ndarray, grid: Grid) -> None:
    """The bottom row: the posterior on three axis-aligned planes through the objects' centre,
    with a legend of the boundaries and the posterior's colour bar."""
    from matplotlib.lines import Line2D

    centre = objects_centre(scene)
    im = None
    for col, axis in enumerate((2, 1, 0)):
        ax = fig.add_subplot(gs[1, col])
        im = _slice(ax, scene, field, mask, grid, axis, float(centre[axis]))
    handles = [
        Line2D([], [], color=TRUE, lw=2, label="true boundary"),
        Line2D([], [], color=EST, lw=1.5, label="estimate"),
    ]
    fig.axes[-1].legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.85)
    if im is not None:
        fig.colorbar(im, ax=fig.axes[-3:], shrink=0.8, pad=0.01, label="P(contact | x)")


def _num(m: dict, *keys: str) -> float:
    """The first of ``keys`` in the metrics that holds a number (JSON null, e.g. no surface
    estimated yet, reads as NaN)."""
    for k in keys:
        if m.get(k) is not None:
            return float(m[k])
    return float("nan")


def _suptitle(result: RunResult, name: str) -> str:
    """The figure's title: the run's volume metrics, torus hole, contacts and duration."""
    m = result.metrics
    hole = m.get("torus_holes")
    extra = ""
    if hole:
        h = hole[0]
        extra = f", hole {'open' if h['hole_open'] else 'closed'} (P at centre {_num(h, 'P_centre'):.2f})"

    def num(key: str, alt: str, scale: float = 1.0, digits: int = 3) -> str:
        v = m.get(key, m.get(alt))
        return "n/a" if v is None else f"{scale * float(v):.{digits}f}"  # None: nothing touched yet

    return (
        f"{name}: volume IoU {num('volume_iou', 'iou')}, volume error "
        f"{num('volume_error', 'area_error', 100.0, 1)} %, mean surface distance "
        f"{num('surface_distance_mean', 'surface_distance_mean')}{extra}; {m.get('n_contacts', 0)} contacts in "
        f"{m.get('n_samples', 0)} samples over {float(result.config['run']['duration']):g} s"
    )


# -- the HTML ------------------------------------------------------------------------------------
def _mesh3d(go: Any, surf: Surface, name: str, color: str, opacity: float) -> Any:
    v, f = surf
    return go.Mesh3d(
        x=v[:, 0],
        y=v[:, 1],
        z=v[:, 2],
        i=f[:, 0],
        j=f[:, 1],
        k=f[:, 2],
        color=color,
        opacity=opacity,
        name=name,
        showlegend=True,
        flatshading=False,
    )


def figure_html(result: RunResult, max_points: int = 20000) -> Any:
    """The interactive plotly figure: true surface, estimated surface, trajectory, contacts."""
    try:
        import plotly.graph_objects as go
    except ImportError:
        raise ConfigError("the interactive 3D view needs plotly: pip install 'ergoprobe[view3d]'") from None
    scene = scene_of(result.config)
    a, m = result.arrays, result.metrics
    traces = []
    true_s = true_surface(scene)
    if true_s is not None:
        traces.append(_mesh3d(go, true_s, "true surface", "limegreen", 0.35))
    est_s = estimate_surface(result)
    if est_s is not None:
        traces.append(_mesh3d(go, est_s, "estimate", "darkorange", 0.6))
    paths = body_paths(a["x"], result.config.get("run", {}), 3)  # a team: one trace per probe
    stride = max(1, len(paths[0]) * len(paths) // max_points)
    for b, pos in enumerate(paths):
        traces.append(
            go.Scatter3d(
                x=pos[::stride, 0],
                y=pos[::stride, 1],
                z=pos[::stride, 2],
                mode="lines",
                line={"color": "magenta" if b == 0 else body_colour(b).removeprefix("tab:"), "width": 3},
                name="trajectory" if len(paths) == 1 else f"probe {b}",
            )
        )
    c = a["sample_pos"][a["y"] == 1]
    if len(c):
        traces.append(
            go.Scatter3d(
                x=c[:, 0],
                y=c[:, 1],
                z=c[:, 2],
                mode="markers",
                marker={"size": 2.5, "color": "black"},
                name=f"contacts ({len(c)})",
            )
        )
    traces.append(
        go.Scatter3d(
            x=pos[:1, 0],
            y=pos[:1, 1],
            z=pos[:1, 2],
            mode="markers",
            marker={"size": 5, "color": "magenta", "symbol": "square"},
            name="start",
        )
    )
    b = scene.bounds
    fig = go.Figure(traces)
    fig.update_layout(
        title=(
            f"{scene.name}: volume IoU {m.get('volume_iou', m.get('iou', float('nan'))):.3f}, "
            f"{m.get('n_contacts', 0)} contacts, {float(result.config['run']['duration']):g} s"
        ),
        scene={
            "xaxis": {"range": list(b[0]), "title": "x"},
            "yaxis": {"range": list(b[1]), "title": "y"},
            "zaxis": {"range": list(b[2]), "title": "z"},
            "camera": {"eye": {"x": 1.25, "y": -1.35, "z": 1.55}},
            "aspectmode": "manual",
            "aspectratio": dict(zip("xyz", (b[:, 1] - b[:, 0]) / (b[:, 1] - b[:, 0]).max(), strict=True)),
        },
        legend={"x": 0.0, "y": 1.0},
        margin={"l": 0, "r": 0, "t": 40, "b": 0},
    )
    return fig


def write_html(result: RunResult, path: str | Path) -> Path:
    """Write the interactive view as one self-contained HTML file (plotly.js embedded)."""
    fig = figure_html(result)
    html = fig.to_html(include_plotlyjs=True, full_html=True, include_mathjax=False)
    p = Path(path)
    atomic_write_bytes(p, html.encode())
    return p
