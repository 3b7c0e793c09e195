"""Closed isosurfaces in numpy alone (marching tetrahedra), and 3D without the optional extras:
the figures of a torus run need neither scikit-image, plotly nor trimesh."""

from __future__ import annotations

import builtins

import numpy as np
import pytest

from ergoprobe.grid import Grid
from ergoprobe.isosurface import is_closed, isosurface, mesh_volume

OPTIONAL = ("skimage", "plotly", "trimesh")


def _ball(cells: int, centre: float, radius: float) -> tuple[np.ndarray, Grid]:
    g = Grid.regular([[0, 1]] * 3, cells)
    return np.linalg.norm(g.points - centre, axis=1).reshape(g.shape) - radius, g


def test_ball_is_closed_outward_and_has_its_volume():
    phi, g = _ball(48, 0.5, 0.3)
    v, f = isosurface(phi, g, 0.0, outside=1.0)
    assert is_closed(f)
    np.testing.assert_allclose(np.linalg.norm(v - 0.5, axis=1), 0.3, atol=2e-3)
    assert mesh_volume(v, f) == pytest.approx(4 / 3 * np.pi * 0.3**3, rel=5e-3)  # positive: normals point out
    # the same solid as the inside of a field that is high inside (a mask, a posterior)
    v2, f2 = isosurface(-phi, g, 0.0, outside=-1.0)
    assert is_closed(f2) and mesh_volume(v2, f2) == pytest.approx(mesh_volume(v, f), rel=1e-9)


def test_surface_cut_by_the_walls_closes_and_a_mask_keeps_its_voxel_volume():
    phi, g = _ball(40, 0.0, 0.5)  # an eighth of a ball in the corner of the box
    _, f = isosurface(phi, g, 0.0, outside=1.0)
    assert is_closed(f)
    mask = (phi < 0).astype(float)
    vm, fm = isosurface(mask, g, 0.5, outside=0.0)
    assert is_closed(fm)
    cell = float(np.prod(g.spacing))
    assert mesh_volume(vm, fm) == pytest.approx(mask.sum() * cell, rel=0.02)


def test_two_bodies_and_a_hole_and_an_empty_field():
    g = Grid.regular([[0, 1]] * 3, 40)
    p = g.points
    q = np.hypot(np.hypot(p[:, 0] - 0.5, p[:, 1] - 0.5) - 0.25, p[:, 2] - 0.5) - 0.1  # torus
    ball = np.linalg.norm(p - [0.85, 0.85, 0.85], axis=1) - 0.08
    phi = np.minimum(q, ball).reshape(g.shape)
    v, f = isosurface(phi, g, 0.0, outside=1.0)
    assert is_closed(f)
    exact = 2 * np.pi**2 * 0.25 * 0.1**2 + 4 / 3 * np.pi * 0.08**3
    assert mesh_volume(v, f) == pytest.approx(exact, rel=0.03)
    # Euler characteristic: torus 0 plus sphere 2
    edges = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
    assert len(v) - len(edges) + len(f) == 2
    assert isosurface(phi, g, -1.0, outside=1.0) is None
    assert not is_closed(f[:-1])


def test_agrees_with_scikit_image_marching_cubes():
    skimage = pytest.importorskip("skimage.measure")
    phi, g = _ball(32, 0.5, 0.27)
    v, f = isosurface(phi, g, 0.0, outside=1.0)
    vs, fs, _, _ = skimage.marching_cubes(np.pad(phi, 1, constant_values=1.0), 0.0, spacing=tuple(g.spacing))
    ours, theirs = mesh_volume(v, f), abs(mesh_volume(vs, fs))
    assert ours == pytest.approx(theirs, rel=5e-3)


@pytest.fixture
def no_extras(monkeypatch):
    """Imports of scikit-image, plotly and trimesh fail, as on the plain install."""
    real = builtins.__import__

    def fake(name, *args, **kwargs):
        if name.split(".")[0] in OPTIONAL:
            raise ImportError(f"No module named {name!r} (blocked by the test)")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake)


def test_torus_run_draws_its_figure_without_extras(no_extras, tmp_path, capsys):
    from ergoprobe.cli import main

    with pytest.raises(ImportError):
        import plotly  # noqa: F401
    assert main(["run", "torus", "--duration", "2", "--out", str(tmp_path / "t"), "--quiet"]) == 0
    assert (tmp_path / "t" / "summary.png").stat().st_size > 20_000
    assert not (tmp_path / "t" / "view3d.html").exists()
    assert "needs plotly, pip install 'ergoprobe[view3d]'" in capsys.readouterr().out


def test_mesh_scene_without_trimesh_fails_before_running(no_extras, tmp_path, capsys):
    import json

    from ergoprobe.cli import main
    from ergoprobe.export import stl_bytes

    phi, g = _ball(16, 0.5, 0.3)
    (tmp_path / "ball.stl").write_bytes(stl_bytes(*isosurface(phi, g, 0.0, outside=1.0)))
    scene = {
        "name": "ball",
        "dim": 3,
        "bounds": [[0, 1]] * 3,
        "start": [0.1, 0.1, 0.1],
        "objects": [{"type": "mesh", "path": "ball.stl", "scale": 0.5, "translate": [0.25, 0.25, 0.25]}],
    }
    (tmp_path / "ball.json").write_text(json.dumps(scene))
    out = tmp_path / "run"
    assert main(["run", str(tmp_path / "ball.json"), "--duration", "30", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "needs trimesh: pip install 'ergoprobe[mesh]'" in err and "\n" not in err
    assert not out.exists()  # said before anything was simulated
