"""eSAC: fast path against the reference path, adjoint and mode-insertion gradients against
finite differences of the discrete cost, the closed-form action of eq. 12, SAC mode, validation."""

import numpy as np
import pytest

from ergoprobe.basis import FourierBasis
from ergoprobe.control import ESAC, ESACConfig, Observation
from ergoprobe.dynamics import DoubleIntegrator, SingleIntegrator
from ergoprobe.ergodic import ErgodicMemory
from ergoprobe.errors import ConfigError
from ergoprobe.grid import Grid

B2 = np.array([[0.0, 1.0], [0.0, 1.0]])
B2R = np.array([[-0.5, 1.5], [0.0, 1.2]])  # non-unit, non-square
B3 = np.array([[0.0, 1.0], [0.0, 1.2], [-0.2, 0.6]])

EPS = np.array([4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4])


def loglog_slope(eps, rem):
    return float(np.polyfit(np.log(eps), np.log(rem), 1)[0])


def make_problem(bounds, K, seed, n_hist=300):
    """Basis, a normalised two-blob target phi_k, a memory with some random history."""
    rng = np.random.default_rng(seed)
    n = bounds.shape[0]
    L = bounds[:, 1] - bounds[:, 0]
    basis = FourierBasis(bounds, K)
    grid = Grid(bounds, (40,) * n)
    p = grid.points
    m1 = bounds[:, 0] + 0.3 * L
    m2 = bounds[:, 0] + 0.7 * L
    dens = np.exp(-0.5 * np.sum(((p - m1) / (0.1 * L)) ** 2, 1)) + 0.6 * np.exp(
        -0.5 * np.sum(((p - m2) / (0.15 * L)) ** 2, 1)
    )
    dens = dens / (dens.sum() * grid.cell_volume)
    phi_k = basis.coefficients(dens.reshape(grid.shape), grid)
    mem = ErgodicMemory(basis)
    mem.add(bounds[:, 0] + (0.2 + 0.6 * rng.random((n_hist, n))) * L, 0.01)
    return basis, grid, dens.reshape(grid.shape), phi_k, mem


def initial_state(bounds, pos_frac, vel):
    L = bounds[:, 1] - bounds[:, 0]
    return np.concatenate([bounds[:, 0] + np.asarray(pos_frac) * L, np.asarray(vel, float)])


CASES = [
    # bounds, K, relative position, velocity
    (B2, 5, [0.4, 0.55], [0.2, -0.1]),
    (B2, 10, [0.62, 0.33], [-0.15, 0.3]),
    (B2R, 10, [0.3, 0.7], [0.4, 0.1]),
    (B2, 10, [0.06, 0.5], [-0.4, 0.05]),  # runs through the barrier margin and out of the box
    (B3, 5, [0.4, 0.5, 0.6], [0.1, -0.2, 0.15]),
    (B3, (6, 5, 4), [0.7, 0.2, 0.5], [-0.1, 0.1, -0.3]),
]


@pytest.mark.parametrize(("bounds", "K"), [(B2, 20), (B2R, (12, 7)), (B3, (6, 5, 4))])
def test_tables_are_the_trigonometric_ones(bounds, K):
    """The fast step's cos/sin tables (powers of one complex number per coordinate) against
    ``np.cos``/``np.sin`` of ``omega_k (x - l)``, points inside and beyond the box."""
    basis = FourierBasis(bounds, K)
    esac = ESAC(DoubleIntegrator(bounds.shape[0]), basis, ESACConfig(), dt=0.01)
    L = bounds[:, 1] - bounds[:, 0]
    pos = bounds[:, 0] + np.random.default_rng(3).uniform(-0.2, 1.2, (50, bounds.shape[0])) * L
    cs, sn = esac._tables(pos)
    for i, om in enumerate(basis.omega):
        arg = np.multiply.outer(pos[:, i] - bounds[i, 0], om)
        np.testing.assert_allclose(cs[:, i, : len(om)], np.cos(arg), rtol=0, atol=1e-13)
        np.testing.assert_allclose(sn[:, i, : len(om)], np.sin(arg), rtol=0, atol=1e-13)


# -- fast path == reference path ---------------------------------------------------------------------
@pytest.mark.parametrize(("bounds", "K", "pos", "vel"), CASES)
@pytest.mark.parametrize("u_max", [4.0, 1e9])
def test_fast_path_equals_reference(bounds, K, pos, vel, u_max):
    basis, _, _, phi_k, mem = make_problem(bounds, K, seed=1)
    dyn = DoubleIntegrator(bounds.shape[0])
    fast = ESAC(dyn, basis, ESACConfig(u_max=u_max), dt=0.01)
    ref = ESAC(dyn, basis, ESACConfig(u_max=u_max, fast=False), dt=0.01)
    x0 = initial_state(bounds, pos, vel)
    pf, pr = fast.plan(x0, mem, phi_k), ref.plan(x0, mem, phi_k)
    np.testing.assert_allclose(pf.xs, pr.xs, atol=1e-12)
    np.testing.assert_allclose(pf.c_k, pr.c_k, atol=1e-12)
    scale = np.abs(pr.rho0).max()
    assert scale > 0
    np.testing.assert_allclose(pf.rho0, pr.rho0, atol=1e-9 * max(1.0, scale))
    np.testing.assert_allclose(pf.u_star, pr.u_star, atol=1e-9 * max(1.0, np.abs(pr.u_star).max()))
    # the control loop's entry point takes the same fast path, with either saturation
    obs = Observation(1.0, x0, mem, phi_k, None, None)  # type: ignore[arg-type]
    np.testing.assert_allclose(fast.act(obs), pr.u_star, atol=1e-9 * max(1.0, np.abs(pr.u_star).max()))
    box_f = ESAC(dyn, basis, ESACConfig(u_max=u_max, saturation="box"), dt=0.01)
    box_r = ESAC(dyn, basis, ESACConfig(u_max=u_max, saturation="box", fast=False), dt=0.01)
    np.testing.assert_allclose(box_f.act(obs), box_r.plan(x0, mem, phi_k).u_star, atol=1e-9 * max(1.0, u_max))


def test_fast_predict_with_nonzero_default_control():
    basis, *_ = make_problem(B2, 5, seed=2)
    dyn = DoubleIntegrator(2)
    fast = ESAC(dyn, basis, dt=0.01)
    ref = ESAC(dyn, basis, ESACConfig(fast=False), dt=0.01)
    fast.u0 = ref.u0 = np.array([0.7, -1.3])
    x0 = np.array([0.5, 0.5, 0.1, 0.2])
    xs = fast.predict(x0)
    np.testing.assert_allclose(xs, ref.predict(x0), atol=1e-12)
    t = np.arange(fast.N + 1)[:, None] * fast.dt
    np.testing.assert_allclose(xs[:, :2], x0[:2] + x0[2:] * t + 0.5 * fast.u0 * t**2, atol=1e-12)
    assert xs.shape == (81, 4)


# -- adjoint = gradient of the discrete cost w.r.t. the initial state ------------------------------------
@pytest.mark.parametrize(("bounds", "K", "pos", "vel"), CASES)
@pytest.mark.parametrize("fast", [True, False])
def test_adjoint_is_gradient_of_cost(bounds, K, pos, vel, fast):
    basis, _, _, phi_k, mem = make_problem(bounds, K, seed=3)
    dyn = DoubleIntegrator(bounds.shape[0])
    esac = ESAC(dyn, basis, ESACConfig(fast=fast), dt=0.01)
    x0 = initial_state(bounds, pos, vel)
    rho0 = esac.plan(x0, mem, phi_k).rho0

    def J(x):
        return esac.cost(esac.predict(x), mem, phi_k)

    # central differences, per component
    h = 1e-6
    fd = np.empty(dyn.n_x)
    for i in range(dyn.n_x):
        e = np.zeros(dyn.n_x)
        e[i] = h
        fd[i] = (J(x0 + e) - J(x0 - e)) / (2 * h)
    np.testing.assert_allclose(rho0, fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())

    # Taylor: |J(x0 + eps d) - J(x0) - eps rho0.d| = O(eps^2)
    rng = np.random.default_rng(4)
    d = rng.normal(size=dyn.n_x)
    d /= np.linalg.norm(d)
    J0 = J(x0)
    rem = np.array([abs(J(x0 + e * d) - J0 - e * rho0 @ d) for e in EPS])
    assert 1.8 < loglog_slope(EPS, rem) < 2.3, rem
    # the opposite-sign adjoint (the paper's printed convention) would fail this check
    bad = np.array([abs(J(x0 + e * d) - J0 + e * rho0 @ d) for e in EPS])
    assert loglog_slope(EPS, bad) < 1.2


# -- mode-insertion gradient (eq. 11) --------------------------------------------------------------------
def inserted_cost(esac, x0, u, lam, j, mem, phi_k):
    """Cost of x_1..x_N when u replaces u_0 on [t_j, t_j + lam) and u_0 holds elsewhere."""
    dyn = esac.dynamics
    xs = np.empty((esac.N + 1, dyn.n_x))
    xs[0] = x0
    for i in range(esac.N):
        if i == j:
            xs[i + 1] = dyn.step(dyn.step(xs[i], u, lam), esac.u0, esac.dt - lam)
        else:
            xs[i + 1] = dyn.step(xs[i], esac.u0, esac.dt)
    return esac.cost(xs, mem, phi_k)


@pytest.mark.parametrize(("bounds", "K", "pos", "vel"), CASES)
def test_mode_insertion_gradient_at_t0(bounds, K, pos, vel):
    basis, _, _, phi_k, mem = make_problem(bounds, K, seed=5)
    n = bounds.shape[0]
    dyn = DoubleIntegrator(n)
    esac = ESAC(dyn, basis, dt=0.01)
    x0 = initial_state(bounds, pos, vel)
    rho0 = esac.plan(x0, mem, phi_k).rho0
    u = np.random.default_rng(6).uniform(-3, 3, size=n)
    dJ = float(rho0 @ (dyn.h(x0) @ (u - esac.u0)))
    J0 = inserted_cost(esac, x0, u, 0.0, 0, mem, phi_k)
    assert J0 == pytest.approx(esac.cost(esac.predict(x0), mem, phi_k), rel=1e-13)
    lams = EPS * esac.dt * 100  # 4e-3 .. 2.5e-4 of a 1e-2 step
    lams = lams[lams < esac.dt]
    quot = np.array([(inserted_cost(esac, x0, u, lam, 0, mem, phi_k) - J0) / lam for lam in lams])
    # the difference quotient converges to rho^T (f(x, u) - f(x, u0)) at first order in lam
    err = np.abs(quot - dJ)
    assert err[-1] < 1e-2 * max(1.0, abs(dJ))
    assert 0.8 < loglog_slope(lams, err) < 1.3, (quot, dJ)


def test_mode_insertion_gradient_inside_horizon_sac():
    # SAC mode exposes dJ/dlambda at every t_j; check one in the middle of the horizon
    basis, _, _, phi_k, mem = make_problem(B2, 8, seed=7)
    dyn = DoubleIntegrator(2)
    esac = ESAC(dyn, basis, ESACConfig(mode="sac"), dt=0.01)
    x0 = initial_state(B2, [0.35, 0.6], [0.2, 0.1])
    plan = esac.plan(x0, mem, phi_k)
    dJ_all = plan.extras["dJ_dlambda"]
    assert dJ_all.shape == (esac.N,)
    us = np.clip(np.array([1.5, -2.0]), -4, 4)
    for j in (0, 17, 53):
        # rho(t_j) from the stored adjoint: A_d^T lambda_{j+1}
        rho_j = esac._Ad.T @ plan.lam[j + 1]
        dJ = float(rho_j @ (dyn.h(plan.xs[j]) @ us))
        J0 = inserted_cost(esac, x0, us, 0.0, j, mem, phi_k)
        lams = np.array([4e-4, 2e-4, 1e-4, 5e-5])
        quot = np.array([(inserted_cost(esac, x0, us, lam, j, mem, phi_k) - J0) / lam for lam in lams])
        err = np.abs(quot - dJ)
        assert err[-1] < 1e-2 * max(1.0, abs(dJ)), (j, quot, dJ)
        assert 0.8 < loglog_slope(lams, err) < 1.3


# -- the action of eq. 12 ----------------------------------------------------------------------------------
def test_u_star_saturates():
    basis, _, _, phi_k, mem = make_problem(B2, 10, seed=8)
    dyn = DoubleIntegrator(2)
    x0 = initial_state(B2, [0.5, 0.45], [0.0, 0.0])
    uf = ESAC(dyn, basis, ESACConfig(u_max=1e12), dt=0.01).plan(x0, mem, phi_k).u_star
    for u_max in (0.5, 4.0):
        assert np.linalg.norm(uf) > u_max  # the paper's alpha_d = -555 saturates
        # box: clip each component
        u = ESAC(dyn, basis, ESACConfig(u_max=u_max, saturation="box"), dt=0.01).plan(x0, mem, phi_k).u_star
        assert np.all(np.abs(u) <= u_max + 1e-15)
        np.testing.assert_allclose(u, np.clip(uf, -u_max, u_max), atol=1e-12)
        # norm (default): same direction, length u_max
        u = ESAC(dyn, basis, ESACConfig(u_max=u_max), dt=0.01).plan(x0, mem, phi_k).u_star
        np.testing.assert_allclose(np.linalg.norm(u), u_max, rtol=1e-12)
        np.testing.assert_allclose(u, uf * u_max / np.linalg.norm(uf), atol=1e-12)


@pytest.mark.parametrize("R", [0.01, (0.01, 0.05)])
def test_action_formula_unsaturated(R):
    basis, _, _, phi_k, mem = make_problem(B2, 10, seed=9)
    dyn = DoubleIntegrator(2)
    esac = ESAC(dyn, basis, ESACConfig(u_max=1e12, R=R), dt=0.01)
    x0 = initial_state(B2, [0.3, 0.6], [0.1, 0.0])
    plan = esac.plan(x0, mem, phi_k)
    hr = dyn.h(x0).T @ plan.rho0
    Rm = np.diag(np.broadcast_to(np.asarray(R, float), (2,)))
    alpha = esac.config.alpha_d
    # (Lambda + R)^-1 h^T rho alpha_d with Lambda = h^T rho rho^T h, u0 = 0
    np.testing.assert_allclose(plan.u_star, np.linalg.solve(np.outer(hr, hr) + Rm, hr * alpha), rtol=1e-10)
    # the same by Sherman-Morrison: alpha_d R^-1 hr / (1 + hr^T R^-1 hr)
    Rinv_hr = hr / np.diag(Rm)
    np.testing.assert_allclose(plan.u_star, alpha * Rinv_hr / (1.0 + hr @ Rinv_hr), rtol=1e-10)
    # and the predicted sensitivity is alpha_d scaled by |hr|^2_{R^-1} / (1 + |hr|^2_{R^-1})
    assert hr @ plan.u_star == pytest.approx(alpha * (hr @ Rinv_hr) / (1 + hr @ Rinv_hr), rel=1e-10)
    # directly from action()
    np.testing.assert_allclose(esac.action(x0, plan.rho0), plan.u_star, rtol=1e-10)


def test_action_minimises_sac_objective_with_nonzero_u0():
    # u* is the stationary point of 1/2 (rho^T h (u - u0) - alpha_d)^2 + 1/2 u^T R u
    basis, *_ = make_problem(B2, 5, seed=10)
    dyn = DoubleIntegrator(2)
    esac = ESAC(dyn, basis, ESACConfig(u_max=1e12, R=(0.02, 0.07)), dt=0.01)
    esac.u0 = np.array([0.3, -0.8])
    rho = np.array([0.1, -0.2, 1.7, -0.9])
    x = np.zeros(4)
    u = esac.action(x, rho)
    hr = dyn.h(x).T @ rho
    grad = hr * (hr @ (u - esac.u0) - esac.config.alpha_d) + esac.R @ u
    np.testing.assert_allclose(grad, 0.0, atol=1e-10 * np.abs(hr).max() * abs(esac.config.alpha_d))


def test_action_single_integrator_shapes():
    basis, _, _, phi_k, mem = make_problem(B2, 6, seed=11)
    dyn = SingleIntegrator(2)
    esac = ESAC(dyn, basis, dt=0.01)
    ref = ESAC(dyn, basis, ESACConfig(fast=False), dt=0.01)
    x0 = np.array([0.4, 0.4])
    p, pr = esac.plan(x0, mem, phi_k), ref.plan(x0, mem, phi_k)
    assert p.u_star.shape == (2,)
    np.testing.assert_allclose(p.rho0, pr.rho0, atol=1e-9 * max(1.0, np.abs(pr.rho0).max()))
    assert np.all(np.abs(p.u_star) <= esac.config.u_max)


def test_barrier_values():
    basis = FourierBasis(B2R, 3)
    esac = ESAC(DoubleIntegrator(2), basis, ESACConfig(barrier_weight=100.0, barrier_margin=0.1), dt=0.01)
    p = np.array([[0.5, 0.6], [-0.5, 0.6], [1.6, 1.25], [-0.4, 0.1]])
    val, grad = esac.barrier(p)
    np.testing.assert_allclose(val, [0.0, 100 * 0.01, 100 * (0.2**2 + 0.15**2), 0.0], atol=1e-12)
    np.testing.assert_allclose(grad, [[0, 0], [-20.0, 0], [40.0, 30.0], [0, 0]], atol=1e-12)


def test_plan_rejects_non_finite_state():
    basis, _, _, phi_k, mem = make_problem(B2, 5, seed=12)
    esac = ESAC(DoubleIntegrator(2), basis, dt=0.01)
    for bad in ([np.nan, 0.5, 0.0, 0.0], [0.5, 0.5, np.inf, 0.0]):
        with pytest.raises(ValueError, match="non-finite"):
            esac.plan(np.array(bad), mem, phi_k)


# -- configuration -------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"T": 0.0}, "esac.T"),
        ({"T": -1.0}, "esac.T"),
        ({"alpha_d": 0.0}, "esac.alpha_d"),
        ({"alpha_d": 10.0}, "esac.alpha_d"),
        ({"u_max": 0.0}, "esac.u_max"),
        ({"u_max": -2.0}, "esac.u_max"),
        ({"mode": "greedy"}, "esac.mode"),
        ({"q": 0.0}, "esac.q"),
        ({"R": 0.0}, "esac.R"),
        ({"R": (0.01, -1.0)}, "esac.R"),
    ],
)
def test_config_validation(kwargs, key):
    with pytest.raises(ConfigError) as exc:
        ESACConfig(**kwargs)
    assert exc.value.key == key
    assert key in str(exc.value)


def test_config_defaults_are_the_papers():
    c = ESACConfig()
    assert (c.q, c.R, c.T, c.alpha_d) == (30.0, 0.01, 0.8, -555.0)
    assert c.horizon_points(0.01) == 80
    assert ESACConfig(T=0.5).horizon_points(0.02) == 25


@pytest.mark.parametrize("dt", [0.0, -0.01, 1.0, float("nan")])
def test_sampling_period_must_lie_in_the_horizon(dt):
    with pytest.raises(ConfigError) as exc:
        ESAC(DoubleIntegrator(2), FourierBasis(B2, 4), dt=dt)
    assert exc.value.key == "dt"


def test_run_config_no_longer_rewrites_esac():
    from ergoprobe.config import RunConfig, config_from_dict

    cfg = RunConfig(dt=0.02)
    assert cfg.esac == ESACConfig()  # the sampling period is the run's, passed to ESAC
    with pytest.raises(ConfigError) as exc:
        config_from_dict({"esac": {"dt": 0.02}}, source="run.toml")
    assert exc.value.key == "esac.dt"
    with pytest.raises(ConfigError) as exc:
        RunConfig(dt=1.0)
    assert exc.value.key == "dt"


# -- SAC mode --------------------------------------------------------------------------------------------------
def test_sac_mode_plan_and_act():
    basis, grid, dens, phi_k, mem = make_problem(B2, 8, seed=13)
    dyn = DoubleIntegrator(2)
    esac = ESAC(dyn, basis, ESACConfig(mode="sac"), dt=0.01)
    paper = ESAC(dyn, basis, dt=0.01)
    x0 = initial_state(B2, [0.2, 0.7], [0.1, -0.2])
    plan = esac.plan(x0, mem, phi_k)
    c = esac.config
    assert 0 <= plan.tau_index < esac.N
    assert 0 < plan.duration <= c.T / 4 + 1e-12
    assert np.all(np.isfinite(plan.u_star))
    assert np.all(np.abs(plan.u_star) <= c.u_max)
    assert int(np.argmin(plan.extras["J_tau"])) == plan.tau_index
    # at t0 the two modes agree on rho(t0) and on the action
    pp = paper.plan(x0, mem, phi_k)
    np.testing.assert_allclose(plan.rho0, pp.rho0, atol=1e-9 * np.abs(pp.rho0).max())

    obs = Observation(t=0.0, x=x0, memory=mem, phi_k=phi_k, grid=grid, target=dens)
    esac.reset()
    u = esac.act(obs)
    assert u.shape == (2,)
    assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= c.u_max)
    expected = plan.u_star if plan.tau_index == 0 else np.zeros(2)
    np.testing.assert_allclose(u, expected, atol=1e-12)
    # the paper mode's act is the plan's action
    np.testing.assert_allclose(paper.act(obs), pp.u_star, atol=1e-12)


def test_sac_mode_holds_scheduled_action():
    basis, grid, dens, phi_k, mem = make_problem(B2, 6, seed=14)
    dyn = DoubleIntegrator(2)
    esac = ESAC(dyn, basis, ESACConfig(mode="sac"), dt=0.01)
    x = initial_state(B2, [0.5, 0.3], [0.0, 0.0])
    esac.reset()
    t = 0.0
    for _ in range(30):
        obs = Observation(t=t, x=x, memory=mem, phi_k=phi_k, grid=grid, target=dens)
        u = esac.act(obs)
        assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= esac.config.u_max)
        mem.add(x[:2], esac.dt)
        x = dyn.step(x, u, esac.dt)
        t += esac.dt
    assert np.all(np.isfinite(x))
