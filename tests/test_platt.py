"""Platt scaling (paper eq. 12): recovery of a known sigmoid, weights, numerical stability."""

import warnings

import numpy as np
import pytest

from ergoprobe.estimate.platt import platt_fit, platt_proba


def sigmoid_labels(rng, m, A, B, spread=3.0):
    f = rng.uniform(-spread, spread, size=m)
    p = 1.0 / (1.0 + np.exp(A * f + B))
    y = (rng.random(m) < p).astype(int)
    return f, y


@pytest.mark.parametrize(("A", "B"), [(-2.0, 0.5), (-0.7, -0.3), (-5.0, 1.0)])
def test_recovers_known_sigmoid(A, B):
    rng = np.random.default_rng(0)
    f, y = sigmoid_labels(rng, 40_000, A, B)
    Ah, Bh = platt_fit(f, y)
    # standard errors at this size are ~0.01-0.05; allow about 4 of them
    assert Ah == pytest.approx(A, abs=0.06 + 0.03 * abs(A))
    assert Bh == pytest.approx(B, abs=0.06)


def test_fit_is_a_stationary_point_of_the_smoothed_likelihood():
    rng = np.random.default_rng(1)
    f, y = sigmoid_labels(rng, 3000, -1.5, 0.2)
    A, B = platt_fit(f, y)
    n_pos, n_neg = y.sum(), (1 - y).sum()
    t = np.where(y == 1, (n_pos + 1) / (n_pos + 2), 1 / (n_neg + 2))
    p = platt_proba(f, A, B)
    # d/dA and d/dB of sum [t z + log(1 + e^-z)], z = A f + B
    np.testing.assert_allclose([np.sum(f * (t - p)), np.sum(t - p)], 0.0, atol=1e-6)

    def nll(a, b):
        z = a * f + b
        return float(np.sum(t * z + np.logaddexp(0.0, -z)))

    base = nll(A, B)
    for dA, dB in ((1e-3, 0), (-1e-3, 0), (0, 1e-3), (0, -1e-3), (1e-3, -1e-3)):
        assert nll(A + dA, B + dB) > base


def test_weights_equal_duplicated_samples():
    rng = np.random.default_rng(2)
    f, y = sigmoid_labels(rng, 500, -1.2, 0.4)
    w = rng.integers(1, 5, size=500)
    A_w, B_w = platt_fit(f, y, w=w.astype(float))
    A_d, B_d = platt_fit(np.repeat(f, w), np.repeat(y, w))
    assert A_w == pytest.approx(A_d, abs=1e-7)
    assert B_w == pytest.approx(B_d, abs=1e-7)
    # and differ from the unweighted fit
    A_u, _ = platt_fit(f, y)
    assert abs(A_u - A_w) > 1e-4


def test_zero_weight_drops_a_sample():
    rng = np.random.default_rng(3)
    f, y = sigmoid_labels(rng, 400, -1.0, 0.0)
    w = np.ones(400)
    w[:50] = 0.0
    A_w, B_w = platt_fit(f, y, w=w)
    A_s, B_s = platt_fit(f[50:], y[50:])
    assert A_w == pytest.approx(A_s, abs=1e-7)
    assert B_w == pytest.approx(B_s, abs=1e-7)


def test_warm_start_reaches_the_same_fit():
    rng = np.random.default_rng(4)
    f, y = sigmoid_labels(rng, 2000, -2.5, 0.8)
    A, B = platt_fit(f, y)
    A2, B2 = platt_fit(f, y, init=(-0.5, -1.0))
    assert A2 == pytest.approx(A, abs=1e-6)
    assert B2 == pytest.approx(B, abs=1e-6)


def test_separable_data_stays_finite():
    f = np.concatenate([np.full(100, -1000.0), np.full(100, 1000.0)])
    y = np.concatenate([np.zeros(100), np.ones(100)]).astype(int)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        A, B = platt_fit(f, y)
        p = platt_proba(f, A, B)
    assert np.isfinite(A) and np.isfinite(B) and A < 0
    assert np.all(p[:100] < 0.05) and np.all(p[100:] > 0.95)


def test_proba_values_and_stability():
    f = np.array([-1e6, -800.0, -1.0, 0.0, 1.0, 800.0, 1e6])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warnings
        p = platt_proba(f, -1.0, 0.0)
        q = platt_proba(f, 2.0, 1.0)
    assert np.all(np.isfinite(p)) and np.all((p >= 0) & (p <= 1))
    np.testing.assert_allclose(p[[0, 1]], 0.0, atol=1e-300)
    np.testing.assert_allclose(p[[5, 6]], 1.0, atol=0)
    np.testing.assert_allclose(p[2:5], 1.0 / (1.0 + np.exp(-f[2:5])), rtol=1e-15)
    assert p[3] == 0.5
    np.testing.assert_allclose(q[2:5], 1.0 / (1.0 + np.exp(2.0 * f[2:5] + 1.0)), rtol=1e-15)
    # symmetry P(z) + P(-z) = 1, and the tail keeps relative precision
    z = np.linspace(-40, 40, 81)
    np.testing.assert_allclose(platt_proba(z, 1.0, 0.0) + platt_proba(-z, 1.0, 0.0), 1.0, atol=1e-15)
    assert platt_proba(np.array([30.0]), 1.0, 0.0)[0] == pytest.approx(np.exp(-30.0), rel=1e-12)
