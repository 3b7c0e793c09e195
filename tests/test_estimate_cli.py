"""``ergoprobe estimate LOG``: shapes reconstructed from logs that ergoprobe did not write
(a probe moving along straight rays toward an object and stopping at its surface, recorded
at 100 Hz by :mod:`raylogs`), judged on several logs; bad logs and arguments exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe.cli import main
from ergoprobe.logs import load_log, save_log
from ergoprobe.offline import estimate_log
from raylogs import ray_log_rows, write_ray_log


@pytest.fixture(scope="module")
def square_logs(tmp_path_factory):
    sc = ep.load_scene("square")
    d = tmp_path_factory.mktemp("logs")
    return [
        write_ray_log(d / f"rays-{s}.csv", ray_log_rows(sc.sdf, sc.bounds, 60, speed=0.4, seed=s)) for s in range(3)
    ]


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    """A 20-ray log for the mechanics (not the quality) of the command."""
    sc = ep.load_scene("square")
    return write_ray_log(tmp_path_factory.mktemp("short") / "rays.csv", ray_log_rows(sc.sdf, sc.bounds, 20, speed=1.0))


def test_square_from_60_rays_reaches_iou_09(square_logs, tmp_path, capsys):
    ious = []
    for i, log in enumerate(square_logs):
        out = tmp_path / f"est-{i}"
        assert main(["estimate", str(log), "--scene", "square", "--out", str(out)]) == 0
        m = json.loads((out / "metrics.json").read_text())
        assert (out / "summary.png").stat().st_size > 10_000 and (out / "result.npz").exists()
        ious.append(m["iou"])
    assert np.median(ious) >= 0.9, ious
    assert min(ious) >= 0.85, ious
    assert "IoU" in capsys.readouterr().out


def test_without_a_scene_the_bounds_come_from_the_data(short_log, tmp_path):
    log = load_log(short_log)
    r = estimate_log(log)
    assert "iou" not in r.metrics  # no truth, no truth metrics
    np.testing.assert_allclose(r.config["bounds"], log.bounds(0.05))
    true_area = 0.3 * 0.3
    assert abs(r.metrics["estimated_area"] - true_area) / true_area < 0.25
    # the same box given explicitly gives the same estimate
    b = log.bounds(0.05)
    out = tmp_path / "given"
    box = " ".join(repr(float(v)) for v in b.ravel())
    assert main(["estimate", str(short_log), "--bounds", box, "--out", str(out)]) == 0
    with np.load(out / "result.npz") as z:
        np.testing.assert_array_equal(z["est_mask"], r.arrays["est_mask"])
    # `ergoprobe plot` redraws an estimate folder's figure (there is no scene to draw)
    (out / "summary.png").unlink()
    assert main(["plot", str(out)]) == 0 and (out / "summary.png").stat().st_size > 10_000


def test_npz_and_csv_logs_give_the_same_estimate(short_log, tmp_path):
    log = load_log(short_log)
    save_log(log, tmp_path / "same.npz")
    a = estimate_log(log, scene=ep.load_scene("square"))
    b = estimate_log(load_log(tmp_path / "same.npz"), scene=ep.load_scene("square"))
    np.testing.assert_array_equal(a.arrays["est_P"], b.arrays["est_P"])


def test_a_three_dimensional_log(tmp_path):
    scene = ep.world.scene.scene_from_dict(
        {
            "dim": 3,
            "bounds": [[0, 1]] * 3,
            "start": [0.05, 0.05, 0.05],
            "objects": [{"type": "sphere", "center": [0.5, 0.5, 0.5], "radius": 0.2}],
        },
        source="sphere",
    )
    rows = ray_log_rows(scene.sdf, scene.bounds, 30, speed=1.0, seed=0)
    path = write_ray_log(tmp_path / "sphere.csv", rows)
    out = tmp_path / "est"
    cfg = tmp_path / "slow.toml"
    cfg.write_text("[svm]\ncell_3d = 0.04\n")  # a coarser 3D training grid: the test is about the 3D path
    args = ["estimate", str(path), "--scene", str(_scene_file(tmp_path)), "--out", str(out), "--config", str(cfg)]
    assert main(args) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["volume_iou"] > 0.6  # 30 rays touch a sphere at 30 points only
    assert (out / "summary.png").exists()


def _scene_file(tmp_path):
    p = tmp_path / "sphere.yaml"
    p.write_text(
        "dim: 3\nbounds: [[0, 1], [0, 1], [0, 1]]\nstart: [0.05, 0.05, 0.05]\n"
        "objects:\n  - {type: sphere, center: [0.5, 0.5, 0.5], radius: 0.2}\n"
    )
    return p


@pytest.mark.parametrize(
    "text, args, message",
    [
        ("t,x,y,contact\n0,0.1,0.1,0\n0.01,0.2,abc,0\n", [], "line 3: 'y': not a number"),
        ("t,x,contact\n0,0.1,0\n", [], "'y'"),
        ("t,x,y,contact\n0,0.1,0.1,0\n0,0.2,0.2,1\n", [], "line 3: 't'"),
        ("t,x,y,contact\n0,0.1,0.1,2\n", [], "line 2: 'contact'"),
        ("t,x,y,contact\n0,0.1,0.1,0\n", ["--bounds", "0 1 0"], "'--bounds'"),
        ("t,x,y,contact\n0,0.1,0.1,0\n", ["--bounds", "0 0.05 0 1"], "outside the bounds"),
        ("t,x,y,contact\n0,0.1,0.1,0\n", ["--bounds", "0 1 0 1 0 1"], "'--bounds'"),
        ("t,x,y,contact\n0,0.1,0.1,0\n", ["--scene", "torus"], "3D"),
    ],
)
def test_bad_logs_and_arguments_exit_2_with_one_line(tmp_path, capsys, text, args, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    assert main(["estimate", str(path), "--out", str(tmp_path / "o"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message in err, err
    assert not (tmp_path / "o").exists()
