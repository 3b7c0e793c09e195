"""Teams of probes and tactile arrays: a team of one (and an array of one taxel at 0) is the
point probe bit for bit; the joint eSAC adjoint against finite differences of the joint cost
(Taylor slope); bodies never overlap nor enter objects; the World contract; a short closed
loop judged on several seeds; configuration errors naming their key."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ergoprobe.basis import FourierBasis
from ergoprobe.cli import main
from ergoprobe.config import config_from_dict
from ergoprobe.control.esac import ESAC, ESACConfig
from ergoprobe.control.team import TeamESAC
from ergoprobe.ergodic import ErgodicMemory
from ergoprobe.errors import ConfigError
from ergoprobe.grid import Grid
from ergoprobe.sim import simulate
from ergoprobe.testing import check_world
from ergoprobe.world.scene import load_scene
from ergoprobe.worlds.point import PointProbe
from ergoprobe.worlds.team import ARRAYS, TeamDynamics, TeamWorld

NOISY = {"noise": 0.05, "position_noise": 0.003, "p_drop": 0.02}
EPS = np.array([4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4])


def _slope(eps: np.ndarray, rem: np.ndarray) -> float:
    return float(np.polyfit(np.log(eps), np.log(rem), 1)[0])


@pytest.mark.parametrize("world", [{"world": "team"}, {"world": "array", "array": {"offsets": [[0.0, 0.0]]}}])
def test_team_of_one_is_the_point_probe_bit_for_bit(world):
    scene = load_scene("clover")
    a = simulate(scene, config_from_dict({"duration": 1.5, **NOISY}), seed=3)
    b = simulate(scene, config_from_dict({"duration": 1.5, **NOISY, **world}), seed=3)
    assert set(a.arrays) == set(b.arrays)
    for key in a.arrays:
        if not key.endswith("_ms"):  # wall times
            assert np.array_equal(a.arrays[key], b.arrays[key]), key
    assert b.metrics["per_probe"][0]["detection_times"] == a.metrics["detection_times"]


@pytest.mark.parametrize("scene_name", ["clover", "torus"])
def test_team_of_one_world_and_controller_match_point_probe(scene_name):
    """The same readings under the same controls, and the same eSAC action, in 2D and 3D."""
    scene = load_scene(scene_name)
    cfg = config_from_dict(NOISY)
    point, team = PointProbe(scene, cfg), TeamWorld(scene, cfg.replace(world="team"))
    rng = np.random.default_rng(0)
    ra, rb = point.reset(5), team.reset(5)
    for _ in range(150):
        for f in ("x", "points", "labels", "blocked"):
            assert np.array_equal(getattr(ra, f), getattr(rb, f)), f
        assert (ra.normal is None) == (rb.normal is None) and (
            ra.normal is None or np.array_equal(ra.normal, rb.normal)
        )
        u = rng.uniform(-6, 6, scene.dim)
        ra, rb = point.step(u), team.step(u)
    basis = FourierBasis(scene.bounds, 6)
    mem = ErgodicMemory(basis)
    mem.add(rng.uniform(scene.bounds[:, 0], scene.bounds[:, 1], (50, scene.dim)), 0.01)
    phi_k = rng.normal(size=basis.shape) * 0.1
    one = ESAC(point.dynamics, basis, dt=0.01)
    joint = TeamESAC(team.dynamics, basis, dt=0.01)
    for _ in range(5):
        x = np.concatenate([rng.uniform(scene.bounds[:, 0], scene.bounds[:, 1]), rng.normal(size=scene.dim)])
        assert np.array_equal(one._step_fast(x, mem, phi_k)[0], joint.act(_obs(x, mem, phi_k, basis)))


def _obs(x, mem, phi_k, basis):
    from ergoprobe.control.base import Observation

    grid = Grid.regular(basis.bounds, 4)
    return Observation(0.0, x, mem, phi_k, grid, np.ones(grid.shape))


@pytest.mark.parametrize(
    ("dim", "bodies", "offsets"),
    [
        (2, 3, np.zeros((1, 2))),
        (2, 2, np.array(ARRAYS[2]["line5"])),
        (3, 2, np.array(ARRAYS[3]["cross7"])),
    ],
)
def test_joint_adjoint_is_the_gradient_of_the_joint_cost(dim, bodies, offsets):
    rng = np.random.default_rng(dim + bodies)
    bounds = np.array([[0.0, 1.0]] * dim)
    basis = FourierBasis(bounds, 6)
    mem = ErgodicMemory(basis)
    mem.add(rng.uniform(0.2, 0.8, (100, dim)), 0.01)
    phi_k = rng.normal(size=basis.shape) * 0.1
    dyn = TeamDynamics(dim, bodies, offsets, radius=0.02)
    ctrl = TeamESAC(
        dyn, basis, ESACConfig(), dt=0.01, spacing=dyn.spacing, separation_weight=500.0, separation_margin=0.05
    )
    # bodies close together (separation active), the first one near a wall (barrier active)
    p = np.array([0.03] * dim) + 0.04 * np.arange(bodies)[:, None] * np.eye(dim)[0]
    x0 = np.concatenate([np.concatenate([pb, rng.normal(size=dim)]) for pb in p])
    assert ctrl.separation(ctrl.predict_positions(x0))[0] > 0
    rho = ctrl.rho0(x0, mem, phi_k)[0].ravel()

    def J(x):
        return ctrl.cost(x, mem, phi_k)

    d = rng.normal(size=x0.shape)
    d /= np.linalg.norm(d)
    J0 = J(x0)
    rem = np.array([abs(J(x0 + e * d) - J0 - e * rho @ d) for e in EPS])
    assert 1.8 < _slope(EPS, rem) < 2.3, rem
    wrong = rho.copy()
    wrong[dim : 2 * dim] *= 0.5  # one body's velocity block off: first order again
    bad = np.array([abs(J(x0 + e * d) - J0 - e * wrong @ d) for e in EPS])
    assert _slope(EPS, bad) < 1.2


@pytest.mark.parametrize(
    ("scene_name", "array", "seed"), [("multi", None, 0), ("multi", "ring8", 1), ("torus", "cross7", 2)]
)
def test_bodies_never_overlap_nor_enter_objects(scene_name, array, seed):
    """Random strong controls drive the bodies into each other, the walls and the objects."""
    scene = load_scene(scene_name)
    cfg = config_from_dict({"world": "team", "probes": {"count": 4}, "array": {"offsets": array}})
    world = TeamWorld(scene, cfg)
    rng = np.random.default_rng(seed)
    world.reset(seed)
    dyn, touched_other = world.dynamics, 0
    for k in range(400):
        # half the time every body heads for the others' centre
        x = world._x
        p = dyn.positions(x)
        u = rng.uniform(-6, 6, (4, scene.dim)) if k % 2 else 30.0 * (p.mean(axis=0) - p)
        world.step(u.ravel())
        p = dyn.positions(world._x)
        gaps = np.linalg.norm(p[:, None] - p[None], axis=2)[np.triu_indices(4, 1)]
        assert gaps.min() >= dyn.spacing * (1 - 1e-6), (k, gaps.min(), dyn.spacing)
        touched_other += int(gaps.min() < 1.05 * dyn.spacing)
        assert scene.sdf(dyn.sensing_points(world._x)).min() >= -1e-9, k
    assert touched_other > 0  # the property was exercised


@pytest.mark.parametrize("array", [None, "ring8"])
def test_team_world_keeps_the_world_contract(array):
    scene = load_scene("multi")
    cfg = config_from_dict({**NOISY, "world": "team", "probes": {"count": 3}, "array": {"offsets": array}})
    world = TeamWorld(scene, cfg)
    check_world(world, steps=100, scale=6.0)
    r = world.reset(0)
    k = 3 * (1 if array is None else 8)
    assert r.k == k and r.points.shape == (k, 2) and world.n_u == 6


@pytest.mark.parametrize(("spread", "gap", "reach"), [("uniform", 0.15, 1.5), ("near", 0.07, 0.15 * 2**0.5)])
def test_spread_starts_are_free_apart_and_seeded(spread, gap, reach):
    scene = load_scene("multi")
    world = TeamWorld(scene, config_from_dict({"world": "team", "probes": {"count": 5, "spread": spread}}))
    s0, s1 = world.starts(0), world.starts(1)
    assert np.array_equal(s0, world.starts(0)) and not np.array_equal(s0, s1)
    assert np.array_equal(s0[0], scene.start)
    assert scene.sdf(s0).min() > 0
    gaps = np.linalg.norm(s0[:, None] - s0[None], axis=2)[np.triu_indices(5, 1)]
    assert gaps.min() >= gap  # SPREAD_GAP, or the separation distance 0.02 + 0.05
    assert np.linalg.norm(s0 - s0[0], axis=1).max() <= reach


def test_short_team_run_beats_a_quality_floor_on_several_seeds(tmp_path):
    """Three probes on the clover for 8 s: the shared estimate is good on every seed, and
    each probe contributes (the per-probe metrics)."""
    scene = load_scene("clover")
    ious = []
    for seed in range(3):
        res = simulate(scene, config_from_dict({"duration": 8.0, "world": "team", "probes": {"count": 3}}), seed=seed)
        m = res.metrics
        ious.append(m["iou"])
        assert len(m["per_probe"]) == 3 and m["team"]["sensing_points"] == 3
        assert res.arrays["points_all"].shape == (800, 3, 2)
        assert m["all_detected"]
    assert np.median(ious) >= 0.80 and min(ious) >= 0.70, ious


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"probes": {"count": 0}}, "probes.count"),
        ({"probes": {"count": 2, "starts": [[0.1, 0.1]]}}, "probes.starts"),
        ({"probes": {"spread": "far"}}, "probes.spread"),
        ({"array": {"offsets": "ring9"}}, "array.offsets"),
        ({"array": {"offsets": [[0.0, 0.0, 0.0, 0.0]]}}, "array.offsets"),
    ],
)
def test_bad_team_settings_name_their_key(table, key):
    with pytest.raises(ConfigError) as err:
        config_from_dict({"world": "team", **table})
    assert err.value.key == key


@pytest.mark.parametrize("table", [{"probes": {"count": 3}}, {"array": {"offsets": "line5"}}])
def test_a_team_table_without_the_team_world_is_an_error_not_one_probe(table, tmp_path, capsys):
    """A ``probes`` or ``array`` table read by no chosen component would run one point probe
    without a word: it names the table and the world that reads it."""
    with pytest.raises(ConfigError) as err:
        config_from_dict(table)
    assert err.value.key == next(iter(table)) and "'team'" in err.value.message and "'point'" in err.value.message
    for world in ("team", "array"):
        assert config_from_dict({"world": world, **table}).world == world
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"duration": 1, **table}))
    assert main(["run", "square", "--config", str(path), "--out", str(tmp_path / "r")]) == 2
    assert f"'{next(iter(table))}'" in capsys.readouterr().err


def test_cli_probes_and_array(tmp_path, capsys):
    out = tmp_path / "r"
    assert (
        main(["run", "multi", "--duration", "1", "--probes", "2", "--array", "line5", "--out", str(out), "--quiet"])
        == 0
    )
    m = json.loads((out / "metrics.json").read_text())
    assert m["team"] == {"bodies": 2, "taxels_per_body": 5, "sensing_points": 10}
    assert m["n_samples"] == 100 * 10
    assert main(["run", "torus", "--array", "line5", "--duration", "1", "--out", str(tmp_path / "b")]) == 2
    assert "array.offsets" in capsys.readouterr().err


def test_batched_team_step_agrees_with_one_body_at_a_time():
    """The vectorised prediction, separation and action of several bodies against the
    single-body formulas applied body by body (to 1e-12)."""
    rng = np.random.default_rng(7)
    bounds = np.array([[0.0, 1.0], [0.0, 1.0]])
    basis = FourierBasis(bounds, 8)
    mem = ErgodicMemory(basis)
    mem.add(rng.uniform(0.1, 0.9, (200, 2)), 0.01)
    phi_k = rng.normal(size=basis.shape) * 0.1
    dyn = TeamDynamics(2, 4, np.zeros((1, 2)), radius=0.02)
    ctrl = TeamESAC(dyn, basis, dt=0.01, spacing=dyn.spacing, separation_weight=500.0, separation_margin=0.05)
    x = np.concatenate([np.r_[rng.uniform(0.1, 0.3, 2), rng.normal(size=2)] for _ in range(4)])
    xb = x.reshape(4, 4)
    s = ctrl.single
    loop = np.stack([(s._Px_pos @ xb[b]).reshape(s.N, 2) for b in range(4)])
    np.testing.assert_allclose(ctrl.predict_positions(x), loop, rtol=0, atol=1e-12)
    val, _ = ctrl.separation(loop)
    pairs = [(b, c) for b in range(4) for c in range(b + 1, 4)]
    ref = sum(500.0 * np.sum(np.maximum(ctrl.D - np.linalg.norm(loop[b] - loop[c], axis=1), 0) ** 2) for b, c in pairs)
    assert val > 0 and np.isclose(val, ref, rtol=1e-12)
    rho = ctrl.rho0(x, mem, phi_k)[0]
    u = ctrl.act(_obs(x, mem, phi_k, basis)).reshape(4, 2)
    for b in range(4):
        np.testing.assert_allclose(u[b], s._act_on(xb[b], rho[b]), rtol=1e-12, atol=1e-12)
        assert np.linalg.norm(u[b]) <= s.config.u_max * (1 + 1e-12)


def test_bench_reports_the_team_step_against_one_probe():
    from ergoprobe.bench import esac_team_case, ratios, table

    res = {"esac_step_ms": {"2d_100": 0.1, "2d_100_x4": 0.3}, "esac_step_ms_reference": {"2d_100": 1.0}}
    res["ratios"] = ratios(res)
    assert np.isclose(res["ratios"]["esac_2d_100_x4_over_2d_100"], 3.0) and "esac_2d_100_x4" not in res["ratios"]
    text = table(res)
    assert "| eSAC step (ms) | 2d_100_x4 | 0.3000 |" in text
    assert "`ratios[esac_2d_100_x4_over_2d_100]` = 3 <= 4.5: met" in text
    assert esac_team_case(2, 5, 2, reps=3) > 0


def test_decentralized_team_of_one_is_centralized_and_others_plans_are_unknown():
    """``share_every``: one body gives the centralized run bit for bit; with three bodies a
    body's action no longer depends on another body's plan (its velocity), only on what was
    shared, while the centralized step does."""
    scene = load_scene("clover")
    a = simulate(scene, config_from_dict({"duration": 1.0, "world": "team"}), seed=2)
    b = simulate(scene, config_from_dict({"duration": 1.0, "world": "team", "probes": {"share_every": 0.5}}), seed=2)
    assert np.array_equal(a.arrays["x"], b.arrays["x"]) and np.array_equal(a.arrays["u"], b.arrays["u"])
    rng = np.random.default_rng(3)
    bounds = np.array([[0.0, 1.0], [0.0, 1.0]])
    basis = FourierBasis(bounds, 8)
    phi_k = rng.normal(size=basis.shape) * 0.1
    dyn = TeamDynamics(2, 3, np.zeros((1, 2)), radius=0.01)
    x = np.concatenate([np.r_[p, rng.normal(size=2)] for p in ([0.2, 0.2], [0.8, 0.2], [0.5, 0.8])])
    y = x.copy()
    y[6:8] += 1.0  # body 1's velocity: its plan
    for share, differs in ((0.0, True), (10.0, False)):
        ctrl = TeamESAC(dyn, basis, dt=0.01, spacing=dyn.spacing, separation_weight=500.0, share_every=share)
        mem = ErgodicMemory(basis)
        mem.add(rng.uniform(0.1, 0.9, (30, 2)), 0.01)
        ctrl.reset()
        u_x = ctrl.act(_obs(x, mem, phi_k, basis)).reshape(3, 2)
        ctrl.reset()
        u_y = ctrl.act(_obs(y, mem, phi_k, basis)).reshape(3, 2)
        assert (not np.allclose(u_x[0], u_y[0], rtol=1e-9, atol=0)) is differs, share


def test_time_to_goal_is_the_first_snapshot_at_or_above_it():
    from ergoprobe.experiments.team import time_to

    t = np.array([0.0, 0.5, 1.0, 1.5])
    assert time_to(t, np.array([0.1, 0.89, 0.9, 0.95]), 0.9) == 1.0
    assert time_to(t, np.array([0.1, 0.2, 0.3, 0.4]), 0.9) == float("inf")


def test_reproduce_team_quick(tmp_path):
    """``ergoprobe reproduce team --quick``: its figure, and numbers that are its runs'."""
    from ergoprobe.experiments.team import QUICK_GOAL, time_to
    from ergoprobe.record import RunResult

    out = tmp_path / "rep"
    assert main(["reproduce", "team", "--quick", "--jobs", "1", "--out", str(out), "--quiet"]) == 0
    assert (out / "fig_team.png").stat().st_size > 0
    res = json.loads((out / "results" / "team.json").read_text())
    rows = res["numbers"]["variants"]
    assert set(rows) == {"clover-team-x1", "clover-team-x2", "clover-team-x2-decentral"}
    a = RunResult.load(out / "runs" / "clover-team-x2-0").arrays
    assert rows["clover-team-x2"]["times"] == [time_to(a["snap_t"], a["snap_iou"], QUICK_GOAL)]
    assert rows["clover-team-x2"]["sensing_points"] == 2 and len(res["claims"]) == 1
