"""Dynamics: exact steps, Van Loan discretisation, the protocol pieces, validation."""

import numpy as np
import pytest

from ergoprobe.dynamics import (
    ControlAffine,
    DoubleIntegrator,
    LinearDynamics,
    SingleIntegrator,
    f,
    make_dynamics,
    rk4_step,
)
from ergoprobe.errors import ConfigError


@pytest.mark.parametrize("n", [2, 3])
def test_double_integrator_constant_control_closed_form(n):
    rng = np.random.default_rng(n)
    dyn = DoubleIntegrator(n)
    p0, v0, u = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
    x = np.concatenate([p0, v0])
    dt, steps = 0.01, 500
    for j in range(1, steps + 1):
        x = dyn.step(x, u, dt)
        t = j * dt
        if j % 50 == 0:
            np.testing.assert_allclose(x[:n], p0 + v0 * t + 0.5 * u * t * t, atol=1e-11)
            np.testing.assert_allclose(x[n:], v0 + u * t, atol=1e-12)


@pytest.mark.parametrize("n", [2, 3])
def test_double_integrator_step_equals_van_loan(n):
    rng = np.random.default_rng(10 + n)
    dyn = DoubleIntegrator(n)
    ref = LinearDynamics(dyn.F, dyn.G, n_pos=n)  # generic Van Loan stepping
    for dt in (0.01, 0.037, 0.5):
        Ad, Bd = dyn.discretize(dt)
        eye = np.eye(n)
        np.testing.assert_allclose(Ad, np.block([[eye, dt * eye], [0 * eye, eye]]), atol=1e-12)
        np.testing.assert_allclose(Bd, np.vstack([0.5 * dt * dt * eye, dt * eye]), atol=1e-12)
        x = rng.normal(size=2 * n)
        y = x.copy()
        for _ in range(200):
            u = rng.normal(size=n)
            x = dyn.step(x, u, dt)
            y = ref.step(y, u, dt)
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)


def test_double_integrator_piecewise_exact_against_integral():
    # two holds of different lengths compose to the exact solution
    dyn = DoubleIntegrator(2)
    x0 = np.array([0.1, 0.2, -0.3, 0.4])
    u1, u2 = np.array([1.0, -2.0]), np.array([-0.5, 0.25])
    t1, t2 = 0.3, 0.45
    x = dyn.step(dyn.step(x0, u1, t1), u2, t2)
    p1 = x0[:2] + x0[2:] * t1 + 0.5 * u1 * t1**2
    v1 = x0[2:] + u1 * t1
    np.testing.assert_allclose(x[:2], p1 + v1 * t2 + 0.5 * u2 * t2**2, atol=1e-14)
    np.testing.assert_allclose(x[2:], v1 + u2 * t2, atol=1e-14)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_double_integrator_structure(n):
    dyn = DoubleIntegrator(n)
    assert (dyn.n_x, dyn.n_u, dyn.n_pos) == (2 * n, n, n)
    assert isinstance(dyn, ControlAffine)
    x = np.arange(2 * n, dtype=float)
    u = -np.arange(n, dtype=float) - 1
    np.testing.assert_allclose(f(dyn, x, u), np.concatenate([x[n:], u]))
    np.testing.assert_allclose(dyn.A(x, u), dyn.F)
    np.testing.assert_allclose(dyn.h(x), np.vstack([np.zeros((n, n)), np.eye(n)]))
    # RK4 is exact for this nilpotent linear system with constant u
    np.testing.assert_allclose(rk4_step(dyn, x, u, 0.2), dyn.step(x, u, 0.2), atol=1e-14)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_single_integrator(n):
    rng = np.random.default_rng(20 + n)
    dyn = SingleIntegrator(n)
    assert (dyn.n_x, dyn.n_u, dyn.n_pos) == (n, n, n)
    x = rng.normal(size=n)
    u = rng.normal(size=n)
    np.testing.assert_allclose(dyn.step(x, u, 0.25), x + 0.25 * u, atol=1e-15)
    Ad, Bd = dyn.discretize(0.25)
    np.testing.assert_allclose(Ad, np.eye(n), atol=1e-14)
    np.testing.assert_allclose(Bd, 0.25 * np.eye(n), atol=1e-14)
    np.testing.assert_allclose(LinearDynamics.step(dyn, x, u, 0.25), x + 0.25 * u, atol=1e-14)
    np.testing.assert_allclose(f(dyn, x, u), u)


def test_linear_dynamics_van_loan_nontrivial():
    # damped oscillator: compare Van Loan with the closed form of a constant-input response
    w, z = 2.0, 0.3
    F = np.array([[0.0, 1.0], [-(w**2), -2 * z * w]])
    G = np.array([[0.0], [1.0]])
    dyn = LinearDynamics(F, G, n_pos=1)
    dt = 0.1
    Ad, Bd = dyn.discretize(dt)
    # x(dt) = e^{F dt} x0 + F^{-1} (e^{F dt} - I) G u
    from scipy.linalg import expm

    E = expm(F * dt)
    np.testing.assert_allclose(Ad, E, atol=1e-13)
    np.testing.assert_allclose(Bd, np.linalg.solve(F, (E - np.eye(2)) @ G), atol=1e-13)
    # the cache returns the same arrays
    assert dyn.discretize(dt)[0] is Ad
    x0, u = np.array([1.0, 0.0]), np.array([0.5])
    x = x0
    for _ in range(10):
        x = dyn.step(x, u, dt)
    x_ref = x0
    for _ in range(1000):
        x_ref = rk4_step(dyn, x_ref, u, dt / 100)
    np.testing.assert_allclose(x, x_ref, atol=1e-10)


@pytest.mark.parametrize("cls", [DoubleIntegrator, SingleIntegrator])
@pytest.mark.parametrize("n", [0, 4, -1])
def test_bad_dimension_raises(cls, n):
    with pytest.raises(ConfigError, match="dimension"):
        cls(n)


def test_make_dynamics():
    assert isinstance(make_dynamics("double_integrator", 3), DoubleIntegrator)
    assert make_dynamics("single_integrator", 2).n_x == 2
    with pytest.raises(ConfigError, match="unicycle"):
        make_dynamics("unicycle", 2)
