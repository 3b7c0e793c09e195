"""The benchmark's pieces on tiny inputs (timings are not asserted, only their plumbing)."""

from __future__ import annotations

import numpy as np
import pytest

from ergoprobe.bench import ESAC_CASES, ESTIMATOR_CASES, esac_case, estimator_case, ratios, table


def test_esac_case_times_both_paths():
    for fast in (True, False):
        ms = esac_case(2, 5, fast, reps=3)
        assert np.isfinite(ms) and ms > 0


def test_estimator_case_on_a_small_stream():
    rng = np.random.default_rng(0)
    X = rng.random((600, 2))
    y = (np.max(np.abs(X - 0.5), axis=1) <= 0.15).astype(np.int8)
    f_ms, p_ms, f_iou, p_iou = estimator_case(X, y, updates=3, paper_reps=1)
    assert f_ms > 0 and p_ms > 0
    # 600 uniform samples pin a 0.3 x 0.3 square well for both estimators
    assert f_iou > 0.7 and p_iou > 0.7


def test_ratios_and_table_report_each_target():
    res = {
        "esac_step_ms": dict.fromkeys(ESAC_CASES, 0.05),
        "esac_step_ms_reference": dict.fromkeys(ESAC_CASES, 1.0),
        "estimator_update_ms": dict.fromkeys(ESTIMATOR_CASES, 2.0),
        "estimator_update_ms_paper": dict.fromkeys(ESTIMATOR_CASES, 100.0),
        "iou": {"clean_8000": 0.99, "noisy_8000": 0.9},
        "iou_paper": {"clean_8000": 0.98, "noisy_8000": 0.85},
        "run_wall_s": {
            "square_30s": 2.5,
            "hour_first_min_step_ms": 0.5,
            "hour_last_min_step_ms": 0.55,
            "arm_square_60s": 15.0,
            "point_square_60s": 5.0,
        },
    }
    r = ratios(res)
    assert r["arm_over_point_square_60s"] == 3.0
    assert r["esac_2d_100"] == 20.0 and r["estimator_noisy_8000"] == 50.0
    assert r["hour_last_over_first"] == 0.55 / 0.5
    text = table(res)
    assert "`esac_step_ms[2d_100]` = 0.05 <= 0.1: met" in text
    assert "`run_wall_s[square_30s]` = 2.5 <= 2: NOT met" in text
    assert "| eSAC step (ms) | 3d_1000 | 0.0500 | 1.000 | 20x |" in text
    assert "`run_wall_s[arm_square_60s]` = 15 <= 20: met" in text
    assert "| run wall (s) | square 60 s: arm / point probe | 15.0 | 5.0 | 3.0x |" in text


def _quality():
    """``benchmarks/quality.py`` as a module."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "quality.py"
    spec = importlib.util.spec_from_file_location("quality", path)
    quality = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(quality)
    return quality


def test_quality_benchmark_runs_and_reuses_its_runs(tmp_path, capsys):
    import json

    quality = _quality()
    args = ["--shapes", "circle", "--seeds", "2", "--duration", "2", "--jobs", "1"]
    args += ["--variant", "fine", '{"estimate_level": 0.5}', "--out", str(tmp_path / "runs")]
    assert quality.main([*args, "--json", str(tmp_path / "q.json")]) == 0
    out = json.loads((tmp_path / "q.json").read_text())
    row = out["shapes"]["fine"]["circle"]
    assert len(row["iou"]) == 2 and all(0.0 <= v <= 1.0 for v in row["iou"])
    assert row["iou_median"] == float(np.median(row["iou"]))
    assert row["rules"]["paper"]["iou"] == row["iou"]  # the variant runs at the paper's level
    assert "| fine | circle |" in capsys.readouterr().out
    # the held-out shapes are scenes of their own, never built-ins
    assert set(quality.SETS["held-out"]) == {"star", "bar", "ell", "ellipse", "hexagon", "pair"}
    assert all(quality.scene_of(s).dim == 2 for s in quality.SETS["held-out"])
    assert len(quality.scene_of("pair").objects) == 2
    # a second call finds every run finished and gives the same numbers
    assert quality.main([*args, "--json", str(tmp_path / "q2.json")]) == 0
    assert json.loads((tmp_path / "q2.json").read_text())["shapes"] == out["shapes"]
    # the error maps: one panel per start, colours counting the cells of each case
    from ergoprobe.experiments.runs import load_result
    from ergoprobe.plot.errors import COLOURS, error_image
    from ergoprobe.world.scene import load_scene

    assert quality.main([*args, "--json", str(tmp_path / "q3.json"), "--errors", str(tmp_path / "img")]) == 0
    assert (tmp_path / "img" / "errors_fine_circle.png").stat().st_size > 10_000
    _, rs = quality.specs_for("fine", {"estimate_level": 0.5}, "circle", 2, 2.0, tmp_path / "runs" / "meshes")
    res = load_result(rs[0], tmp_path / "runs")
    img, grid = error_image(res)
    est = res.arrays["est_mask"]
    true = (load_scene("circle").sdf(grid.points) <= 0).reshape(grid.shape)
    assert np.count_nonzero(np.all(img == COLOURS["extra"], axis=2)) == np.count_nonzero(est & ~true)
    assert np.count_nonzero(np.all(img == COLOURS["missed"], axis=2)) == np.count_nonzero(~est & true)


def test_quality_held_out_3d_set_and_its_error_views(tmp_path):
    """The held-out 3D solids lie inside the cube, apart from the start; a 3D run's error view
    counts exactly its extra and missed cells."""
    from ergoprobe.experiments.runs import load_result
    from ergoprobe.grid import Grid
    from ergoprobe.plot.errors import error_voxels

    quality = _quality()
    meshes = tmp_path / "runs" / "meshes"
    for name in quality.HELD_OUT_3D:
        scene = quality.scene_of(name, meshes)
        assert scene.dim == 3 and scene.sdf(scene.start[None])[0] > 0.3
        for obj in scene.objects:
            assert np.all(obj.bbox()[:, 0] > 0.15) and np.all(obj.bbox()[:, 1] < 0.85)
    assert len(quality.scene_of("pair3", meshes).objects) == 2
    assert {p.name for p in meshes.iterdir()} == {f"{s}.stl" for s in ("box3", "capsule", "cylinder", "annulus")}
    args = ["--shapes", "box3", "--variant", "d", "{}", "--seeds", "1", "--duration", "4", "--jobs", "1"]
    args += ["--out", str(tmp_path / "runs"), "--json", str(tmp_path / "q.json"), "--errors", str(tmp_path / "img")]
    assert quality.main(args) == 0
    assert (tmp_path / "img" / "errors_d_box3.png").stat().st_size > 10_000
    _, rs = quality.specs_for("d", {}, "box3", 1, 4.0, meshes)
    res = load_result(rs[0], tmp_path / "runs")
    scene = quality.scene_of("box3", meshes)
    grid = Grid(scene.bounds, tuple(res.config["eval_grid"]))
    est, true = res.arrays["est_mask"].reshape(-1), scene.sdf(grid.points) <= 0
    vox = error_voxels(res)
    assert len(vox["extra"]) == np.count_nonzero(est & ~true) and len(vox["missed"]) == np.count_nonzero(~est & true)
    assert len(vox["true"]) == np.count_nonzero(true) > 0


def test_quick_memory_adds_the_counted_growth_to_the_longest_run(monkeypatch):
    """``--quick``: the longest short run's peak plus its growing bytes per simulated second
    taken to the hour plus the snapshots the hour may hold beyond it; no line through peaks."""
    from ergoprobe import bench

    def case(d, snapshot_every=0.5):
        noisy_peak = {15.0: 110.0, 30.0: 100.0, 60.0: 105.0}[d]  # peaks that a fitted line would follow
        return {"duration_s": d, "peak_rss_mb": noisy_peak, "npz_mb": 4.0 + 0.01 * d, "growing_mb": 0.006 * d,
                "snapshots": 128, "snapshot_mb": 6.4}  # fmt: skip

    monkeypatch.setattr(bench, "memory_case", case)
    m = bench.memory_hour((15.0, 30.0, 60.0))
    more = (bench.MAX_SNAPSHOTS - 128) * 6.4 / 128
    assert m["memory_hour_rss_mb"] == pytest.approx(105.0 + 0.006 * 3540.0 + 2 * more)
    assert m["memory_hour_npz_mb"] == pytest.approx(4.6 + 0.01 * 3540.0 + more)
    assert m["memory_hour_growing_mb"] == pytest.approx(0.006 * 3600.0) and m["memory_method"] == 1.0


def test_growing_bytes_counts_each_buffer_once():
    from ergoprobe.bench import growing_bytes

    x = np.zeros((100, 4))
    train = np.zeros((300, 2))[:150]  # a growing buffer's filled rows
    a = {"x": x, "sample_pos": x[:, :2], "t": np.zeros(100), "train_X": train, "snap_P": np.zeros((100, 9)),
         "est_P": np.zeros((50, 50))}  # fmt: skip
    assert growing_bytes(a, 100) == x.nbytes + 800 + 300 * 2 * 8


def test_a_memory_child_reads_its_own_peak_not_its_parents():
    """``ru_maxrss`` survives fork and exec: a child of a 400 MB bench once read 400 MB."""
    from ergoprobe.bench import memory_case

    parent = np.ones(400 * 2**20 // 8)  # 400 MB, touched
    r = memory_case(0.5, 0.05)
    assert parent[-1] == 1.0
    assert r["rss_after_imports_mb"] <= r["peak_rss_mb"] < 300.0


def test_rescore_keeps_runs_and_its_default_rule_scores_them_as_the_run_did(tmp_path):
    """``benchmarks/rescore.py``: a kept run is not simulated again, the default rule gives the
    run's own IoU and area error, and a rule may set only what does not steer the probe."""
    import importlib.util
    import sys
    from pathlib import Path

    bench_dir = Path(__file__).resolve().parents[1] / "benchmarks"
    sys.path.insert(0, str(bench_dir))
    try:
        spec = importlib.util.spec_from_file_location("rescore", bench_dir / "rescore.py")
        rescore = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(rescore)
    finally:
        sys.path.remove(str(bench_dir))
    quality = _quality()
    (run,) = quality.specs_for("clean", {}, "circle", 1, 2.0, tmp_path / "meshes")[1]
    path = rescore.keep(run, tmp_path)
    stamp = path.stat().st_mtime_ns
    assert rescore.keep(run, tmp_path) == path and path.stat().st_mtime_ns == stamp
    from ergoprobe.sim import simulate

    m = simulate(run.scene, run.config, seed=run.seed).metrics
    assert rescore.score(path, {}) == (m["iou"], m["area_error"])
    rescore.check_rule("ok", {"TANGENT_LEVEL": 0.0, "level_width": 0.05, "mode": "contacts"})
    with pytest.raises(SystemExit, match=r"unknown key\(s\) K;"):
        rescore.check_rule("steers", {"K": 12})
