"""Closed, consistently oriented isosurfaces of gridded 3D fields, in numpy alone.

Marching tetrahedra on the Freudenthal (Kuhn) split of every grid cube into six tetrahedra
along its main diagonal: the split of a shared face agrees between neighbouring cubes, so the
triangles of neighbouring tetrahedra meet edge to edge and, with the field padded by an
``outside`` value, the surface is closed (every edge in exactly two faces, once each way).
The 3D figures, the HTML view and ``ergoprobe export`` use it, so none of them needs
scikit-image. Depends on numpy.
"""

from __future__ import annotations

import numpy as np

from ergoprobe.grid import Grid

Surface = tuple[np.ndarray, np.ndarray]  # (V, 3) vertices, (F, 3) faces

# the six tetrahedra of a cube: paths 000 -> 111 along the axes in every order
_PATHS = ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0))
_CLIP = 1e-4  # edge fraction kept off the grid nodes, so that no two vertices coincide


def _tet_corners() -> np.ndarray:
    """``(6, 4, 3)`` corner offsets of the six tetrahedra of the unit cube."""
    out = np.zeros((6, 4, 3), dtype=np.int64)
    for t, path in enumerate(_PATHS):
        for s, axis in enumerate(path):
            out[t, s + 1 :, axis] += 1
    return out


def _crossing_tets(inside: np.ndarray) -> np.ndarray:
    """``(M, 4)`` node indices (into ``inside.ravel()``) of the tetrahedra the surface cuts."""
    n1, n2, n3 = inside.shape
    corner = {
        (a, b, c): inside[a : n1 - 1 + a, b : n2 - 1 + b, c : n3 - 1 + c]
        for a in (0, 1)
        for b in (0, 1)
        for c in (0, 1)
    }
    stack = np.stack(list(corner.values()))
    cubes = np.flatnonzero((stack.any(0) & ~stack.all(0)).ravel())
    i, j, k = np.unravel_index(cubes, (n1 - 1, n2 - 1, n3 - 1))
    off = _tet_corners()  # (6, 4, 3)
    gi = i[:, None, None] + off[None, :, :, 0]
    gj = j[:, None, None] + off[None, :, :, 1]
    gk = k[:, None, None] + off[None, :, :, 2]
    return ((gi * n2 + gj) * n3 + gk).reshape(-1, 4)


def _triangles(tets: np.ndarray, inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edge pairs ``(F, 3, 2)`` of each triangle and the ``(F, 4)`` tetrahedron it cuts.

    The tetrahedron's nodes are reordered inside-first; one inside node gives one triangle,
    three give one, two give the quad ``02-03-13-12`` as two triangles.
    """
    ins = inside[tets]
    count = ins.sum(1)
    keep = (count > 0) & (count < 4)
    tets, ins, count = tets[keep], ins[keep], count[keep]
    g = np.take_along_axis(tets, np.argsort(~ins, axis=1, kind="stable"), axis=1)
    parts, owners = [], []
    one, three, two = count == 1, count == 3, count == 2
    for mask, pairs in (
        (one, [[(0, 1), (0, 2), (0, 3)]]),
        (three, [[(3, 0), (3, 1), (3, 2)]]),
        (two, [[(0, 2), (0, 3), (1, 3)], [(0, 2), (1, 3), (1, 2)]]),
    ):
        for tri in pairs:
            p = np.array(tri)
            parts.append(g[mask][:, p])  # (m, 3, 2) node pairs
            owners.append(g[mask])
    return np.concatenate(parts), np.concatenate(owners)


def isosurface(values: np.ndarray, grid: Grid, level: float, outside: float, step: int = 1) -> Surface | None:
    """Closed surface ``values = level`` of cell-centred values on a 3D grid.

    Parameters
    ----------
    values
        ``grid.shape`` field.
    grid
        Its grid.
    level
        Iso value.
    outside
        Value assumed beyond the grid, so that surfaces touching the workspace walls close.
        The side of ``level`` it lies on is the outside: faces are oriented towards it.
    step
        Take every ``step``-th node per axis (2 gives about a quarter of the triangles).

    Returns
    -------
    (vertices, faces) or None
        ``(V, 3)`` workspace coordinates and ``(F, 3)`` indices, normals (right hand) pointing
        to the outside; ``None`` when the field does not cross ``level``.
    """
    v = np.asarray(values, dtype=float)[::step, ::step, ::step]
    v = np.pad(v, 1, constant_values=outside)
    if not (v.min() < level < v.max()):
        return None
    inside = (v < level) if outside > level else (v > level)
    flat, ins = v.ravel(), inside.ravel()
    tets = _crossing_tets(inside)
    pairs, owners = _triangles(tets, ins)
    spacing = np.asarray(grid.spacing, dtype=float) * step
    origin = np.array([ax[0] for ax in grid.axes]) - spacing  # the pad node
    nodes = np.stack(np.unravel_index(np.arange(v.size), v.shape), axis=1)  # (N, 3) node ijk

    # one vertex per cut grid edge, shared by every triangle that uses the edge
    lo, hi = pairs.min(-1), pairs.max(-1)
    keys = lo.astype(np.int64) * v.size + hi
    uniq, inv = np.unique(keys.ravel(), return_inverse=True)
    a, b = uniq // v.size, uniq % v.size
    t = np.clip((level - flat[a]) / (flat[b] - flat[a]), _CLIP, 1.0 - _CLIP)
    verts = origin + spacing * (nodes[a] + t[:, None] * (nodes[b] - nodes[a]))
    faces = inv.reshape(-1, 3)

    # orient each face from the inside nodes of its tetrahedron towards the outside ones
    p = verts[faces]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    w = ins[owners]
    xyz = nodes[owners].astype(float)
    d = (xyz * ~w[..., None]).sum(1) / (~w).sum(1)[:, None] - (xyz * w[..., None]).sum(1) / w.sum(1)[:, None]
    flip = np.einsum("fi,fi->f", normal, d * spacing) < 0
    faces[flip] = faces[flip][:, ::-1]
    return verts, faces


def mesh_volume(verts: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume of a closed, outward-oriented triangle mesh (divergence theorem)."""
    p = verts[faces]
    return float(np.einsum("fi,fi->f", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def is_closed(faces: np.ndarray) -> bool:
    """True when every directed edge occurs once and its reverse once: a closed, consistently
    oriented (watertight) surface."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    n = int(f.max()) + 1 if f.size else 1
    fwd = e[:, 0] * n + e[:, 1]
    rev = e[:, 1] * n + e[:, 0]
    u, c = np.unique(fwd, return_counts=True)
    return bool(np.all(c == 1) and np.array_equal(np.sort(fwd), np.sort(rev)) and len(u) == len(fwd))
