"""The World / Explorer / Recorder boundary: the conformance checks pass for the built-in
worlds and controllers and fail for broken ones; the algorithm never needs the truth; the
registries add a component in one place; the loop without normals still estimates well."""

from __future__ import annotations

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe.config import config_from_dict
from ergoprobe.errors import ConfigError
from ergoprobe.registry import CONTROLLERS, ESTIMATORS, WORLDS
from ergoprobe.testing import check_controller, check_world
from ergoprobe.worlds import PointProbe, Reading


def test_public_names_and_the_replay_world_pass_check_world(tmp_path):
    from ergoprobe import Explorer, Reading, World  # noqa: F401
    from ergoprobe.logs import load_log
    from raylogs import ray_log_rows, write_ray_log

    assert isinstance(PointProbe(ep.load_scene("square"), ep.RunConfig()), World)
    sc = ep.load_scene("square")
    log = load_log(write_ray_log(tmp_path / "r.csv", ray_log_rows(sc.sdf, sc.bounds, 5, speed=1.0)))
    world = ep.ReplayWorld(log)
    assert isinstance(world, World)
    check_world(world)


@pytest.mark.parametrize(
    "scene, cfg",
    [
        ("square", ep.RunConfig()),
        ("multi", ep.RunConfig(noise=0.05, position_noise=0.01, p_drop=0.1)),
        ("torus", ep.RunConfig(point=ep.worlds.PointConfig(normals=False))),
    ],
)
def test_point_probe_passes_check_world(scene, cfg):
    check_world(PointProbe(ep.load_scene(scene), cfg))


@pytest.mark.parametrize("name", ["esac", "geer", "smc", "lawnmower", "random"])
def test_every_controller_passes_check_controller(name):
    comp = ep.build(ep.load_scene("square"), ep.RunConfig(controller=name))
    check_controller(comp.controller, comp.world, steps=200)


class _Broken(PointProbe):
    """A point probe with one contract rule broken, chosen by ``fault``."""

    def __init__(self, fault: str):
        super().__init__(ep.load_scene("square"), ep.RunConfig())
        self.fault = fault

    def _measure(self) -> Reading:
        r = super()._measure()
        if self.fault == "unseeded":
            p = r.points + np.random.default_rng().normal(0, 1e-3, r.points.shape)
            return Reading(r.t, r.x, p, r.labels, r.blocked, r.normal, r.info)
        if self.fault == "labels":
            return Reading(r.t, r.x, r.points, r.labels.astype(float), r.blocked, r.normal, r.info)
        if self.fault == "clock":
            return Reading(0.0, r.x, r.points, r.labels, r.blocked, r.normal, r.info)
        return r

    def step(self, u):
        if self.fault == "nan":
            u = np.nan_to_num(np.asarray(u, dtype=float))[: self.n_u]
            if u.shape != (self.n_u,):
                u = np.zeros(self.n_u)
        return super().step(u)


@pytest.mark.parametrize(
    "fault, message",
    [
        ("unseeded", "same seed"),
        ("labels", "integers"),
        ("clock", "time did not advance"),
        ("nan", "did not raise ValueError"),
    ],
)
def test_check_world_catches_broken_worlds(fault, message):
    # a Reading refuses bad arrays itself (ValueError); the check names the other rules
    with pytest.raises((AssertionError, ValueError), match=message):
        check_world(_Broken(fault), steps=60)


def test_check_world_catches_an_algorithm_that_reads_the_truth(monkeypatch):
    original = ep.Explorer.observe

    def peeking(self, reading):
        original(self, reading)
        if reading.info.get("contact"):
            self.phi_k = self.phi_k * 1.001  # acts on the truth

    monkeypatch.setattr(ep.Explorer, "observe", peeking)
    with pytest.raises(AssertionError, match="info was removed"):
        check_world(PointProbe(ep.load_scene("square"), ep.RunConfig(restitution=0.0)), steps=400)


class _Wild:
    """A controller breaking one rule, chosen by ``fault``."""

    def __init__(self, fault: str):
        self.fault, self.u_max = fault, 6.0

    def reset(self, rng):
        self.rng = rng

    def act(self, obs):
        if self.fault == "limit":
            return np.array([7.0, 0.0])
        if self.fault == "unseeded":
            return np.random.default_rng().uniform(-1, 1, 2)
        if self.fault == "memory":
            obs.memory.S *= 0.5
        if self.fault == "shape":
            return np.zeros(3)
        return self.rng.uniform(-1, 1, 2)


@pytest.mark.parametrize(
    "fault, message",
    [("limit", "exceeds u_max"), ("unseeded", "same seed"), ("memory", "read only"), ("shape", "expected a finite")],
)
def test_check_controller_catches_broken_controllers(fault, message):
    world = PointProbe(ep.load_scene("square"), ep.RunConfig())
    with pytest.raises(AssertionError, match=message):
        check_controller(_Wild(fault), world, steps=30)
    check_controller(_Wild("ok"), world, steps=30)


def test_worlds_reject_non_finite_controls_and_readings():
    w = PointProbe(ep.load_scene("square"), ep.RunConfig())
    w.reset(0)
    with pytest.raises(ValueError, match="finite"):
        w.step([np.nan, 0.0])
    with pytest.raises(ValueError, match="non-finite"):
        Reading(0.0, np.zeros(4), np.array([[np.nan, 0.0]]), np.zeros(1, np.int8), np.zeros(1, bool))
    with pytest.raises(ValueError, match="labels"):
        Reading(0.0, np.zeros(4), np.zeros((1, 2)), np.array([2], np.int8), np.zeros(1, bool))
    with pytest.raises(ValueError, match="finite"):
        ep.Observation(0.0, np.array([np.nan, 0, 0, 0]), None, None, None, None)


def test_the_algorithm_never_reads_the_truth():
    """A run whose readings have their info removed by the world gives the same estimate."""

    class Blind(PointProbe):
        def _measure(self):
            r = super()._measure()
            return r.without_info()

    scene, cfg = ep.load_scene("circle"), ep.RunConfig(duration=4.0)
    ref = ep.simulate(scene, cfg, seed=3)
    comp = ep.build(scene, cfg)
    comp.world = Blind(scene, cfg)
    blind = ep.simulate(scene, cfg, seed=3, components=comp)
    for key in ("sample_pos", "u", "train_X", "est_P", "est_mask"):
        np.testing.assert_array_equal(ref.arrays[key], blind.arrays[key])
    assert blind.metrics["iou"] == ref.metrics["iou"]
    # without info the Recorder dates a detection by the first contact reading on the object
    assert blind.metrics["detection_times"][0] >= ref.metrics["detection_times"][0]


def test_explorer_on_its_own_follows_simulate():
    """Driving World and Explorer by hand reproduces ``simulate`` exactly, with BLAS on the
    run's ``threads`` as ``simulate`` has it (a product's bits can depend on the number of
    threads)."""
    from threadpoolctl import threadpool_limits

    scene, cfg = ep.load_scene("triangle"), ep.RunConfig(duration=3.0)
    ref = ep.simulate(scene, cfg, seed=5)
    world = PointProbe(scene, cfg)
    explorer = ep.Explorer(world.bounds, cfg, seed=5)
    reading, us = world.reset(5), []
    with threadpool_limits(limits=cfg.threads, user_api="blas"):
        for _ in range(cfg.steps):
            explorer.observe(reading)
            us.append(explorer.act())
            reading = world.step(us[-1])
    np.testing.assert_array_equal(np.array(us), ref.arrays["u"])
    np.testing.assert_array_equal(explorer.estimate(ep.Grid.regular(scene.bounds, 200)).mask, ref.arrays["est_mask"])


def test_without_normals_the_contact_impulse_gives_the_normal():
    """A world that measures no normal: the planned minus the measured velocity change at a
    blocked step points into the surface along its normal (frictionless contact)."""
    scene, cfg = ep.load_scene("triangle"), ep.RunConfig(duration=10.0)
    world = PointProbe(scene, cfg)
    explorer = ep.Explorer(world.bounds, cfg, seed=0)
    reading, cosines = world.reset(0), []
    for _ in range(cfg.steps):
        blind = Reading(reading.t, reading.x, reading.points, reading.labels, reading.blocked)
        explorer.observe(blind)
        if reading.blocked[0]:
            cosines.append(float(explorer._inward(blind, 0) @ -reading.normal[0]))
        reading = world.step(explorer.act())
    assert len(cosines) >= 20
    assert np.median(cosines) > 0.999 and np.mean(np.array(cosines) > 0.9) > 0.9, cosines


@pytest.mark.parametrize("scene", ["square", "triangle", "circle"])
def test_without_normals_the_estimate_stays_good(scene):
    """Blocked-motion samples from the contact impulse, when the world measures no normal:
    IoU as with normals over several starts, also under position noise."""
    from ergoprobe.world.scene import random_start

    base = ep.RunConfig(duration=8.0, position_noise=0.005)
    blind = base.replace(point=ep.worlds.PointConfig(normals=False))
    with_n, without = [], []
    for s in range(3):
        sc = random_start(ep.load_scene(scene), s)
        with_n.append(ep.simulate(sc, base, seed=s).metrics["iou"])
        without.append(ep.simulate(sc, blind, seed=s).metrics["iou"])
    assert np.median(without) >= np.median(with_n) - 0.02, (with_n, without)
    assert np.median(without) >= 0.7, without


def test_registries_list_the_builtins():
    assert CONTROLLERS.names()[:1] == ("esac",)
    assert set(CONTROLLERS.names()) >= {"esac", "geer", "smc", "lawnmower", "random"}
    assert set(ESTIMATORS.names()) >= {"svm", "svm-paper", "gp"}
    assert "point" in WORLDS.names()
    with pytest.raises(ConfigError, match="allowed: esac"):
        ep.RunConfig(controller="nope")
    with pytest.raises(ConfigError, match="unknown world"):
        ep.RunConfig(world="arm9")


def test_a_controller_registered_outside_is_one_decorator_with_its_settings(tmp_path):
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class SpinConfig:
        speed: float = 1.0

    class Spin:
        def __init__(self, speed):
            self.speed = speed

        def reset(self, rng):
            pass

        def act(self, obs):
            return self.speed * np.array([-obs.x[1] + 0.5, obs.x[0] - 0.5])

    @ep.register_controller("spin-test", settings=SpinConfig)
    def make_spin(dynamics, basis, config):
        return Spin(config.settings("spin-test").speed)

    path = tmp_path / "run.toml"
    path.write_text('controller = "spin-test"\nduration = 0.5\n["spin-test"]\nspeed = 2.5\n')
    cfg = ep.load_config(path)
    assert cfg.settings("spin-test") == SpinConfig(2.5)
    assert ep.RunConfig(controller="spin-test").settings("spin-test") == SpinConfig()  # the defaults
    r = ep.simulate(ep.load_scene("square"), cfg)
    assert r.metrics["fraction_outside_domain"] == 0.0 and np.abs(r.arrays["u"]).max() > 0
    with pytest.raises(ConfigError, match=r"'spin-test\.sped'"):
        config_from_dict({"spin-test": {"sped": 1}}, source="run.toml")
    with pytest.raises(ConfigError, match="'spinn'"):
        config_from_dict({"spinn": {}}, source="run.toml")


def test_defaults_live_in_one_place():
    """The baselines, eSAC and the contact model take their limits from the run's config."""
    cfg = ep.RunConfig(dt=0.02, restitution=0.3, walls=False, esac=ep.ESACConfig(u_max=2.5, saturation="box"))
    for name in ("geer", "smc", "lawnmower", "random"):
        ctrl = ep.build(ep.load_scene("square"), cfg.replace(controller=name)).controller
        assert (ctrl.u_max, ctrl.saturation, ctrl.dt) == (2.5, "box", 0.02)
    comp = ep.build(ep.load_scene("square"), cfg)
    assert comp.controller.dt == 0.02 and comp.controller.N == 40
    assert (comp.world.contact.restitution, comp.world.contact.walls) == (0.3, False)


def test_components_are_templates_and_carry_their_config():
    scene = ep.load_scene("circle")
    comp = ep.build(scene, ep.RunConfig(duration=1.5))
    a = ep.simulate(scene, components=comp, seed=2)
    b = ep.simulate(scene, components=comp, seed=2)
    assert len(a.arrays["t"]) == 150  # comp.config's duration, not the default
    np.testing.assert_array_equal(a.arrays["est_P"], b.arrays["est_P"])
    assert not comp.estimator.fitted_
    with pytest.raises(ValueError, match="scene"):
        ep.simulate(ep.load_scene("square"), components=comp)
    with pytest.raises(ValueError, match="config"):
        ep.simulate(scene, ep.RunConfig(duration=2.0), components=comp)


def test_readings_are_validated_read_only_copies():
    pts = np.array([[0.2, 0.3]])
    r = Reading(0.5, np.zeros(4), pts, np.array([1], np.int8), np.array([True]), np.array([[0.0, 1.0]]))
    pts[0, 0] = 0.9  # a driver reusing its buffer does not change the reading
    assert r.points[0, 0] == 0.2 and not r.points.flags.writeable
    assert r.without_info().points is r.points and r.without_info().info == {}
    for bad, message in (
        ({"labels": np.array([0.5])}, "integers"),
        ({"blocked": np.array([1])}, "bool"),
        ({"normal": np.array([[2.0, 0.0]])}, "unit length"),
        ({"normal": np.array([[np.nan, 0.0]])}, "finite"),
    ):
        kw = {"t": 0.0, "x": np.zeros(4), "points": pts, "labels": np.array([1], np.int8), "blocked": np.array([1 > 0])}
        kw.update(bad)
        with pytest.raises(ValueError, match=message):
            Reading(**kw)


def test_without_normals_a_resting_probe_keeps_its_approach_direction():
    """Blocked-motion samples of a noisy probe held at a surface lie along the direction it
    came from, not along its position noise."""
    rng = np.random.default_rng(0)
    ex = ep.Explorer(np.array([[0.0, 1.0], [0.0, 1.0]]), ep.RunConfig(), controlled=False)
    for i in range(45):  # moving along +x at 0.004 per reading, then resting at x = 0.5
        p = np.array([min(0.38 + 0.004 * i, 0.5), 0.5]) + rng.normal(0, 0.001, 2)
        stopped = 0.38 + 0.004 * i >= 0.5 - 1e-9
        ex.observe(Reading(0.01 * i, np.r_[p, 0, 0], p[None], np.array([int(stopped)], np.int8), np.array([stopped])))
    ex.update()
    X, y = ex.training_set()
    pts = np.array([q for q, lab in zip(X, y, strict=True) if lab == 1])
    blocked = pts[::2]  # each stopped reading gives its blocked-motion sample first, then itself
    offsets = blocked - pts[1::2]
    np.testing.assert_allclose(offsets[:, 0], 0.01, atol=0.002)  # depth 0.01 along +x
    assert np.all(np.abs(offsets[:, 1]) < 0.003)


def test_extra_settings_tables_are_validated():
    with pytest.raises(ConfigError, match=r"extra\.esac"):
        ep.RunConfig(extra={"esac": ep.ESACConfig()})
    with pytest.raises(ConfigError, match=r"extra\.nothing"):
        ep.RunConfig(extra={"nothing": {}})


def test_figures_and_captions_share_one_rule_for_snapshot_times():
    from ergoprobe.record import PAPER_TIMES, snapshot_times, times_text

    assert snapshot_times(30.0) == list(PAPER_TIMES)
    assert snapshot_times(10.0) == [0.1, 1.0, 2.0, 6.0, 10.0]  # the end is always a panel
    assert times_text(10.0) == "0.1, 1, 2, 6 and 10 s"
    for dur in (0.05, 1.5, 10.0, 40.0):
        ts = snapshot_times(dur)
        assert ts[-1] == dur and len(times_text(dur).replace(" and ", ", ").split(",")) == len(ts)
    assert snapshot_times(30.0, (4.5, 5.0, 5.5, 6.0), end=False) == [4.5, 5.0, 5.5, 6.0]
    assert snapshot_times(3.0, (4.5, 5.0), end=False) == [3.0]


def test_a_world_with_several_sensing_points_is_recorded_whole():
    """A two-taxel probe (a second point 0.02 behind the first): the Explorer takes both
    points, the Recorder keeps both and counts every reading."""

    class TwoTaxels(PointProbe):
        def _measure(self):
            r = super()._measure()
            back = r.points + np.array([[-0.02, 0.0]])
            back_label = np.array([int(self.scene.sdf(back)[0] <= 0)], np.int8)
            return Reading(
                r.t,
                r.x,
                np.vstack([r.points, back]),
                np.r_[r.labels, back_label],
                np.r_[r.blocked, False],
                None,
                r.info,
            )

    scene, cfg = ep.load_scene("square"), ep.RunConfig(duration=2.0)
    comp = ep.build(scene, cfg)
    comp.world = TwoTaxels(scene, cfg)
    r = ep.simulate(scene, cfg, seed=0, components=comp)
    assert r.arrays["points_all"].shape == (200, 2, 2) and r.arrays["labels_all"].shape == (200, 2)
    np.testing.assert_allclose(r.arrays["points_all"][:, 1, 0], r.arrays["sample_pos"][:, 0] - 0.02)
    assert r.metrics["n_samples"] == 400
    assert len(r.arrays["train_y"]) > 200  # the second taxel's free readings are samples too
