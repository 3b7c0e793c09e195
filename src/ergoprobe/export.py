"""A saved run's estimate as files other tools read: a closed triangle mesh of a 3D estimate
(STL, PLY, OBJ) or the polygons, holes included, of a 2D one (GeoJSON, SVG, CSV).

Both are traced from the run's estimated solid ``est_mask`` on its evaluation grid, in
workspace units: the mesh by :func:`ergoprobe.isosurface.isosurface` of the mask (its volume
is the mask's to a fraction of a per cent), the polygons by contourpy (matplotlib's contour
engine) of the mask. The writers are our own, a few lines each, so the files are the same
whether or not trimesh is installed; each file is written atomically. Depends on numpy and
contourpy.
"""

from __future__ import annotations

import io
import itertools
import json
import struct
from pathlib import Path

import numpy as np

from ergoprobe.errors import ConfigError
from ergoprobe.grid import Grid
from ergoprobe.isosurface import isosurface
from ergoprobe.record import RunResult, atomic_write_bytes

MESH_FORMATS = ("stl", "ply", "obj")
POLYGON_FORMATS = ("geojson", "svg", "csv")
FORMATS = MESH_FORMATS + POLYGON_FORMATS

Ring = np.ndarray  # (m, 2) vertices of a closed ring, first vertex not repeated
Polygon = list[Ring]  # exterior (anticlockwise) first, then its holes (clockwise)


# -- the estimate ---------------------------------------------------------------------------
def load_run(run_dir: Path) -> RunResult:
    """The run saved in ``run_dir``; :class:`ConfigError` when it is not a run directory."""
    if not run_dir.is_dir():
        raise ConfigError("no such run directory", source=str(run_dir))
    missing = [n for n in ("result.npz", "config.json") if not (run_dir / n).exists()]
    if missing:
        raise ConfigError(f"not a run directory (no {' or '.join(missing)})", source=str(run_dir))
    res = RunResult.load(run_dir)
    if "est_mask" not in res.arrays:
        raise ConfigError("the run holds no estimate (no est_mask in result.npz)", source=str(run_dir))
    return res


def estimate_grid(result: RunResult, source: str = "run") -> tuple[np.ndarray, Grid]:
    """The estimated solid ``grid.shape`` and its evaluation grid (workspace units)."""
    mask = np.asarray(result.arrays["est_mask"], dtype=bool)
    scene = result.config.get("scene") or {}
    bounds = scene.get("bounds", result.config.get("bounds"))
    if bounds is None:
        raise ConfigError("config.json gives no workspace bounds (scene.bounds)", source=source)
    b = np.asarray(bounds, dtype=float)
    if b.shape != (mask.ndim, 2):
        raise ConfigError(f"scene.bounds {b.tolist()} do not fit a {mask.ndim}D estimate", source=source)
    return mask, Grid(b, mask.shape)


def estimate_mesh(mask: np.ndarray, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """Closed, outward-oriented mesh ``(V, 3)``, ``(F, 3)`` of a 3D solid; empty when none."""
    surf = isosurface(mask.astype(float), grid, 0.5, outside=0.0)
    if surf is None:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return surf


def _signed_area(ring: Ring) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def estimate_polygons(mask: np.ndarray, grid: Grid) -> list[Polygon]:
    """The 2D solid as polygons with holes: the ``0.5`` contour of the mask (padded by a
    free cell so that a solid touching the walls closes), exteriors anticlockwise and holes
    clockwise (RFC 7946)."""
    import contourpy

    z = np.pad(mask.astype(float), 1).T  # contourpy wants (ny, nx)
    x = np.concatenate([[grid.axes[0][0] - grid.spacing[0]], grid.axes[0], [grid.axes[0][-1] + grid.spacing[0]]])
    y = np.concatenate([[grid.axes[1][0] - grid.spacing[1]], grid.axes[1], [grid.axes[1][-1] + grid.spacing[1]]])
    gen = contourpy.contour_generator(x, y, z, fill_type=contourpy.FillType.OuterOffset)
    points, offsets = gen.filled(0.5, 2.0)
    polygons: list[Polygon] = []
    for pts, off in zip(points, offsets, strict=True):
        rings = []
        for k, (a, b) in enumerate(itertools.pairwise(off)):
            ring = np.asarray(pts[a:b], dtype=float)
            if len(ring) > 1 and np.array_equal(ring[0], ring[-1]):
                ring = ring[:-1]
            want = 1.0 if k == 0 else -1.0
            rings.append(ring if _signed_area(ring) * want > 0 else ring[::-1])
        polygons.append(rings)
    return polygons


def polygons_area(polygons: list[Polygon]) -> float:
    """Area enclosed by the polygons, holes subtracted (the rings' signed areas summed)."""
    return float(sum(_signed_area(r) for p in polygons for r in p))


# -- mesh writers -----------------------------------------------------------------------------
def stl_bytes(verts: np.ndarray, faces: np.ndarray) -> bytes:
    """Binary STL: an 80-byte header, the face count, per face its normal and three vertices."""
    tri = verts[faces].astype(np.float32)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(norm > 0, n / np.where(norm > 0, norm, 1.0), 0.0).astype(np.float32)
    rec = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    rec["n"], rec["v"] = n, tri
    header = b"ergoprobe estimate, workspace units".ljust(80, b" ")
    return header + struct.pack("<I", len(faces)) + rec.tobytes()


def ply_bytes(verts: np.ndarray, faces: np.ndarray) -> bytes:
    """Binary little-endian PLY with float64 vertices and int32 triangles."""
    head = (
        "ply\nformat binary_little_endian 1.0\ncomment ergoprobe estimate, workspace units\n"
        f"element vertex {len(verts)}\nproperty double x\nproperty double y\nproperty double z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode()
    rec = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", 3)])
    rec["n"], rec["i"] = 3, faces
    return head + np.ascontiguousarray(verts, dtype="<f8").tobytes() + rec.tobytes()


def obj_bytes(verts: np.ndarray, faces: np.ndarray) -> bytes:
    """Wavefront OBJ text (1-based indices)."""
    buf = io.StringIO()
    buf.write("# ergoprobe estimate, workspace units\n")
    np.savetxt(buf, verts, fmt="v %.9g %.9g %.9g")
    np.savetxt(buf, faces + 1, fmt="f %d %d %d")
    return buf.getvalue().encode()


# -- polygon writers --------------------------------------------------------------------------
def _closed(ring: Ring) -> list[list[float]]:
    return [[float(a), float(b)] for a, b in np.vstack([ring, ring[:1]])]


def geojson_bytes(polygons: list[Polygon]) -> bytes:
    """A GeoJSON FeatureCollection, one Polygon feature per connected solid (RFC 7946 rings)."""
    feats = [
        {
            "type": "Feature",
            "properties": {"id": i},
            "geometry": {"type": "Polygon", "coordinates": [_closed(r) for r in p]},
        }
        for i, p in enumerate(polygons)
    ]
    return (json.dumps({"type": "FeatureCollection", "features": feats}) + "\n").encode()


def svg_bytes(polygons: list[Polygon], grid: Grid) -> bytes:
    """An SVG in workspace units (y up, as in the figures), one even-odd filled path per polygon."""
    (x0, x1), (y0, y1) = grid.bounds
    paths = []
    for p in polygons:
        d = " ".join("M " + " L ".join(f"{x:.9g} {y0 + y1 - y:.9g}" for x, y in r) + " Z" for r in p)
        paths.append(f'  <path fill-rule="evenodd" fill="black" d="{d}"/>')
    body = "\n".join(paths)
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="{x0:.9g} {y0:.9g} {x1 - x0:.9g} {y1 - y0:.9g}" '
        f'width="{x1 - x0:.9g}in" height="{y1 - y0:.9g}in">\n{body}\n</svg>\n'
    ).encode()


def csv_bytes(polygons: list[Polygon]) -> bytes:
    """One row per vertex: ``polygon,ring,vertex,x,y`` (ring 0 the exterior, 1... its holes)."""
    rows = ["polygon,ring,vertex,x,y"]
    for i, p in enumerate(polygons):
        for j, r in enumerate(p):
            rows += [f"{i},{j},{k},{x:.9g},{y:.9g}" for k, (x, y) in enumerate(r)]
    return ("\n".join(rows) + "\n").encode()


# -- entry point ------------------------------------------------------------------------------
def export_run(run_dir: Path, fmt: str, out: Path | None = None) -> tuple[Path, str]:
    """Write the estimate of the run in ``run_dir`` as ``fmt``; returns the file and a line
    describing it. :class:`ConfigError` for a directory that is not a run, an unknown format,
    or a format of the other dimension."""
    if fmt not in FORMATS:
        raise ConfigError(f"must be one of {', '.join(FORMATS)}, got {fmt!r}", source="argument", key="--format")
    res = load_run(run_dir)
    mask, grid = estimate_grid(res, str(run_dir / "config.json"))
    dim = mask.ndim
    if (fmt in MESH_FORMATS) != (dim == 3):
        kinds = "mesh formats stl, ply, obj" if dim == 3 else "polygon formats geojson, svg, csv"
        raise ConfigError(f"a {dim}D run exports to the {kinds}, not {fmt}", source="argument", key="--format")
    path = out if out is not None else run_dir / f"estimate.{fmt}"
    cell = float(np.prod(grid.spacing))
    if dim == 3:
        v, f = estimate_mesh(mask, grid)
        data = {"stl": stl_bytes, "ply": ply_bytes, "obj": obj_bytes}[fmt](v, f)
        from ergoprobe.isosurface import mesh_volume

        line = f"{len(f)} triangles, volume {mesh_volume(v, f):.6g} (estimate {mask.sum() * cell:.6g})"
    else:
        polys = estimate_polygons(mask, grid)
        data = {"geojson": geojson_bytes, "csv": csv_bytes}[fmt](polys) if fmt != "svg" else svg_bytes(polys, grid)
        holes = sum(len(p) - 1 for p in polys)
        area = polygons_area(polys)
        line = f"{len(polys)} polygons, {holes} holes, area {area:.6g} (estimate {mask.sum() * cell:.6g})"
    atomic_write_bytes(path, data)
    return path, line
