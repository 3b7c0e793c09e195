"""3D views of the paper's torus run: the PNG report figure, the self-contained HTML file,
and (where a Chromium is installed) that the HTML renders the scene in a headless browser
without network access."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe.grid import Grid


def test_isosurface_of_a_ball_has_its_area():
    from ergoprobe.plot.view3d import isosurface

    g = Grid.regular([[0, 1]] * 3, 48)
    phi = np.linalg.norm(g.points - 0.5, axis=1).reshape(g.shape) - 0.3
    v, f = isosurface(phi, g, 0.0, outside=1.0)
    np.testing.assert_allclose(np.linalg.norm(v - 0.5, axis=1), 0.3, atol=2e-3)
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    assert abs(area - 4 * np.pi * 0.09) < 0.02 * 4 * np.pi * 0.09
    assert isosurface(phi, g, -1.0, outside=1.0) is None


def test_drawn_surface_is_the_boundary_of_the_estimate(torus_run):
    from ergoprobe.plot.view3d import estimate_surface, surface_field

    res, _ = torus_run
    a = res.arrays
    field, g = surface_field(res)
    np.testing.assert_array_equal(field > 0.5, a["est_mask"])  # the 0.5 isosurface bounds est_mask
    P, L = np.asarray(a["est_P"], dtype=float), float(a["est_level"])
    keep = a["est_mask"] == (P >= L)  # where the mask is the level set, the field orders as P does
    assert np.all(np.diff(field[keep][np.argsort(P[keep], kind="stable")]) >= -1e-12)
    v, _ = estimate_surface(res)
    # the vertices lie on the estimate's boundary: within a cell of both a solid and a free cell
    from scipy.ndimage import binary_dilation, binary_erosion

    m = a["est_mask"]
    cube = np.ones((3, 3, 3), dtype=bool)  # a cell's 26 neighbours: a tetrahedron's edge may run diagonally
    boundary = binary_dilation(m, cube) & ~binary_erosion(m, cube)
    assert boundary.reshape(-1)[g.cell_index(v)].all()


def test_png_report_figure(torus_run, tmp_path):
    from ergoprobe.plot.view3d import plot_view3d

    res, _ = torus_run
    path = tmp_path / "fig.png"
    fig = plot_view3d(res, path)
    assert path.stat().st_size > 20_000
    assert sum(ax.name == "3d" for ax in fig.axes) == 2
    with pytest.raises(ValueError, match="3D"):
        plot_view3d(ep.simulate(ep.load_scene("circle"), ep.RunConfig(duration=0.2)))


def test_plot_without_plotly_writes_the_png_and_says_so(torus_run, tmp_path, monkeypatch, capsys):
    import shutil

    import ergoprobe.plot.view3d as view3d
    from ergoprobe.cli import main

    run_dir = tmp_path / "run"
    shutil.copytree(torus_run[1], run_dir)
    monkeypatch.setattr(view3d, "has_plotly", lambda: False)
    assert main(["plot", str(run_dir)]) == 0
    assert "needs plotly, pip install 'ergoprobe[view3d]'" in capsys.readouterr().out
    assert (run_dir / "summary.png").stat().st_size > 20_000
    assert not (run_dir / "view3d.html").exists()


def _html(torus_run, tmp_path):
    pytest.importorskip("plotly", reason="the HTML view needs plotly (pip install 'ergoprobe[view3d]')")
    from ergoprobe.plot.view3d import write_html

    res, _ = torus_run
    return write_html(res, tmp_path / "view.html")


def test_html_is_self_contained(torus_run, tmp_path):
    path = _html(torus_run, tmp_path)
    text = path.read_text()
    assert text.startswith("<html>") or text.lstrip().lower().startswith(("<html", "<!doctype"))
    # no script, stylesheet or font is fetched from anywhere: plotly.js is embedded
    assert not re.search(r"<script[^>]*\bsrc\s*=", text, flags=re.I)
    assert not re.search(r"<link[^>]*\bhref\s*=\s*[\"']?(https?:)?//", text, flags=re.I)
    assert len(text) > 1_000_000 and "Plotly.newPlot" in text
    for name in ("true surface", "trajectory", "start"):
        assert f'"name":"{name}"' in text, name


def _browser() -> str | None:
    for name in ("chromium-headless-shell", "chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _offline_prefix() -> list[str]:
    """``unshare -n`` (no network at all) where this user may create a network namespace."""
    unshare = shutil.which("unshare")
    if unshare and subprocess.run([unshare, "-n", "true"], capture_output=True).returncode == 0:
        return [unshare, "-n"]
    return []


@pytest.mark.skipif(_browser() is None, reason="no Chromium installed (apt-get install chromium-headless-shell)")
def test_html_renders_offline_in_headless_chromium(torus_run, tmp_path):
    path = _html(torus_run, tmp_path)
    browser = _browser()
    args = [*_offline_prefix(), browser]
    if not browser.endswith("headless-shell"):
        args.append("--headless")
    args += [
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader",
        "--proxy-server=127.0.0.1:9",  # belt and braces: any request that escapes fails
        "--virtual-time-budget=20000",
        "--dump-dom",
        path.resolve().as_uri(),
    ]
    dom = subprocess.run(args, capture_output=True, text=True, timeout=180).stdout
    # plotly ran: the plot div was built, with the WebGL scene and the legend of the traces
    assert "js-plotly-plot" in dom
    assert "gl-container" in dom
    for name in ("true surface", "trajectory"):
        assert f">{name}<" in dom, name
