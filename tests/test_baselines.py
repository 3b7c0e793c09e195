"""Baseline controllers: actuator limits and the workspace on closed-loop runs, the wall guard,
gEER's greedy choice, SMC against its closed form and its convergence, the lawnmower path."""

from __future__ import annotations

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe.basis import FourierBasis
from ergoprobe.config import config_from_dict
from ergoprobe.control import GEER, SMC, BaselineConfig, Lawnmower, Observation
from ergoprobe.control.coverage import boustrophedon
from ergoprobe.control.geer import binary_entropy
from ergoprobe.control.smc import smc_B
from ergoprobe.control.tracking import guard
from ergoprobe.dynamics import DoubleIntegrator, SingleIntegrator
from ergoprobe.ergodic import ErgodicMemory
from ergoprobe.errors import ConfigError
from ergoprobe.grid import Grid

B2 = np.array([[0.0, 1.0], [0.0, 1.0]])
B2R = np.array([[-0.5, 1.5], [0.0, 1.2]])
BASELINES = ("geer", "smc", "lawnmower", "random")


def _obs(x, memory, phi_k, grid, probability=None, t=0.0):
    target = np.full(grid.shape, 1.0 / (grid.size * grid.cell_volume))
    return Observation(t, np.asarray(x, float), memory, phi_k, grid, target, probability)


# -- closed loop: limits and workspace -----------------------------------------------------------------
@pytest.mark.parametrize("saturation", ["norm", "box"])
@pytest.mark.parametrize("name", BASELINES)
def test_controller_respects_u_max_and_stays_inside(name, saturation):
    # no walls and no bounce: only the controller keeps the probe in the box; start in a corner
    scene = ep.load_scene("multi").with_start(np.array([0.04, 0.95]))
    u_max = 2.5
    cfg = ep.RunConfig(
        duration=2.5,
        controller=name,
        walls=False,
        restitution=0.0,
        esac=ep.ESACConfig(u_max=u_max, saturation=saturation),
    )
    res = ep.simulate(scene, cfg, seed=3)
    u, x = res.arrays["u"], res.arrays["x"]
    if saturation == "norm":
        assert np.linalg.norm(u, axis=1).max() <= u_max * (1 + 1e-12)
    else:
        assert np.abs(u).max() <= u_max * (1 + 1e-12)
    assert res.metrics["fraction_outside_domain"] == 0.0
    assert x[:, :2].min() >= 0.0 and x[:, :2].max() <= 1.0
    # it explores: the probe travels and the actuator is used
    assert np.linalg.norm(np.diff(x[:, :2], axis=0), axis=1).sum() > 0.4
    assert np.abs(u).max() > 0.5 * u_max


def test_guard_brakes_in_time_but_not_early():
    # a probe rushing at the wall, pushed further out: the guard must stop it inside, and not
    # much before the margin (it brakes at full authority, as late as it can)
    dyn = DoubleIntegrator(2)
    dt, u_max, margin = 0.01, 4.0, 0.02
    x = np.array([0.5, 0.5, -1.2, 0.0])
    xs = [x]
    for _ in range(100):
        u = guard(x, np.array([-u_max, 0.0]), B2, margin, dt, u_max, "norm")
        assert np.linalg.norm(u) <= u_max * (1 + 1e-12)
        x = dyn.step(x, u, dt)
        xs.append(x)
    p = np.array(xs)[:, 0]
    assert p.min() >= margin - 1e-9
    assert p.min() <= margin + 0.01


def test_waypoint_controllers_reach_the_waypoint_and_stop():
    dyn = DoubleIntegrator(2)
    basis = FourierBasis(B2, 4)
    grid = Grid(B2, (20, 20))
    mem = ErgodicMemory(basis)
    ctrl = Lawnmower(dyn, B2, BaselineConfig(), u_max=4.0, saturation="norm", dt=0.01)
    ctrl.reset(np.random.default_rng(0))
    x = np.array([0.3, 0.3, 0.0, 0.0])
    ctrl.act(_obs(x, mem, np.zeros(basis.shape), grid))
    goal = ctrl.goal_.copy()
    for k in range(300):
        u = ctrl.act(_obs(x, mem, np.zeros(basis.shape), grid, t=k * 0.01))
        x = dyn.step(x, u, 0.01)
        if ctrl.n_goals_ > 1:
            break
    # it switched to the next waypoint because it arrived (not by timeout)
    assert ctrl.n_goals_ == 2
    assert np.linalg.norm(x[:2] - goal) <= ctrl.config.arrive_tol + 0.01
    assert k * 0.01 < 2.0 * np.linalg.norm(goal - [0.3, 0.3]) / ctrl.config.v_max


# -- gEER ---------------------------------------------------------------------------------------------
def _geer_setup(criterion, P_fn, p):
    dyn = DoubleIntegrator(2)
    basis = FourierBasis(B2, 4)
    grid = Grid(B2, (100, 100))
    P = P_fn(grid.points).reshape(grid.shape)
    ctrl = GEER(
        dyn, B2, BaselineConfig(geer_candidates=300, geer_criterion=criterion), u_max=4.0, saturation="norm", dt=0.01
    )
    ctrl.reset(np.random.default_rng(7))
    obs = _obs(np.array([*p, 0.0, 0.0]), ErgodicMemory(basis), np.zeros(basis.shape), grid, P)
    u = ctrl.act(obs)
    # the value of P at each candidate's cell centre, computed here from the formula
    centres = grid.points[grid.cell_index(ctrl.candidates_)]
    return ctrl, u, P_fn(centres), grid


def test_geer_picks_the_most_probable_candidate():
    p = np.array([0.3, 0.4])
    q = p + np.array([0.1, 0.05])

    def P_fn(x):
        return np.exp(-np.sum((x - q) ** 2, axis=1) / (2 * 0.05**2))

    ctrl, u, P_c, _ = _geer_setup("probability", P_fn, p)
    j = int(np.argmax(P_c))
    np.testing.assert_array_equal(ctrl.goal_, ctrl.candidates_[j])
    assert np.linalg.norm(ctrl.candidates_ - p, axis=1).max() <= 0.2 + 1e-12
    # the most probable candidate is (up to the cell size) the one nearest to the peak
    d = np.linalg.norm(ctrl.candidates_ - q, axis=1)
    assert d[j] <= d.min() + 0.015
    assert d[j] < 0.03
    # from rest, the control points at the goal
    assert u @ (ctrl.goal_ - p) > 0.9 * np.linalg.norm(u) * np.linalg.norm(ctrl.goal_ - p)


def test_geer_entropy_criterion_seeks_p_one_half():
    def P_fn(x):
        return np.clip(x[:, 0], 0.0, 1.0)  # P = 0.5 on the line x = 0.5

    ctrl, _, P_c, _ = _geer_setup("entropy", P_fn, np.array([0.42, 0.5]))
    j = int(np.argmax(binary_entropy(P_c)))
    np.testing.assert_array_equal(ctrl.goal_, ctrl.candidates_[j])
    assert abs(ctrl.goal_[0] - 0.5) <= np.abs(ctrl.candidates_[:, 0] - 0.5).min() + 0.01
    assert abs(ctrl.goal_[0] - 0.5) < 0.015


def test_binary_entropy_closed_form():
    P = np.array([0.0, 0.1, 0.5, 0.9, 1.0])
    H = binary_entropy(P)
    np.testing.assert_allclose(H[[0, 2, 4]], [0.0, np.log(2), 0.0])
    np.testing.assert_allclose(H[1], -(0.1 * np.log(0.1) + 0.9 * np.log(0.9)))
    np.testing.assert_allclose(H[1], H[3])


def test_geer_without_an_estimate_resamples_on_arrival_and_timeout():
    dyn = DoubleIntegrator(2)
    basis = FourierBasis(B2, 4)
    grid = Grid(B2, (20, 20))
    mem = ErgodicMemory(basis)
    ctrl = GEER(dyn, B2, BaselineConfig(geer_timeout=0.5), u_max=4.0, saturation="norm", dt=0.01)
    ctrl.reset(np.random.default_rng(1))
    x = np.array([0.5, 0.5, 0.0, 0.0])
    ctrl.act(_obs(x, mem, np.zeros(basis.shape), grid))
    np.testing.assert_array_equal(ctrl.goal_, ctrl.candidates_[0])  # no estimate: all tie
    first = ctrl.goal_.copy()
    ctrl.act(_obs(x, mem, np.zeros(basis.shape), grid, t=0.1))
    assert ctrl.n_goals_ == 1
    ctrl.act(_obs(np.array([*first, 0.0, 0.0]), mem, np.zeros(basis.shape), grid, t=0.2))  # arrived
    assert ctrl.n_goals_ == 2
    ctrl.act(_obs(x, mem, np.zeros(basis.shape), grid, t=0.75))  # timed out
    assert ctrl.n_goals_ == 3


# -- SMC ----------------------------------------------------------------------------------------------
def _smc_problem(bounds, seed=0):
    rng = np.random.default_rng(seed)
    basis = FourierBasis(bounds, 8)
    grid = Grid(bounds, (60, 50))
    pts = grid.points
    centre = bounds.mean(axis=1) + 0.2 * (bounds[:, 1] - bounds[:, 0])
    dens = np.exp(-np.sum((pts - centre) ** 2, axis=1) / 0.1).reshape(grid.shape)
    dens /= dens.sum() * grid.cell_volume
    phi_k = basis.coefficients(dens, grid)
    mem = ErgodicMemory(basis)
    L = bounds[:, 1] - bounds[:, 0]
    mem.add(bounds[:, 0] + L * (0.1 + 0.3 * rng.random((400, 2))), 0.01)
    return basis, grid, phi_k, mem


def test_smc_B_is_the_gradient_of_its_potential():
    # B = sum_k Lambda_k S_k grad F_k(x) = grad_x sum_k Lambda_k S_k F_k(x), S_k = t (c_k - phi_k)
    basis, _, phi_k, mem = _smc_problem(B2R)
    S_k = mem.t * (mem.c_k - phi_k)
    x = np.array([0.3, 0.7])

    def g(y):
        return float(np.sum(basis.Lambda_k * S_k * basis.F(y[None])[0]))

    fd = np.array([(g(x + e) - g(x - e)) / 2e-6 for e in 1e-6 * np.eye(2)])
    B = smc_B(basis, x, mem, phi_k)
    np.testing.assert_allclose(B, fd, rtol=1e-6, atol=1e-8 * np.abs(fd).max())
    # and the explicit sum over k with the reference gradient tensor
    ref = np.sum((basis.Lambda_k * S_k)[..., None] * basis.grad_F(x[None])[0], axis=(0, 1))
    np.testing.assert_allclose(B, ref, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("saturation", ["norm", "box"])
def test_smc_law_matches_closed_form(saturation):
    basis, grid, phi_k, mem = _smc_problem(B2R, seed=1)
    u_max, c = 3.0, 2.5
    x = np.array([0.4, 0.6])
    v = np.array([0.3, -0.2])
    B = smc_B(basis, x, mem, phi_k)
    assert np.linalg.norm(B) > 0
    # first order (x_dot = u): u = -u_max B / |B|
    smc1 = SMC(SingleIntegrator(2), basis, BaselineConfig(smc_c=c), u_max=u_max, saturation=saturation, dt=0.01)
    u1 = smc1.act(_obs(x, mem, phi_k, grid))
    # second order (x_ddot = u): u = -u_max (c v + B) / |c v + B|
    smc2 = SMC(DoubleIntegrator(2), basis, BaselineConfig(smc_c=c), u_max=u_max, saturation=saturation, dt=0.01)
    u2 = smc2.act(_obs(np.concatenate([x, v]), mem, phi_k, grid))
    for u, w in ((u1, B), (u2, c * v + B)):
        if saturation == "norm":
            np.testing.assert_allclose(u, -u_max * w / np.linalg.norm(w), rtol=1e-12)
        else:
            np.testing.assert_allclose(u, -u_max * w / np.abs(w).max(), rtol=1e-12)
    assert not np.allclose(u1, u2)


@pytest.mark.parametrize("dyn", [SingleIntegrator(2), DoubleIntegrator(2)], ids=["first", "second"])
def test_smc_drives_the_ergodic_metric_down(dyn):
    # Mathew & Mezic: under the SMC law the trajectory becomes ergodic for the target
    basis, grid, phi_k, _ = _smc_problem(B2)
    smc = SMC(dyn, basis, BaselineConfig(smc_c=3.0), u_max=1.0 if dyn.n_x == 2 else 4.0, saturation="norm", dt=0.01)
    mem = ErgodicMemory(basis)
    x = np.zeros(dyn.n_x)
    x[:2] = [0.1, 0.1]
    dt = 0.01
    metric = {}
    for k in range(3000):
        mem.add(x[:2], dt)
        x = dyn.step(x, smc.act(_obs(x, mem, phi_k, grid, t=k * dt)), dt)
        assert B2[:, 0].min() <= x[:2].min() and x[:2].max() <= B2[:, 1].max()
        if k + 1 in (100, 3000):
            metric[k + 1] = mem.metric(phi_k)
    assert metric[3000] < 0.05 * metric[100]


# -- coverage -----------------------------------------------------------------------------------------
def test_boustrophedon_sweeps_the_box():
    box = np.array([[0.02, 0.98], [0.02, 0.98]])
    W = boustrophedon(box, 0.1)
    ys = np.unique(W[:, 1])
    assert ys.min() == pytest.approx(0.02) and ys.max() == pytest.approx(0.98)
    assert np.diff(ys).max() <= 0.1 + 1e-12
    # alternate lanes and steps: every segment is along x (a lane) or along y (a step)
    d = np.diff(W, axis=0)
    assert np.all((np.abs(d[:, 0]) < 1e-12) | (np.abs(d[:, 1]) < 1e-12))
    np.testing.assert_allclose(np.abs(d[::2, 0]), 0.96)
    W3 = boustrophedon(np.array([[0.0, 1.0], [0.0, 1.0], [0.0, 0.5]]), 0.25)
    assert W3.shape[1] == 3 and np.unique(W3[:, 2]).size == 3
    assert np.all(np.sum(np.abs(np.diff(W3, axis=0)) > 1e-12, axis=1) == 1)


# -- configuration ------------------------------------------------------------------------------------
def test_baselines_are_registered_and_configurable():
    scene = ep.load_scene("square")
    for name, cls in (("geer", GEER), ("smc", SMC), ("lawnmower", Lawnmower)):
        comp = ep.build(scene, ep.RunConfig(controller=name, esac=ep.ESACConfig(u_max=1.5, saturation="box")))
        assert isinstance(comp.controller, cls)
        assert comp.controller.u_max == 1.5 and comp.controller.saturation == "box"
    cfg = config_from_dict({"controller": "smc", "baselines": {"smc_c": 2.0, "geer_criterion": "entropy"}})
    assert cfg.baselines.smc_c == 2.0 and cfg.baselines.geer_criterion == "entropy"
    with pytest.raises(ConfigError, match=r"baselines\.colour"):
        config_from_dict({"baselines": {"colour": 1}})
    with pytest.raises(ConfigError, match=r"baselines\.geer_criterion"):
        config_from_dict({"baselines": {"geer_criterion": "greedy"}})
    with pytest.raises(ConfigError, match="allowed: esac, lawnmower, random, geer, smc"):
        ep.RunConfig(controller="pid")
