"""``ergoprobe export``: a 3D estimate as a closed mesh whose volume is the estimate's, a 2D one
as polygons with holes whose area is the mask's; read back by our own parsers and, where
installed, by trimesh; bad input is a one-line error with exit status 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ergoprobe.cli import main
from ergoprobe.export import estimate_polygons, polygons_area
from ergoprobe.grid import Grid
from ergoprobe.isosurface import is_closed, mesh_volume
from ergoprobe.record import RunResult


def _save(tmp_path, mask: np.ndarray, bounds: list) -> tuple:
    d = tmp_path / f"run{mask.ndim}d"
    cfg = {"scene": {"dim": mask.ndim, "bounds": bounds}, "eval_grid": list(mask.shape)}
    RunResult({"est_mask": mask, "est_P": mask.astype(float)}, cfg, {}).save(d)
    return d, Grid(np.asarray(bounds, dtype=float), mask.shape)


@pytest.fixture
def run3d(tmp_path):
    """A torus and a ball touching the wall, on a 48^3 grid of a box that is not the unit cube."""
    bounds = [[-0.5, 0.5], [0.0, 1.0], [0.0, 0.8]]
    g = Grid(np.array(bounds), (48, 48, 40))
    p = g.points
    torus = np.hypot(np.hypot(p[:, 0], p[:, 1] - 0.5) - 0.25, p[:, 2] - 0.4) - 0.1
    ball = np.linalg.norm(p - [0.5, 0.9, 0.1], axis=1) - 0.15
    mask = (np.minimum(torus, ball) < 0).reshape(g.shape)
    return _save(tmp_path, mask, bounds)[0], mask, g


def _read_stl(path):
    data = path.read_bytes()
    (n,) = np.frombuffer(data[80:84], dtype="<u4")
    rec = np.frombuffer(data[84:], dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    assert len(rec) == n
    tri = rec["v"].astype(float).reshape(-1, 3)
    verts, idx = np.unique(tri, axis=0, return_inverse=True)  # STL repeats shared vertices
    return verts, idx.reshape(-1, 3)


def _read_ply(path):
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    head = data[:end].decode().split("\n")
    nv = int(next(h for h in head if h.startswith("element vertex")).split()[-1])
    nf = int(next(h for h in head if h.startswith("element face")).split()[-1])
    verts = np.frombuffer(data[end : end + 24 * nv], dtype="<f8").reshape(nv, 3)
    rec = np.frombuffer(data[end + 24 * nv :], dtype=[("n", "u1"), ("i", "<i4", 3)])
    assert len(rec) == nf and np.all(rec["n"] == 3)
    return verts, rec["i"].astype(np.int64)


def _read_obj(path):
    lines = path.read_text().splitlines()
    verts = np.array([[float(t) for t in ln.split()[1:]] for ln in lines if ln.startswith("v ")])
    faces = np.array([[int(t) - 1 for t in ln.split()[1:]] for ln in lines if ln.startswith("f ")])
    return verts, faces


@pytest.mark.parametrize("fmt, reader", [("stl", _read_stl), ("ply", _read_ply), ("obj", _read_obj)])
def test_mesh_is_closed_and_has_the_estimates_volume(run3d, fmt, reader, capsys):
    d, mask, g = run3d
    assert main(["export", str(d), "--format", fmt]) == 0
    assert f"wrote {d / f'estimate.{fmt}'}" in capsys.readouterr().out
    v, f = reader(d / f"estimate.{fmt}")
    assert is_closed(f)
    vol = mask.sum() * g.cell_volume
    assert mesh_volume(v, f) == pytest.approx(vol, rel=0.02)
    # in workspace units: inside the box, closed on the wall x = 0.5 that the ball is cut by
    assert np.all(v >= g.bounds[:, 0] - 1e-6) and np.all(v <= g.bounds[:, 1] + 1e-6)
    assert v[:, 0].max() == pytest.approx(0.5, abs=1e-6)
    trimesh = pytest.importorskip("trimesh")
    tm = trimesh.load(d / f"estimate.{fmt}", force="mesh")
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.volume == pytest.approx(vol, rel=0.02)
    assert tm.body_count == 2


def _annulus_and_bar(tmp_path):
    bounds = [[0.0, 2.0], [0.0, 1.0]]
    g = Grid(np.array(bounds), (160, 80))
    p = g.points
    r = np.linalg.norm(p - [0.6, 0.5], axis=1)
    ring = (r < 0.35) & (r > 0.15)
    bar = (p[:, 0] > 1.5) & (p[:, 1] < 0.6)  # touches the walls x = 2 and y = 0
    mask = (ring | bar).reshape(g.shape)
    return (*_save(tmp_path, mask, bounds), mask)


def test_polygons_have_holes_and_the_masks_area(tmp_path):
    _, g, mask = _annulus_and_bar(tmp_path)
    polys = estimate_polygons(mask, g)
    assert sorted(len(p) for p in polys) == [1, 2]  # the bar, and the annulus with its hole
    cell = g.cell_volume
    assert abs(polygons_area(polys) - mask.sum() * cell) <= cell
    for p in polys:  # exteriors anticlockwise, holes clockwise, each enclosing its own share
        areas = [0.5 * np.sum(r[:, 0] * np.roll(r[:, 1], -1) - np.roll(r[:, 0], -1) * r[:, 1]) for r in p]
        assert areas[0] > 0 and all(a < 0 for a in areas[1:])
    hole = next(p for p in polys if len(p) == 2)[1]
    assert -0.5 * np.sum(hole[:, 0] * np.roll(hole[:, 1], -1) - np.roll(hole[:, 0], -1) * hole[:, 1]) == (
        pytest.approx(np.pi * 0.15**2, rel=0.05)
    )


def test_geojson_csv_svg_round_trip(tmp_path):
    d, g, mask = _annulus_and_bar(tmp_path)
    cell, area = g.cell_volume, mask.sum() * g.cell_volume
    for fmt in ("geojson", "csv", "svg"):
        assert main(["export", str(d), "--format", fmt]) == 0
    gj = json.loads((d / "estimate.geojson").read_text())
    rings = [[np.array(r) for r in f["geometry"]["coordinates"]] for f in gj["features"]]
    assert all(np.array_equal(r[0], r[-1]) for p in rings for r in p)  # closed rings, RFC 7946
    assert abs(polygons_area([[r[:-1] for r in p] for p in rings]) - area) <= cell
    rows = np.loadtxt(d / "estimate.csv", delimiter=",", skiprows=1)
    polys = [
        [rows[(rows[:, 0] == i) & (rows[:, 1] == j)][:, 3:] for j in np.unique(rows[rows[:, 0] == i, 1])]
        for i in np.unique(rows[:, 0])
    ]
    assert abs(polygons_area(polys) - area) <= cell
    svg = (d / "estimate.svg").read_text()
    assert svg.count("<path") == 2 and svg.count('fill-rule="evenodd"') == 2 and 'viewBox="0 0 2 1"' in svg


def test_bad_input_is_one_line_and_status_2(tmp_path, run3d, capsys):
    d3 = run3d[0]
    d2 = _annulus_and_bar(tmp_path)[0]
    cases = [
        ([str(tmp_path / "nowhere"), "--format", "stl"], "no such run directory"),
        ([str(tmp_path), "--format", "stl"], "not a run directory"),
        ([str(d2), "--format", "stl"], "a 2D run exports to the polygon formats"),
        ([str(d3), "--format", "svg"], "a 3D run exports to the mesh formats"),
        ([str(d3), "--format", "dxf"], "must be one of stl, ply, obj, geojson, svg, csv"),
    ]
    for argv, msg in cases:
        assert main(["export", *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert msg in err and "\n" not in err
    assert not list(d2.glob("estimate.*"))
