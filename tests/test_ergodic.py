"""ErgodicMemory running sums and the ergodic metric of eq. 2."""

import itertools

import numpy as np
import pytest

from ergoprobe.basis import FourierBasis
from ergoprobe.ergodic import ErgodicMemory, ergodic_metric
from ergoprobe.grid import Grid

BOUNDS = np.array([[0.0, 1.5], [-0.5, 0.5]])  # L = (1.5, 1)


def test_running_sum_equals_batch_sum():
    rng = np.random.default_rng(0)
    basis = FourierBasis(BOUNDS, (6, 5))
    x = BOUNDS[:, 0] + rng.random((200, 2)) * (BOUNDS[:, 1] - BOUNDS[:, 0])
    dt = 0.01
    one = ErgodicMemory(basis)
    for p in x:
        one.add(p, dt)
    batch = ErgodicMemory(basis)
    batch.add(x[:77], dt)
    batch.add(x[77:], dt)
    direct = basis.F(x).sum(axis=0) * dt
    np.testing.assert_allclose(one.S, direct, atol=1e-12)
    np.testing.assert_allclose(batch.S, direct, atol=1e-12)
    assert one.t == pytest.approx(200 * dt, rel=1e-12)
    assert batch.t == pytest.approx(200 * dt, rel=1e-12)
    np.testing.assert_allclose(one.c_k, basis.F(x).mean(axis=0), atol=1e-12)


def test_running_sum_with_unequal_steps():
    rng = np.random.default_rng(1)
    basis = FourierBasis(BOUNDS, 4)
    x = BOUNDS[:, 0] + rng.random((30, 2)) * (BOUNDS[:, 1] - BOUNDS[:, 0])
    dts = rng.uniform(0.001, 0.05, size=30)
    mem = ErgodicMemory(basis)
    for p, dt in zip(x, dts, strict=True):
        mem.add(p, dt)
    F = basis.F(x)
    np.testing.assert_allclose(mem.S, np.tensordot(dts, F, axes=1), atol=1e-12)
    assert mem.t == pytest.approx(dts.sum(), rel=1e-12)
    np.testing.assert_allclose(mem.c_k, np.tensordot(dts, F, axes=1) / dts.sum(), atol=1e-12)


def test_empty_memory_reset_and_copy():
    basis = FourierBasis(BOUNDS, 3)
    mem = ErgodicMemory(basis)
    np.testing.assert_array_equal(mem.c_k, np.zeros((3, 3)))
    mem.add(np.array([0.2, 0.1]), 0.1)
    cp = mem.copy()
    mem.add(np.array([1.0, -0.3]), 0.1)
    assert cp.t == pytest.approx(0.1)
    np.testing.assert_allclose(cp.S, basis.F(np.array([[0.2, 0.1]]))[0] * 0.1, atol=1e-14)
    assert not np.allclose(cp.S, mem.S)
    mem.reset()
    assert mem.t == 0.0
    np.testing.assert_array_equal(mem.S, 0.0)


def test_ergodic_metric_formula():
    rng = np.random.default_rng(2)
    basis = FourierBasis(np.array([[0.0, 1.0], [0.0, 2.0], [0.0, 1.0]]), (3, 4, 2))
    c = rng.normal(size=basis.shape)
    phi = rng.normal(size=basis.shape)
    expected = 0.0
    for k in itertools.product(range(3), range(4), range(2)):
        k2 = k[0] ** 2 + k[1] ** 2 + k[2] ** 2
        expected += (1.0 + k2) ** -2.0 * (c[k] - phi[k]) ** 2
    assert ergodic_metric(c, phi, basis.Lambda_k) == pytest.approx(expected, rel=1e-13)
    assert ergodic_metric(phi, phi, basis.Lambda_k) == 0.0


def test_metric_zero_when_statistics_match():
    rng = np.random.default_rng(3)
    basis = FourierBasis(BOUNDS, 5)
    mem = ErgodicMemory(basis)
    mem.add(BOUNDS[:, 0] + rng.random((50, 2)) * (BOUNDS[:, 1] - BOUNDS[:, 0]), 0.02)
    assert mem.metric(mem.c_k.copy()) == 0.0
    other = mem.c_k.copy()
    other[1, 2] += 0.1
    assert mem.metric(other) == pytest.approx(0.01 * 6.0**-1.5, rel=1e-12)  # Lambda_(1,2) = (1 + 1 + 4)^(-3/2)


def _sample_density(rng, m, a):
    """Rejection samples of d(x) proportional to 1 + a cos(pi x~) cos(pi y~) + (a/2) cos(2 pi x~) on BOUNDS."""
    L = BOUNDS[:, 1] - BOUNDS[:, 0]
    out = []
    n = 0
    bound = 1.0 + 1.5 * abs(a)
    while n < m:
        x = BOUNDS[:, 0] + rng.random((2 * m, 2)) * L
        u = (x - BOUNDS[:, 0]) / L
        d = 1.0 + a * np.cos(np.pi * u[:, 0]) * np.cos(np.pi * u[:, 1]) + 0.5 * a * np.cos(2 * np.pi * u[:, 0])
        keep = x[rng.random(2 * m) * bound < d]
        out.append(keep)
        n += len(keep)
    return np.concatenate(out)[:m]


def test_metric_of_iid_samples_tends_to_zero():
    rng = np.random.default_rng(4)
    basis = FourierBasis(BOUNDS, 8)
    grid = Grid(BOUNDS, (96, 64))
    a = 0.6
    u = (grid.points - BOUNDS[:, 0]) / (BOUNDS[:, 1] - BOUNDS[:, 0])
    dens = 1.0 + a * np.cos(np.pi * u[:, 0]) * np.cos(np.pi * u[:, 1]) + 0.5 * a * np.cos(2 * np.pi * u[:, 0])
    dens = dens / (dens.sum() * grid.cell_volume)
    phi_k = basis.coefficients(dens.reshape(grid.shape), grid)

    x = _sample_density(rng, 200_000, a)
    Fx = basis.F(x)
    # expected metric of m i.i.d. samples: sum_k Lambda_k Var(F_k(X)) / m
    var = Fx.var(axis=0)
    metrics = []
    for m in (100, 1000, 10_000, 200_000):
        mem = ErgodicMemory(basis)
        mem.add(x[:m], 0.01)
        E = mem.metric(phi_k)
        metrics.append(E)
        expected = float(np.sum(basis.Lambda_k * var)) / m
        # one realisation of a sum of many chi-square terms: within a factor 3 of its mean
        assert expected / 3 < E < 3 * expected, (m, E, expected)
    assert metrics[0] > metrics[1] > metrics[2] > metrics[3]
    assert metrics[-1] < 1e-4
    # the wrong target is far from the samples, whatever their number
    wrong = phi_k.copy()
    wrong[1, 1] = -wrong[1, 1]
    mem = ErgodicMemory(basis)
    mem.add(x, 0.01)
    assert mem.metric(wrong) > 100 * metrics[-1]
