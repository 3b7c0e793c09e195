"""`ergoprobe reproduce`: the experiments' numbers (EID closed forms, contact-free stretches,
claims), seeded random starts, resumable runs, and the command end to end on tiny runs."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe.cli import main
from ergoprobe.config import config_from_dict
from ergoprobe.experiments import EXPERIMENTS, get
from ergoprobe.experiments.analysis import contact_free_intervals, gamma_change_split
from ergoprobe.experiments.claims import Claim, evaluate, spread
from ergoprobe.experiments.config import ExperimentConfig
from ergoprobe.experiments.fig1b_eid import (
    contact_probability,
    corner_edge_ratio,
    eid_box,
    fisher_information,
)
from ergoprobe.experiments.fig_geer_vs_esac import compare_config, drop_stale_trials
from ergoprobe.experiments.fig_gp_svm import gp_svm_config, identity, reusable_summary
from ergoprobe.experiments.runs import RunSpec, execute, is_finished
from ergoprobe.record import RunResult
from ergoprobe.world.scene import random_start
from ergoprobe.world.shapes import Box


# -- expected information density ---------------------------------------------------------------
@pytest.fixture(scope="module")
def square():
    return Box(np.array([0.5, 0.5]), np.array([0.3, 0.3]))


def test_fisher_information_matches_closed_form(square):
    # I_j = (dP/dtheta_j)^2 / (P(1-P)) with P = sigmoid(-phi/s) is P(1-P)/s^2 (dphi/dtheta_j)^2
    s = 0.02
    rng = np.random.default_rng(0)
    X = rng.uniform(0.0, 1.0, (4000, 2))
    phi = square.sdf(X)
    X = X[np.abs(phi) < 0.08]
    P, Q = contact_probability(square, X, s)
    info = fisher_information(square, X, s)
    base = P * Q / s**2
    outside = square.sdf(X) > 1e-3
    # translation: |grad phi| = 1 outside the box
    np.testing.assert_allclose((info[0] + info[1])[outside], base[outside], rtol=1e-4)
    # size: every edge moves outwards by one unit per unit of the half side, so dphi/da = -1 off the corners
    local = np.abs(X - square.center)
    on_edge = outside & (np.minimum(local[:, 0], local[:, 1]) < 0.15 - 1e-3)
    np.testing.assert_allclose(info[3][on_edge], base[on_edge], rtol=1e-4)
    # rotation: zero on the normal through an edge midpoint
    mids = np.array([[0.5, 0.7], [0.7, 0.5], [0.5, 0.3], [0.3, 0.5]])
    np.testing.assert_allclose(fisher_information(square, mids, s)[2], 0.0, atol=1e-6 * base.max())


def test_eid_is_symmetric_and_peaks_at_the_corners(square):
    g = ep.Grid.regular([[0, 1], [0, 1]], 100)
    eid = eid_box(square, g, 0.02)
    assert eid.sum() * g.cell_volume == pytest.approx(1.0)
    np.testing.assert_allclose(eid, eid.T, atol=1e-6 * eid.max())
    np.testing.assert_allclose(eid, eid[::-1], atol=1e-6 * eid.max())
    assert corner_edge_ratio(eid, square, g) > 1.2
    # the ratio of a field that is twice as high outside the corners is 2
    X = g.points
    q = np.abs(X - square.center) - 0.15
    field = np.where((q[:, 0] > 0) & (q[:, 1] > 0), 2.0, 1.0).reshape(g.shape)
    assert corner_edge_ratio(field, square, g) == pytest.approx(2.0)


# -- claims, stretches, starts -------------------------------------------------------------------
def test_claim_holds_is_computed_from_the_value():
    assert Claim("c", "p", "o", 0.05, "<", 0.1, "t").holds
    assert not Claim("c", "p", "o", 0.1, "<", 0.1, "t").holds
    assert Claim("c", "p", "o", 0.1, "<=", 0.1, "t").holds
    assert not Claim("c", "p", "o", float("nan"), ">=", 0.0, "t").holds
    with pytest.raises(ValueError, match="op"):
        Claim("c", "p", "o", 1.0, "==", 1.0, "t")
    assert spread([3.0, 1.0, 2.0, None]) == {"median": 2.0, "min": 1.0, "max": 3.0, "n": 3}


def _report_header(mode: str = "full") -> dict:
    return {
        "version": "0",
        "command": "ergoprobe reproduce",
        "mode": mode,
        "run_duration": 30.0,
        "n_seeds": 10,
        "jobs": 2,
        "wall_s": 1.0,
    }


def test_report_says_why_each_failing_claim_fails(tmp_path):
    from ergoprobe.experiments.report import write_report

    fails = Claim("c fails", "p", "o", 2.0, "<", 1.0, "t", why="test: measures the wrong window")
    holds = Claim("c holds", "p", "o", 0.5, "<", 1.0, "t", why="loop differs: never printed")
    assert fails.to_dict()["why"] == "test: measures the wrong window"
    res = {"name": "x", "title": "X", "command": "ergoprobe reproduce", "claims": [fails.to_dict(), holds.to_dict()]}
    report = write_report(tmp_path, [res], _report_header()).read_text()
    assert "1 of 2 claims hold." in report
    section = report.split("### Why the failing claims fail")[1].split("## Figures")[0]
    assert "**c fails** (`x`): test: measures the wrong window" in section
    assert "c holds" not in section and "never printed" not in report


def test_report_renders_results_saved_before_claims_had_a_reason(tmp_path):
    from ergoprobe.experiments.report import write_report

    old = Claim("old claim", "p", "o", 2.0, "<", 1.0, "t").to_dict()
    del old["why"]  # a results/<name>.json of an earlier version
    res = {"name": "old", "title": "Old", "command": "ergoprobe reproduce", "claims": [old]}
    report = write_report(tmp_path, [res], _report_header()).read_text()
    assert "| old claim | p | o | 2 | t | **no** |" in report
    assert "**old claim** (`old`): not diagnosed" in report
    # nothing fails: no section
    ok = {
        "name": "ok",
        "title": "Ok",
        "command": "ergoprobe reproduce",
        "claims": [Claim("fine", "p", "o", 0.0, "<", 1.0, "t").to_dict()],
    }
    assert "Why the failing" not in write_report(tmp_path, [ok], _report_header()).read_text()


def test_reproduce_reports_a_changed_run_configuration(tmp_path):
    from ergoprobe.estimate.target import TargetConfig
    from ergoprobe.experiments import config_changes
    from ergoprobe.experiments.report import write_report

    base = ep.RunConfig(estimate_level=0.5, target=TargetConfig(band=None, uniform=0.0, novelty=None))
    assert config_changes(base) == [
        "estimate_level = 0.5",
        "target.band = None",
        "target.novelty = None",
        "target.uniform = 0.0",
    ]
    assert config_changes(ep.RunConfig()) == []
    assert ExperimentConfig(base=base).mode == "custom" and ExperimentConfig().mode == "full"
    header = _report_header("custom") | {"config_changes": config_changes(base)}
    report = write_report(tmp_path, [], header).read_text()
    assert "differs from the defaults: estimate_level = 0.5, target.band = None" in report
    assert "the run configuration differ" in report


def _synthetic_run(contact_steps: list[int], gamma: list[float], first: float) -> RunResult:
    dt, n = 0.01, 600
    contact = np.zeros(n, dtype=bool)
    contact[contact_steps] = True
    snap_t = np.arange(0.0, 6.0, 0.5)
    arrays = {"t": np.arange(n) * dt, "contact": contact, "snap_t": snap_t, "snap_gamma": np.array(gamma)}
    return RunResult(arrays, {"run": {"dt": dt}}, {"first_contact_s": first})


def test_contact_free_stretches_and_gamma_split():
    # contacts at 1.2 s and 3.3 s; snapshots every 0.5 s
    g = [0.09, 0.09, 0.09, 0.06, 0.05, 0.04, 0.04, 0.05, 0.03, 0.02, 0.02, 0.02]
    res = _synthetic_run([120, 330], g, first=1.2)
    free = contact_free_intervals(res, min_length=1.0)
    assert [(iv.t0, iv.t1) for iv in free] == [(1.5, 3.0), (3.5, 5.5)]
    assert free[0].change == pytest.approx(0.04 - 0.06)
    assert free[1].change == pytest.approx(0.02 - 0.05)
    split = gamma_change_split(res)
    # contact intervals: 1.0-1.5 (first contact) and 3.0-3.5; everything after 1.5 s otherwise free
    assert split["contact"] == pytest.approx((0.06 - 0.09) + (0.05 - 0.04))
    assert split["free"] == pytest.approx((0.04 - 0.06) + (0.02 - 0.05))
    assert split["contact_time"] == pytest.approx(1.0)
    assert split["free_time"] == pytest.approx(3.5)


def test_gamma_split_until_counts_only_the_intervals_that_end_by_then():
    g = [0.09, 0.09, 0.09, 0.06, 0.05, 0.04, 0.04, 0.05, 0.03, 0.02, 0.02, 0.02]
    res = _synthetic_run([120, 330], g, first=1.2)
    split = gamma_change_split(res, until=3.0)
    # 1.0-1.5 has the first contact; 1.5-3.0 is free
    assert split["contact"] == pytest.approx(0.06 - 0.09)
    assert split["free"] == pytest.approx(0.04 - 0.06)
    assert split["free_time"] == pytest.approx(1.5) and split["contact_time"] == pytest.approx(0.5)


def _sine_like_run(contact_steps: list[int], gamma: list[float]) -> RunResult:
    """A 7 s run with snapshots every 0.5 s, first contact at the first of ``contact_steps``."""
    dt, n = 0.01, 700
    contact = np.zeros(n, dtype=bool)
    contact[contact_steps] = True
    arrays = {"t": np.arange(n) * dt, "contact": contact, "snap_t": np.arange(0.0, 7.0, 0.5)}
    arrays["snap_gamma"] = np.array(gamma)
    return RunResult(arrays, {"run": {"dt": dt}}, {"first_contact_s": contact_steps[0] * dt, "iou": 0.5})


def test_sine_claim_is_judged_on_the_paper_window_when_it_is_contact_free():
    from ergoprobe.experiments import sine

    # first stretch 1.5-3.0 s gets worse, the paper's window 4.5-6 s (free from 3.5 s) improves
    g = [0.3, 0.3, 0.3, 0.29, 0.29, 0.295, 0.30, 0.30, 0.29, 0.28, 0.27, 0.26, 0.25, 0.25]
    res = _sine_like_run([120, 330], g)
    free = contact_free_intervals(res, sine.MIN_FREE)
    worst = max(free, key=lambda iv: iv.change)
    claim = sine._claim(sine._numbers(res, free), free[0], worst, len(free))
    assert free[0].change > 0
    assert claim.value == pytest.approx(0.25 - 0.28) and claim.holds
    assert "4.5-6 s contact-free" in claim.ours
    # a contact inside the window: the first stretch decides
    res = _sine_like_run([120, 330, 520], g)
    free = contact_free_intervals(res, sine.MIN_FREE)
    claim = sine._claim(sine._numbers(res, free), free[0], free[0], len(free))
    assert "has contacts" in claim.ours and claim.value == pytest.approx(free[0].change) and not claim.holds


def test_polygon_corner_ratio_is_the_box_ratio_on_a_box():
    from ergoprobe.experiments.fig1b_eid import polygon_corner_edge_ratio

    box = Box(np.array([0.5, 0.5]), np.array([0.3, 0.2]), 20.0)
    g = ep.Grid.regular([[0, 1], [0, 1]], 100)
    c = box.corners()[[0, 1, 3, 2]]  # in order round the box
    for field in (eid_box(box, g, 0.02), np.random.default_rng(1).random(g.shape)):
        assert polygon_corner_edge_ratio(field, c, g) == pytest.approx(corner_edge_ratio(field, box, g), rel=1e-12)
    # twice as high where the nearest point of a triangle is a vertex: ratio 2
    tri = ep.load_scene("triangle").objects[0]
    from ergoprobe.world.shapes import Polygon

    assert isinstance(tri, Polygon)
    # the corner zone: outside, where the nearest boundary point is a vertex
    dv = np.linalg.norm(g.points[:, None, :] - tri.vertices[None], axis=2).min(axis=1)
    field = np.where(np.isclose(dv, tri.sdf(g.points), atol=1e-12), 2.0, 1.0).reshape(g.shape)
    assert polygon_corner_edge_ratio(field, tri.vertices, g) == pytest.approx(2.0)


def test_random_starts_are_free_seeded_and_distinct():
    scene = ep.load_scene("multi")
    starts = [random_start(scene, s, margin=0.03).start for s in range(30)]
    for p in starts:
        assert np.all(p >= 0.03) and np.all(p <= 0.97)
        assert scene.sdf(p[None])[0] > 0.03
    np.testing.assert_array_equal(random_start(scene, 7).start, starts[7])
    assert len({tuple(p) for p in starts}) == 30


def test_run_spec_identity_round_trips_and_detects_changes(tmp_path):
    cfg = ep.RunConfig(duration=0.3, noise=0.03, position_noise=0.02)
    spec = RunSpec("circle-noisy", random_start(ep.load_scene("circle"), 1), cfg, 1)
    assert config_from_dict(spec.identity()["run"]) == cfg
    assert execute([spec, spec], tmp_path, jobs=1, verbose=False) == {"reused": 0, "simulated": 1}
    assert is_finished(spec, tmp_path)
    assert execute([spec], tmp_path, jobs=1, verbose=False) == {"reused": 1, "simulated": 0}
    other = RunSpec(spec.name, spec.scene, cfg.replace(noise=0.04), 1)
    assert not is_finished(other, tmp_path)


def test_parallel_runs_equal_serial_runs(tmp_path):
    specs = [
        RunSpec("circle-rs", random_start(ep.load_scene("circle"), s), ep.RunConfig(duration=0.5), s) for s in (0, 1)
    ]
    assert execute(specs, tmp_path / "par", jobs=2, verbose=False) == {"reused": 0, "simulated": 2}
    execute(specs[:1], tmp_path / "ser", jobs=1, verbose=False)
    a = RunResult.load(tmp_path / "par" / specs[0].key)
    b = RunResult.load(tmp_path / "ser" / specs[0].key)
    np.testing.assert_array_equal(a.arrays["x"], b.arrays["x"])


# -- the command --------------------------------------------------------------------------------
EXPECTED = (
    "fig1_square.png",
    "fig1b_eid.png",
    "fig_shapes.png",
    "fig_sine.png",
    "fig_multi.png",
    "fig_geer_vs_esac.png",
    "fig_gp_svm.png",
    "fig_baxter.png",
)


def test_reproduce_quick_end_to_end(tmp_path, capsys):
    """``ergoprobe reproduce --quick``, exactly as documented (about a minute on 2 cores)."""
    out = tmp_path / "rep"
    args = ["reproduce", "--quick", "--jobs", "2", "--out", str(out), "--quiet"]
    assert main(args) == 0
    assert "claims hold" in capsys.readouterr().out
    for name in (*EXPECTED, "table_area_error.md", "table_geer_vs_esac.md", "report.md"):
        assert (out / name).stat().st_size > 0, name
    report = (out / "report.md").read_text()
    for name in EXPECTED:
        assert f"]({name})" in report
    assert "| claim | paper | ours | value | test | holds? |" in report
    assert f"ergoprobe {ep.__version__}" in report and "reproduce --quick --jobs 2" in report
    assert "mode: quick" in report
    # every claim's verdict is its test applied to its value
    n = 0
    for name in EXPERIMENTS:
        res = json.loads((out / "results" / f"{name}.json").read_text())
        for c in res["claims"]:
            assert c["holds"] == evaluate(
                c["value"] if c["value"] is not None else float("nan"), c["op"], c["threshold"]
            )
            n += 1
    assert f"of {n} claims hold" in report
    # the table's median is the median of the saved runs
    table = json.loads((out / "results" / "area_table.json").read_text())["numbers"]
    ae = [json.loads((out / "runs" / f"circle-rs-{i}" / "metrics.json").read_text())["area_error"] for i in range(3)]
    assert not (out / "runs" / "circle-rs-3").exists()  # --quick: 3 seeds
    assert table["circle"]["clean"]["area_error"]["median"] == pytest.approx(float(np.median(ae)))
    robot = json.loads((out / "runs" / "circle-robot-0" / "spec.json").read_text())["run"]["sensing"]
    assert robot["preset"] == "robot" and set(table["circle"]) == {"clean", "noisy", "robot"}
    assert f"{100 * float(np.median(ae)):.1f} %" in (out / "table_area_error.md").read_text()
    # the comparison's table is its trials': three trials per controller, 10 s
    cmp_ = json.loads((out / "results" / "geer_vs_esac.json").read_text())["numbers"]
    trials = list(csv.DictReader((out / cmp_["dir"] / "trials.csv").open()))
    assert sorted(r["controller"] for r in trials) == ["esac"] * 3 + ["geer"] * 3 and cmp_["duration_s"] == 10.0
    for ctrl in ("esac", "geer"):
        rows = [r for r in trials if r["controller"] == ctrl]
        s = cmp_["summary"][ctrl]
        ious = [float(r["iou"]) for r in rows]
        assert s["n_trials"] == 3 and s["median_iou"] == pytest.approx(float(np.median(ious)))
        assert cmp_["max_n_detected"][ctrl] == max(int(r["n_detected"]) for r in rows)
    assert "| esac | 3 |" in (out / "table_geer_vs_esac.md").read_text()
    gp = json.loads((out / "results" / "gp_svm.json").read_text())["numbers"]
    saved = json.loads((out / "gp_svm.json").read_text())["metrics"]
    assert gp["metrics"] == saved and set(saved) == {"circle", "triangle", "clover"}
    assert gp["median_iou"]["gp"] == pytest.approx(float(np.median([m["gp"]["iou"] for m in saved.values()])))
    # the arm's numbers are its runs': one 10 s run per shape with --quick
    arm = json.loads((out / "results" / "baxter.json").read_text())["numbers"]
    m = json.loads((out / "runs" / "square-arm-0" / "metrics.json").read_text())
    assert arm["seeds"] == 1 and arm["shapes"]["square"]["area_error"]["median"] == pytest.approx(m["area_error"])
    assert not (out / "runs" / "square-arm-1").exists()
    assert m["contact_detection"]["false_positive_rate"] <= 0.01
    # rerunning reuses every finished run, trial and GP/SVM run
    cfg = ExperimentConfig(out=out, quick=True, jobs=1, verbose=False)
    specs = [s for n_ in EXPERIMENTS if hasattr(get(n_), "plan") for s in get(n_).plan(cfg)]
    stats = execute(specs, cfg.runs_dir, 1, verbose=False)
    assert stats["simulated"] == 0 and stats["reused"] == len({s.key for s in specs})
    again = get("geer_vs_esac").run(cfg)["numbers"]
    assert again["trials_simulated"] == 0 and again["summary"] == cmp_["summary"]
    gc = gp_svm_config(cfg)
    assert reusable_summary(gc, identity(gc)) is not None
    longer = gp_svm_config(ExperimentConfig(out=out, duration=2.0, seeds=1))
    assert reusable_summary(longer, identity(longer)) is None
    # trials of another run configuration are a stale cache: dropped, to be simulated again
    other = ExperimentConfig(out=out, quick=True, base=ep.RunConfig(noise=0.01))
    assert drop_stale_trials(compare_config(other)) == 6
    assert not list((out / cmp_["dir"] / "trials").glob("*/trial-*.json"))


def test_reproduce_maps_its_settings_onto_the_comparison_and_gp_svm():
    full, quick = compare_config(ExperimentConfig()), compare_config(ExperimentConfig(quick=True))
    assert (full.trials, full.duration, full.scene, full.controllers) == (20, 80.0, "multi", ("esac", "geer"))
    assert (quick.trials, quick.duration) == (3, 10.0)
    custom = compare_config(ExperimentConfig(out="o", quick=True, duration=2.5, seeds=4, jobs=2))
    assert (custom.trials, custom.duration, custom.jobs) == (4, 2.5, 2)
    assert custom.out.as_posix() == "o/runs/compare-multi-2.5s"
    assert gp_svm_config(ExperimentConfig()).duration == 30.0
    assert gp_svm_config(ExperimentConfig(quick=True)).duration == 10.0
    assert gp_svm_config(ExperimentConfig(duration=4.0)).duration == 4.0


def test_reproduce_rejects_unknown_experiments(capsys):
    assert main(["reproduce", "nope", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "unknown experiment 'nope'" in err and "fig1" in err


def test_reproduce_lists_experiments(capsys):
    assert main(["reproduce", "--list"]) == 0
    text = capsys.readouterr().out
    for name in EXPERIMENTS:
        assert name in text


def test_report_notes_state_the_default_target_and_actuator_limit():
    from ergoprobe.config import RunConfig
    from ergoprobe.experiments.report import GENERAL_NOTES

    c = RunConfig()
    loop = GENERAL_NOTES[1]
    assert f"{100 * c.target.uniform:g} % uniform" in loop
    assert f"1 + rho / {c.target.novelty:g}" in loop
    assert f"|u| <= {c.esac.u_max:g} " in loop
