"""`ergoprobe compare`: random starts, a tiny comparison end to end on one and two processes,
resume, the summary statistics and the command line."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe.cli import main
from ergoprobe.errors import ConfigError
from ergoprobe.experiments.compare import COLUMNS, CompareConfig, run, summarize, trial_starts
from ergoprobe.world.scene import scene_from_dict

SUMMARY_KEYS = {"n_trials", "n_all_detected", "n_all_detected_by_40s", "median_time_all_detected", "median_iou"}


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_trial_starts_are_random_free_and_stable():
    # a disc covering most of the workspace: many draws land inside it and are redrawn
    scene = scene_from_dict(
        {
            "bounds": [[0, 1], [0, 1]],
            "start": [0.02, 0.02],
            "objects": [{"type": "circle", "center": [0.5, 0.5], "radius": 0.45}],
        }
    )
    s5 = trial_starts(scene, seed=4, trials=5)
    s3 = trial_starts(scene, seed=4, trials=3)
    starts = np.array([p for _, p in s5])
    assert np.all(scene.sdf(starts) > 0)
    assert np.all((starts >= 0) & (starts <= 1))
    assert len({tuple(p) for p in starts}) == 5 and len({seed for seed, _ in s5}) == 5
    # asking for more trials keeps the first ones
    for (a, pa), (b, pb) in zip(s3, s5[:3], strict=True):
        assert a == b
        np.testing.assert_array_equal(pa, pb)
    assert not np.array_equal(trial_starts(scene, seed=5, trials=1)[0][1], starts[0])
    # one start sampler: trial i of seed s is run seed 100000 s + i, started where reproduce
    # starts that seed (seed 0: reproduce's sweeps); two comparison seeds share no trial
    from ergoprobe.world.scene import random_start

    assert [seed for seed, _ in s5] == [400_000 + i for i in range(5)]
    np.testing.assert_array_equal(starts[2], random_start(scene, 400_002).start)
    assert trial_starts(scene, seed=0, trials=2)[1][0] == 1
    assert np.all(scene.sdf(starts) > 0.03)  # the default clearance from objects and walls


def test_summary_counts_and_medians():
    def row(c, i, t, iou):
        return {"controller": c, "trial": i, "all_detected": t is not None, "time_all_detected": t, "iou": iou,
                "area_error": 0.1, "coverage": 0.5, "n_detected": 3 if t is not None else 2}  # fmt: skip

    rows = [row("a", 0, 10.0, 0.9), row("a", 1, None, 0.5), row("a", 2, 50.0, 0.7), row("b", 0, None, 0.1)]
    s = summarize(rows, ["a", "b"])
    assert s["a"]["n_trials"] == 3 and s["a"]["n_all_detected"] == 2 and s["a"]["n_all_detected_by_40s"] == 1
    assert s["a"]["median_time_all_detected"] == 50.0  # the miss counts as the latest
    assert s["a"]["median_iou"] == pytest.approx(0.7)
    assert s["a"]["trials_missed_by_40s"] == [1, 2]
    assert s["b"]["median_time_all_detected"] is None and s["b"]["n_all_detected"] == 0


def test_tiny_comparison_end_to_end_and_resume(tmp_path):
    base = {"scene": "multi", "trials": 2, "duration": 1.0, "controllers": ("esac", "geer"), "progress": False}
    out2 = tmp_path / "two"
    res = run(CompareConfig(**base, jobs=2, out=out2))
    assert res.n_run == 4
    rows = _csv(out2 / "trials.csv")
    assert tuple(rows[0].keys()) == COLUMNS
    assert [(r["controller"], r["trial"]) for r in rows] == [("esac", "0"), ("esac", "1"), ("geer", "0"), ("geer", "1")]
    scene = ep.load_scene("multi")
    for i in ("0", "1"):
        same = [r for r in rows if r["trial"] == i]
        assert len({(r["start_x"], r["start_y"], r["seed"]) for r in same}) == 1  # same start for every controller
        p = np.array([[float(same[0]["start_x"]), float(same[0]["start_y"])]])
        assert scene.sdf(p)[0] > 0
    for r in rows:
        assert r["all_detected"] in ("true", "false")
        assert (r["time_all_detected"] == "") == (r["all_detected"] == "false")
        assert 0.0 <= float(r["iou"]) <= 1.0 and 0.0 < float(r["coverage"]) <= 1.0
    summary = json.loads((out2 / "summary.json").read_text())
    assert set(summary) == {"esac", "geer"}
    for name, s in summary.items():
        assert SUMMARY_KEYS <= set(s)
        assert s["n_trials"] == 2
        assert s["n_all_detected"] == sum(r["all_detected"] == "true" for r in rows if r["controller"] == name)
    assert (out2 / "fig_geer_vs_esac.png").stat().st_size > 10_000

    # one process gives the same trials, bit for bit in the table
    out1 = tmp_path / "one"
    assert run(CompareConfig(**base, jobs=1, out=out1), figure=False).n_run == 4
    assert (out1 / "trials.csv").read_text() == (out2 / "trials.csv").read_text()

    # resume: nothing new runs, nothing is rewritten; more trials run only the new ones
    marker = out2 / "trials" / "esac" / "trial-000.json"
    mtime = marker.stat().st_mtime_ns
    again = run(CompareConfig(**base, jobs=2, out=out2), figure=False)
    assert again.n_run == 0 and marker.stat().st_mtime_ns == mtime
    assert (out2 / "trials.csv").read_text() == (out1 / "trials.csv").read_text()
    more = run(CompareConfig(**{**base, "trials": 3, "controllers": ("geer",)}, jobs=1, out=out2), figure=False)
    assert more.n_run == 1 and len(more.rows) == 3

    # a different comparison in the same directory is refused, not mixed in
    with pytest.raises(ConfigError, match="different comparison"):
        run(CompareConfig(**{**base, "duration": 1.5}, jobs=1, out=out2), figure=False)


def test_compare_command_line(tmp_path, capsys):
    out = tmp_path / "c"
    args = ["compare", "--trials", "1", "--duration", "0.5", "--controllers", "lawnmower,random", "--jobs", "1"]
    assert main([*args, "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "| lawnmower | 1 |" in text and "2 trials run, 0 already done" in text
    assert {"trials.csv", "summary.json", "fig_geer_vs_esac.png", "compare.json"} <= {p.name for p in out.iterdir()}
    assert main([*args, "--out", str(out), "--quiet"]) == 0
    assert "0 trials run, 2 already done" in capsys.readouterr().out
    assert main(["compare", "--controllers", "esac,pid", "--out", str(out)]) == 2
    assert "'--controllers': unknown controller 'pid'" in capsys.readouterr().err
