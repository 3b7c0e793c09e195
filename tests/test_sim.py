"""End-to-end closed-loop runs: determinism, invariants and estimation quality."""

from __future__ import annotations

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe.world.scene import scene_from_dict


@pytest.fixture(scope="module")
def square_run():
    return ep.simulate(ep.load_scene("square"), ep.RunConfig(duration=30.0), seed=0)


def test_default_square_estimates_the_shape(square_run):
    m = square_run.metrics
    assert m["iou"] >= 0.9
    assert m["area_error"] <= 0.05
    assert m["fraction_outside_domain"] == 0.0
    assert m["all_detected"]
    assert m["n_samples"] == 3000


def test_gamma_drops_after_first_contact(square_run):
    a = square_run.arrays
    first = square_run.metrics["first_contact_s"]
    before = a["snap_gamma"][a["snap_t"] <= first]
    late = a["snap_gamma"][a["snap_t"] >= 20.0]
    assert late.max() < 0.5 * before.max()


def test_probe_never_inside_an_object(square_run):
    scene = ep.load_scene("square")
    phi = scene.sdf(square_run.arrays["x"][:, :2])
    assert phi.min() >= -1e-9


def test_same_seed_same_arrays():
    scene = ep.load_scene("circle")
    cfg = ep.RunConfig(duration=3.0, noise=0.05)
    a = ep.simulate(scene, cfg, seed=3).arrays
    b = ep.simulate(scene, cfg, seed=3).arrays
    c = ep.simulate(scene, cfg, seed=4).arrays
    timings = {k for k in a if k.endswith("_ms")}
    assert timings == {"est_ms", "ctrl_ms", "step_ms"}
    for key in a.keys() - timings:  # every array but the wall-clock timings
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert not np.array_equal(a["y"], c["y"])


def test_saved_result_round_trips(tmp_path):
    r = ep.simulate(ep.load_scene("triangle"), ep.RunConfig(duration=2.0), seed=0)
    r.save(tmp_path / "run")
    back = ep.RunResult.load(tmp_path / "run")
    for key, val in r.arrays.items():
        np.testing.assert_array_equal(val, back.arrays[key])
    assert back.metrics["n_samples"] == r.metrics["n_samples"]
    assert back.config["scene"]["name"] == "triangle"
    assert not list((tmp_path / "run").glob(".*tmp"))


def test_polygon_scene_file_estimates(tmp_path):
    # an arbitrary, concave polygon given in a scene file
    data = {
        "name": "ell",
        "dim": 2,
        "bounds": [[0, 1], [0, 1]],
        "start": [0.1, 0.9],
        "objects": [
            {
                "type": "polygon",
                "vertices": [[0.35, 0.3], [0.7, 0.3], [0.7, 0.45], [0.5, 0.45], [0.5, 0.7], [0.35, 0.7]],
            }
        ],
    }
    scene = scene_from_dict(data, "ell.yaml")
    r = ep.simulate(scene, ep.RunConfig(duration=30.0), seed=0)
    assert r.metrics["iou"] >= 0.75
    assert r.metrics["fraction_outside_domain"] == 0.0


def test_metrics_keys(square_run):
    keys = {
        "iou",
        "area_error",
        "gamma",
        "hausdorff",
        "mean_boundary_distance",
        "detection_times",
        "all_detected",
        "n_objects",
        "fraction_outside_domain",
        "n_samples",
        "n_contacts",
        "sim_time_s",
        "wall_time_s",
        "ergodic_metric_final",
        "estimator_update_ms_median",
        "control_step_ms_median",
    }
    assert keys <= set(square_run.metrics)
    assert len(square_run.metrics["detection_times"]) == 1


def test_saved_files_get_the_usual_permissions(tmp_path):
    import os
    import stat

    from ergoprobe.record import atomic_write_json

    atomic_write_json(tmp_path / "m.json", {"a": 1})
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE((tmp_path / "m.json").stat().st_mode) == 0o666 & ~umask


def test_estimate_is_the_level_set_through_the_surface_contacts():
    # the disc: with the paper's level the grid SVM's estimate shrinks (a probe sliding along
    # the surface reads "no contact" a hair outside it); anchored at the contacts it does not
    # (without the tangent-line step, which moves the reported boundary off the level set:
    # tests/test_tangents.py)
    scene = ep.load_scene("circle")
    anchored = ep.simulate(scene, ep.RunConfig(duration=30.0, tangent_width=0.0), seed=0)
    a, m = anchored.arrays, anchored.metrics
    assert m["area_error"] <= 0.025  # the paper's Baxter figure for the disc
    assert m["iou"] >= 0.97
    from ergoprobe.estimate import shape_mask
    from ergoprobe.estimate.base import LEVEL_RANGE

    assert LEVEL_RANGE[0] <= m["estimate_level"] < 0.5
    assert float(a["est_level"]) == m["estimate_level"]
    np.testing.assert_array_equal(a["est_mask"], shape_mask(a["est_P"], m["estimate_level"]))
    # every snapshot's solid is its posterior at its level (the saved posterior is float32:
    # a cell within rounding of the level may fall either side)
    for P, mask, lev in zip(a["snap_P"][-3:], a["snap_mask"][-3:], a["snap_level"][-3:], strict=True):
        assert np.count_nonzero(mask != shape_mask(P.astype(float), lev)) <= 3
    # the surface contacts lie on the surface
    assert len(a["surface_X"]) > 50
    assert np.abs(scene.sdf(a["surface_X"])).max() < 1e-6
    # the paper's level shrinks the estimate: its area error summed over the own start and two
    # random ones is more than twice the anchored one's (one start alone: 1.9 to 8 times)
    from ergoprobe.world.scene import random_start

    errors = np.zeros(2)
    for sc in (scene, random_start(scene, 0), random_start(scene, 1)):
        run = m if sc is scene else ep.simulate(sc, ep.RunConfig(duration=30.0, tangent_width=0.0), seed=0).metrics
        paper = ep.simulate(sc, ep.RunConfig(duration=30.0, estimate_level=0.5), seed=0).metrics
        assert paper["estimate_level"] == 0.5
        errors += [paper["area_error"], run["area_error"]]
    assert errors[0] > 2 * errors[1], errors


def test_level_mode_anchors_only_the_grid_svm():
    from ergoprobe.estimate import FastSVM, GPShape, PaperSVM
    from ergoprobe.sim import level_mode

    cfg = ep.RunConfig()
    assert level_mode(cfg, FastSVM()) == "surface"
    assert level_mode(cfg, PaperSVM()) == 0.5
    assert level_mode(cfg, GPShape()) == 0.5
    assert level_mode(cfg.replace(estimate_level=0.4), FastSVM()) == 0.4
    assert level_mode(cfg.replace(estimate_level="contacts"), GPShape()) == "contacts"
    for bad in ("median", 0.0, 1.0, True):
        with pytest.raises(ep.ConfigError, match="estimate_level"):
            cfg.replace(estimate_level=bad)


def test_blocked_depth_clears_the_position_noise():
    cfg = ep.RunConfig()
    assert cfg.blocked_depth_for(2) == 0.01
    assert cfg.blocked_depth_for(3) == 0.03
    raw = cfg.replace(position_noise=0.02, position_smoothing=0)
    assert raw.blocked_depth_for(2) == pytest.approx(0.03)  # 1.5 times the noise
    from ergoprobe.smoothing import jitter_factor

    smoothed = cfg.replace(position_noise=0.02)  # a smoothed contact's error: 0.6 of the jitter
    assert smoothed.blocked_depth_for(2) == pytest.approx(1.5 * 0.02 * jitter_factor(5, knot=True))
    assert cfg.replace(blocked_depth=0.0, position_noise=0.02).blocked_depth_for(2) == 0.0
    for bad in (-0.01, "deep", True):
        with pytest.raises(ep.ConfigError, match="blocked_depth"):
            cfg.replace(blocked_depth=bad)
    # the blocked-motion samples sit that far inside the square (the rest lie on it or outside)
    scene = ep.load_scene("square")
    r = ep.simulate(scene, cfg.replace(duration=5.0), seed=0)
    phi = scene.sdf(r.arrays["train_X"][r.arrays["train_y"] == 1])
    assert phi.min() == pytest.approx(-0.01, abs=1e-6)
