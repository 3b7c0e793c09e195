"""The Baxter arm world: kinematics against the DH table, the momentum observer against an
applied wrench, contact detection (no false alarms in free motion, bounded latency against
a wall), the World contract, and a short closed loop judged on several starts."""

from __future__ import annotations

import numpy as np
import pytest

from ergoprobe.config import RunConfig, config_from_dict
from ergoprobe.errors import ConfigError
from ergoprobe.world.scene import Scene, load_scene
from ergoprobe.world.shapes import Box, Circle, Polygon
from ergoprobe.worlds.arm.config import ArmConfig
from ergoprobe.worlds.arm.evaluate import detection_metrics, events
from ergoprobe.worlds.arm.kinematics import DH, JOINT_RANGE, TORQUE_LIMIT, forward_kinematics
from ergoprobe.worlds.arm.mjcf import TableMap, triangulate
from ergoprobe.worlds.arm.observer import ContactDetector, MomentumObserver, contact_force

mujoco = pytest.importorskip("mujoco")

from ergoprobe.worlds.arm.world import Arm  # noqa: E402


def _far_scene() -> Scene:
    """A scene whose only object sits in a corner the probe is kept away from."""
    return Scene(np.array([[0.0, 1.0], [0.0, 1.0]]), (Circle(np.array([0.05, 0.95]), 0.02),), np.array([0.5, 0.5]))


def _wall_scene() -> Scene:
    return Scene(
        np.array([[0.0, 1.0], [0.0, 1.0]]), (Box(np.array([0.8, 0.5]), np.array([0.2, 0.9])),), np.array([0.4, 0.5])
    )


@pytest.fixture(scope="module")
def arm() -> Arm:
    return Arm(load_scene("square"), RunConfig(world="arm"))


# -- pure parts: kinematics, geometry, detection scoring ---------------------------------------


def test_forward_kinematics_matches_the_dh_table_and_the_mujoco_model(arm: Arm) -> None:
    rng = np.random.default_rng(0)
    d = mujoco.MjData(arm.model)
    L = arm.cfg.probe_length
    for _ in range(20):
        q = rng.uniform(JOINT_RANGE[:, 0], JOINT_RANGE[:, 1])
        d.qpos[:] = q
        mujoco.mj_kinematics(arm.model, d)
        T = forward_kinematics(q)
        # DH by hand for one joint: Rz(q + offset) Tz(d) Tx(a) Rx(alpha)
        d0, a0, _, off0 = DH[0]
        np.testing.assert_allclose(T[1][:3, 3], [a0 * np.cos(q[0] + off0), a0 * np.sin(q[0] + off0), d0], atol=1e-12)
        np.testing.assert_allclose(d.site("flange").xpos, T[-1][:3, 3], atol=1e-9)
        np.testing.assert_allclose(d.site("flange").xmat.reshape(3, 3), T[-1][:3, :3], atol=1e-9)
        np.testing.assert_allclose(d.site("tip").xpos, T[-1][:3, 3] + L * T[-1][:3, 2], atol=1e-9)


def test_baxter_reach_at_zero_angles() -> None:
    # stretched out along x: 0.069 + 0.069 + 0.010 + 0.3644 + 0.3743 + 0.2295 forward (the
    # +pi/2 on S1 turns the chain), 0.2703 up
    T = forward_kinematics(np.zeros(7))
    np.testing.assert_allclose(T[-1][:3, 3], [0.069 + 0.3644 + 0.3743 + 0.2295, 0.0, 0.2703 - 0.069 - 0.010], atol=1e-9)


def test_triangulation_covers_the_polygon_exactly() -> None:
    clover = load_scene("clover").objects[0]
    v = clover.vertices
    tris = triangulate(v)
    assert len(tris) == len(v) - 2

    def tri_area(a: int, b: int, c: int) -> float:
        (x1, y1), (x2, y2) = v[b] - v[a], v[c] - v[a]
        return 0.5 * abs(x1 * y2 - x2 * y1)

    area = sum(tri_area(*t) for t in tris)
    assert area == pytest.approx(clover.area(), rel=1e-9)


def test_table_map_round_trip_and_centre() -> None:
    sc = load_scene("square")
    tm = TableMap.of(sc, ArmConfig())
    np.testing.assert_allclose(tm.to_table([0.5, 0.5]), ArmConfig().center)
    p = np.random.default_rng(1).uniform(0, 1, (10, 2))
    np.testing.assert_allclose(tm.to_scene(tm.to_table(p)), p)
    assert tm.scale == pytest.approx(0.4)


def test_detection_metrics_count_events_and_false_alarms() -> None:
    true = np.zeros(100, bool)
    true[10:15] = True
    true[50:52] = True
    det = np.zeros(100, bool)
    det[12:16] = True  # event 1 found 2 ticks late, held one tick past its end (within grace)
    det[80] = True  # a false alarm
    m = detection_metrics(true, det, dt=0.01, grace=3)
    assert events(true) == [(10, 15), (50, 52)]
    assert m["recall"] == 0.5 and m["false_positives"] == 1
    assert m["false_positive_rate"] == pytest.approx(1 / 93)
    assert m["latency_ms_median"] == pytest.approx(20.0)


def test_contact_force_inverts_the_jacobian_transpose() -> None:
    rng = np.random.default_rng(2)
    J = rng.normal(size=(3, 7))
    F = rng.normal(size=3)
    np.testing.assert_allclose(contact_force(J, J.T @ F), F, atol=1e-10)


def test_observer_follows_a_step_with_its_time_constant() -> None:
    # a unit mass at rest pushed by a constant external torque: r -> tau_ext (1 - exp(-K_O t))
    K, h = 50.0, 1e-4
    obs = MomentumObserver(K, h)
    M = np.eye(1)
    obs.reset(M, np.zeros(1))
    v = 0.0
    for _ in range(int(0.02 / h)):
        v += 2.0 * h  # tau_ext = 2, tau = c = 0
        r = obs.update(M, np.array([v]), np.zeros(1), np.zeros(1))
    assert r[0] == pytest.approx(2.0 * (1 - np.exp(-K * 0.02)), rel=0.01)


def test_detector_hysteresis_and_baseline() -> None:
    det = ContactDetector(on=2.0, off=1.0, baseline_tau=0.1, dt=0.01)
    for _ in range(200):
        det.update(0.5, 0.0)  # a slow offset becomes the baseline
    assert not det.active and det.baseline[0] == pytest.approx(0.5, abs=1e-6)
    assert det.update(2.6, 0.0)  # 2.1 above the baseline
    assert det.update(1.8, 0.0)  # 1.3 above: still held
    assert not det.update(1.4, 0.0)  # 0.9 above: released


def test_arm_config_rejects_bad_values() -> None:
    with pytest.raises(ConfigError, match=r"arm\.force_off"):
        ArmConfig(force_on=1.0, force_off=2.0)
    with pytest.raises(ConfigError, match=r"arm\.control_rate"):
        ArmConfig(control_rate=300.0)
    with pytest.raises(ConfigError, match=r"arm\.model_rate"):
        ArmConfig(model_rate=300.0)
    with pytest.raises(ConfigError, match=r"arm\.center"):
        config_from_dict({"arm": {"center": [0.5]}})
    with pytest.raises(ConfigError, match=r"arm\.workspace"):
        config_from_dict({"arm": {"workspace": -1}})


# -- the simulated arm ---------------------------------------------------------------------


def test_a_3d_scene_is_a_one_line_error() -> None:
    with pytest.raises(ConfigError, match="2D scenes"):
        Arm(load_scene("torus"), RunConfig(world="arm"))


def test_missing_mujoco_is_a_one_line_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import builtins

    real = builtins.__import__

    def fake(name: str, *args: object, **kw: object) -> object:
        if name == "mujoco":
            raise ImportError(name)
        return real(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(ConfigError, match=r"pip install 'ergoprobe\[arm\]'"):
        Arm(load_scene("circle"), RunConfig(world="arm"))


def test_prisms_stand_where_the_scene_says(arm: Arm) -> None:
    # points on both sides of the square's edges: inside the box geom exactly where the
    # scene says, and the prism spans the tip's height
    m = arm.model
    geom = m.geom("obj0_0").id
    centre, half = m.geom_pos[geom], m.geom_size[geom]
    for x, y in ((0.33, 0.5), (0.37, 0.5), (0.5, 0.67), (0.5, 0.63), (0.66, 0.4)):
        p = arm.map.to_table([x, y])
        inside = bool(np.all(np.abs(p - centre[:2]) <= half[:2]))
        assert inside == (load_scene("square").sdf(np.array([[x, y]]))[0] < 0)
    assert (
        centre[2] - half[2]
        < arm.cfg.tip_z - arm.cfg.tip_radius
        < arm.cfg.tip_z + arm.cfg.tip_radius
        < centre[2] + half[2]
    )


def test_arm_keeps_the_world_contract() -> None:
    from ergoprobe.testing import check_world

    check_world(Arm(load_scene("circle"), RunConfig(world="arm")), steps=60, scale=3.0)


def test_observer_recovers_an_applied_wrench() -> None:
    arm = Arm(_far_scene(), RunConfig(world="arm", arm=ArmConfig(noise=False)))
    arm.reset(0)
    body = arm.model.body("probe").id
    F = np.array([3.0, -2.0, 0.0])
    for k in range(60):  # hold still; push the tip with a known force from 0.1 s on
        if k == 10:
            arm.data.xfrc_applied[body, :3] = F
            # the force acts at the body's centre of mass: move it to the tip as a wrench
            lever = arm.data.site("tip").xpos - arm.data.xipos[body]
            arm.data.xfrc_applied[body, 3:] = np.cross(lever, F)
        arm.step(np.zeros(2))
    st = arm.robot.evaluate(arm.data.qpos.copy(), arm.data.qvel.copy())
    est = contact_force(st.J[:3], arm.observer.r)
    np.testing.assert_allclose(est[:2], F[:2], atol=0.05 * np.linalg.norm(F))


def test_no_false_contacts_in_free_motion_with_noise() -> None:
    arm = Arm(_far_scene(), RunConfig(world="arm"))
    for seed in (0, 1):
        r = arm.reset(seed)
        readings = []
        for k in range(3000):  # 30 s along a Lissajous figure over the free table, up to ~0.5 units/s
            t = k * arm.dt
            goal = 0.5 + 0.3 * np.array([np.sin(2 * np.pi * t / 3.1), np.sin(2 * np.pi * t / 2.3 + seed)])
            r = arm.step(np.clip(20.0 * (goal - r.x[:2]) - 6.0 * r.x[2:], -6.0, 6.0))
            readings.append(r)
        assert not any(r.info["contact"] for r in readings)
        assert sum(int(r.labels[0]) for r in readings) == 0
        assert arm.evaluation()["contact_detection"]["false_positive_rate"] == 0.0


def test_a_push_against_a_wall_is_felt_within_a_bounded_latency() -> None:
    arm = Arm(_wall_scene(), RunConfig(world="arm"))
    for seed in (0, 1, 2):
        r = arm.reset(seed)
        true_at = felt_at = None
        for k in range(150):
            r = arm.step(np.array([2.0, 0.0]) if k < 40 else np.zeros(2))
            if true_at is None and r.info["contact"]:
                true_at = k
            if felt_at is None and r.labels[0] == 1:
                felt_at = k
                assert r.blocked[0] and r.normal is not None
                assert r.normal[0] @ [-1.0, 0.0] > 0.85  # the wall's outward normal, within 30 degrees
                break
        assert true_at is not None and felt_at is not None
        assert (felt_at - true_at) * arm.dt <= 0.03


def test_same_seed_same_run_and_the_estimate_on_several_starts() -> None:
    from ergoprobe import simulate

    cfg = RunConfig(world="arm", duration=12.0)
    circle = load_scene("circle")
    a = simulate(circle, cfg, seed=0)
    b = simulate(circle, cfg, seed=0)
    np.testing.assert_array_equal(a.arrays["x"], b.arrays["x"])
    ious = [a.metrics["iou"]] + [simulate(circle, cfg, seed=s).metrics["iou"] for s in (1, 2)]
    assert np.median(ious) > 0.85 and min(ious) > 0.7, ious
    assert a.metrics["contact_detection"]["recall"] >= 0.9
    assert a.metrics["real_time_factor"] > 0


def test_non_convex_polygons_are_built_from_triangles() -> None:
    sc = Scene(
        np.array([[0.0, 1.0], [0.0, 1.0]]),
        (Polygon(np.array([[0.3, 0.3], [0.7, 0.3], [0.7, 0.7], [0.5, 0.5], [0.3, 0.7]])),),
        np.array([0.1, 0.1]),
    )
    arm = Arm(sc, RunConfig(world="arm"))
    names = [arm.model.geom(i).name for i in range(arm.model.ngeom)]
    assert sum(n.startswith("obj0_") for n in names) == 3


def test_cli_runs_the_arm_and_rejects_a_3d_scene(tmp_path, capsys) -> None:
    from ergoprobe.cli import main

    assert main(["run", "torus", "--world", "arm", "--quiet", "--out", str(tmp_path / "t")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "2D scenes" in err[0]
    assert main(["run", "circle", "--world", "arm", "--duration", "1", "--quiet", "--out", str(tmp_path / "c")]) == 0
    out = capsys.readouterr().out
    assert "arm: contact recall" in out and "real time x" in out
    import json

    m = json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert set(m["contact_detection"]) >= {"recall", "false_positive_rate", "latency_ms_median"}
    assert m["ee_position_error_mm_median"] > 0


def test_task_torque_is_operational_space_control(arm: Arm) -> None:
    from ergoprobe.worlds.arm.control import task_torque

    arm.reset(0)
    st = arm.robot.evaluate(arm.data.qpos.copy(), arm.data.qvel.copy())
    M, J = st.M.copy(), st.J.copy()
    rng = np.random.default_rng(3)
    a, F, qdd0 = rng.normal(size=6), rng.normal(size=3), 0.1 * rng.normal(size=7)
    Minv = np.linalg.inv(M)
    Lam = np.linalg.inv(J @ Minv @ J.T)
    Jbar = Minv @ J.T @ Lam
    ref = J.T @ (Lam @ a + np.r_[F, 0, 0, 0]) + (np.eye(7) - J.T @ Jbar.T) @ M @ qdd0 + st.c
    got = task_torque(M, st.c, J, st.MinvJt, a, F, qdd0, damping=0.0)
    np.testing.assert_allclose(got, np.clip(ref, -TORQUE_LIMIT, TORQUE_LIMIT), rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(task_torque(M, st.c, J, None, a, F, qdd0, 0.0), got, rtol=1e-8, atol=1e-8)
    # the null-space torque moves no task coordinate: J M^-1 (I - J^T Jbar^T) = 0
    np.testing.assert_allclose(J @ Minv @ (np.eye(7) - J.T @ Jbar.T), 0.0, atol=1e-9)


def _moving_state(arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    """A measured joint state away from the rest posture, moving."""
    rng = np.random.default_rng(5)
    return arm.q_nominal + 0.05 * rng.normal(size=7), 0.3 * rng.normal(size=7)


def test_task_model_is_task_torque_at_its_state(arm: Arm) -> None:
    from ergoprobe.worlds.arm.control import orientation_error, task_torque

    q, qd = _moving_state(arm)
    tm = arm._task_model(q, qd)
    st = arm.robot.evaluate(q, qd)
    rng = np.random.default_rng(6)
    a, F, tau = rng.normal(size=6), rng.normal(size=3), rng.normal(size=7)
    g = arm.gains
    qdd_null = g.kp_null * (arm.q_nominal - q) - g.kd_null * qd
    ref = task_torque(st.M, st.c, st.J, st.MinvJt, a, F, qdd_null, g.damping)
    Bz = tm.B @ np.r_[np.zeros(7), qd, 1.0, tau]
    unclipped = tm.T @ np.r_[a, F] + Bz[19:26]
    np.testing.assert_allclose(np.clip(unclipped, -TORQUE_LIMIT, TORQUE_LIMIT), ref, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(Bz[:7], st.M @ qd, atol=1e-12)  # momentum
    np.testing.assert_allclose(Bz[7:10], st.p, atol=1e-12)  # tip position
    np.testing.assert_allclose(Bz[10:13], orientation_error(st.R, arm.R_d), atol=1e-12)
    np.testing.assert_allclose(Bz[13:19], st.J @ qd, atol=1e-12)  # tip twist
    np.testing.assert_allclose(Bz[26:], tau - st.c, atol=1e-12)  # the observer's net torque
    np.testing.assert_allclose(tm.G @ (st.J[:3].T @ F), F, atol=1e-10)  # pinv(J^T)


def test_task_model_pose_is_first_order_in_the_joint_change(arm: Arm) -> None:
    from ergoprobe.worlds.arm.control import orientation_error

    q, qd = _moving_state(arm)
    tm = arm._task_model(q, qd)
    step = np.random.default_rng(7).normal(size=7)
    errs = []
    for eps in (1e-3, 5e-4):
        dq = eps * step
        p, R, _ = arm.robot.pose(q + dq)
        Bz = tm.B @ np.r_[dq, np.zeros(7), 1.0, np.zeros(7)]
        errs.append((np.linalg.norm(Bz[7:10] - p), np.linalg.norm(Bz[10:13] - orientation_error(R, arm.R_d))))
    for fine, coarse in zip(errs[1], errs[0], strict=True):  # halving dq quarters the error: second order
        assert 3.0 < coarse / fine < 5.0


def test_the_model_loop_rate_changes_little(arm: Arm) -> None:
    # the servo between model updates against the model evaluated at every update
    paths = []
    for rate in (100.0, 500.0):
        w = Arm(_far_scene(), RunConfig(world="arm", arm=ArmConfig(model_rate=rate)))
        r = w.reset(0)
        xs = []
        for k in range(300):  # a fast circle over the free table (0.9 units/s), tracked by feedback
            goal = 0.5 + 0.25 * np.array([np.cos(3.6 * k * w.dt), np.sin(3.6 * k * w.dt)])
            r = w.step(np.clip(30.0 * (goal - r.x[:2]) - 8.0 * r.x[2:], -8.0, 8.0))
            xs.append(r.info["x"][:2])
        paths.append(np.array(xs))
        assert w.evaluation()["contact_detection"]["false_positives"] == 0
    assert np.abs(paths[0] - paths[1]).max() * arm.map.scale < 5e-4  # metres


def test_observer_momentum_form_is_the_observer(arm: Arm) -> None:
    rng = np.random.default_rng(8)
    a, b = MomentumObserver(60.0, 0.002), MomentumObserver(60.0, 0.002)
    M0 = np.eye(3) + 0.1 * np.ones((3, 3))
    a.reset(M0, np.ones(3))
    b.reset(M0, np.ones(3))
    M_prev = M0
    for _ in range(20):
        M = M0 + 0.01 * rng.normal(size=(3, 3))
        M = M + M.T
        qd, c, tau = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        ra = a.update(M, qd, c, tau)
        rb = b.update_momentum((M @ qd).tolist(), (M_prev @ qd).tolist(), (tau - c).tolist())
        M_prev = M
        np.testing.assert_allclose(ra, rb, rtol=1e-12, atol=1e-12)


def test_erode_shrinks_discs_by_the_radius() -> None:
    from ergoprobe.explorer import erode
    from ergoprobe.grid import Grid

    g = Grid.regular(np.array([[0.0, 1.0], [0.0, 1.0]]), 200)
    rng = np.random.default_rng(0)
    for R, r in ((0.15, 0.0125), (0.2, 0.03), (0.1, 0.0125), (0.25, 0.02)):
        c = 0.5 + rng.uniform(-0.01, 0.01, 2)
        d = np.linalg.norm(g.points - c, axis=1).reshape(g.shape)
        assert erode(d < R, g, r).sum() / (d < R - r).sum() == pytest.approx(1.0, abs=0.04)
    assert not erode(np.zeros(g.shape, bool), g, 0.1).any()


def test_without_opengl_the_figure_says_why(arm: Arm, tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    from ergoprobe.worlds.arm.render import render_states

    def no_gl(*args: object, **kw: object) -> None:
        raise RuntimeError("gladLoadGL error")

    monkeypatch.setattr(arm.mj, "Renderer", no_gl)
    why = render_states(arm, np.zeros((1, 7)))
    assert isinstance(why, str) and "no offscreen OpenGL" in why and "gladLoadGL" in why


def test_the_point_probes_sensing_keys_are_refused() -> None:
    for key in ("noise", "p_drop", "position_noise"):
        with pytest.raises(ConfigError, match=key):
            Arm(load_scene("circle"), RunConfig(world="arm", **{key: 0.01}))
    with pytest.raises(ConfigError, match="sensing"):
        Arm(load_scene("circle"), config_from_dict({"world": "arm", "sensing": "robot"}))


def test_the_live_view_follows_an_arm_run() -> None:
    from ergoprobe import simulate
    from ergoprobe.plot.live import LiveHook, LiveView

    scene, cfg = load_scene("square"), RunConfig(world="arm", duration=1.5)
    view = LiveView(scene)  # off screen (Agg)
    hook = LiveHook(view, cfg.steps, frame_s=0.0, share=0.0)

    def every_25th_and_the_last(k, ex, rec):
        return hook(k, ex, rec) if k % 25 == 0 or k == cfg.steps - 1 else None

    res = simulate(scene, cfg, seed=0, on_tick=every_25th_and_the_last)
    assert hook.frames >= 5
    assert len(view.hits.get_offsets()) == np.count_nonzero(res.arrays["y"] == 1) > 0
    np.testing.assert_array_equal(res.arrays["x"], simulate(scene, cfg, seed=0).arrays["x"])


def test_reproduce_needs_mujoco_only_for_baxter(monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    import ergoprobe.worlds.arm.world as arm_world
    from ergoprobe import experiments

    def missing() -> None:
        raise ConfigError("the arm world needs MuJoCo: pip install 'ergoprobe[arm]'", key="world")

    monkeypatch.setattr(arm_world, "import_mujoco", missing)
    mods = {n: experiments.get(n) for n in ("fig1", "baxter")}
    assert list(experiments.available(mods, named=False)) == ["fig1"]
    assert "baxter: skipped, the arm world needs MuJoCo" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="needs MuJoCo"):
        experiments.available(mods, named=True)
