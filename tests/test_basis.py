"""FourierBasis: orthonormality, h_k, Lambda_k, coefficients, reconstruction, separable helpers."""

import itertools

import numpy as np
import pytest

from ergoprobe.basis import FourierBasis, contract, outer_sum
from ergoprobe.errors import ConfigError
from ergoprobe.grid import Grid

BOUNDS_2D = [[-0.5, 1.5], [0.25, 1.0]]  # L = (2, 0.75): non-unit, non-square
BOUNDS_3D = [[0.0, 1.0], [-1.0, 0.5], [2.0, 2.6]]  # L = (1, 1.5, 0.6)


def taylor_slope(fun, x, d, grad_dir, eps=(4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4)):
    """Log-log slope of |f(x + e d) - f(x) - e g.d| against e; 2 for a correct gradient."""
    f0 = fun(x)
    eps = np.asarray(eps)
    rem = np.array([abs(fun(x + e * d) - f0 - e * grad_dir) for e in eps])
    return np.polyfit(np.log(eps), np.log(rem), 1)[0], rem


def naive_F(basis, x):
    """F_k(x) straight from the definition, one multi-index at a time."""
    x = np.atleast_2d(x)
    out = np.empty((x.shape[0], *basis.shape))
    for k in itertools.product(*[range(s) for s in basis.shape]):
        val = np.ones(x.shape[0])
        h2 = 1.0
        for i, ki in enumerate(k):
            L = basis.bounds[i, 1] - basis.bounds[i, 0]
            val = val * np.cos(ki * np.pi * (x[:, i] - basis.bounds[i, 0]) / L)
            h2 *= L if ki == 0 else L / 2
        out[(slice(None), *k)] = val / np.sqrt(h2)
    return out


def naive_grad_F(basis, x):
    x = np.atleast_2d(x)
    out = np.empty((x.shape[0], *basis.shape, basis.n))
    for k in itertools.product(*[range(s) for s in basis.shape]):
        h2 = 1.0
        cos, dcos = [], []
        for i, ki in enumerate(k):
            L = basis.bounds[i, 1] - basis.bounds[i, 0]
            w = ki * np.pi / L
            arg = w * (x[:, i] - basis.bounds[i, 0])
            cos.append(np.cos(arg))
            dcos.append(-w * np.sin(arg))
            h2 *= L if ki == 0 else L / 2
        for j in range(basis.n):
            val = np.ones(x.shape[0])
            for i in range(basis.n):
                val = val * (dcos[i] if i == j else cos[i])
            out[(slice(None), *k, j)] = val / np.sqrt(h2)
    return out


def random_points(rng, bounds, m):
    b = np.asarray(bounds, float)
    return b[:, 0] + rng.random((m, b.shape[0])) * (b[:, 1] - b[:, 0])


# -- orthonormality, h_k, Lambda_k ---------------------------------------------------------------
@pytest.mark.parametrize(
    ("bounds", "K", "cells"),
    [
        (BOUNDS_2D, (7, 5), (97, 61)),
        ([[0.0, 1.0], [0.0, 1.0]], 6, (50, 50)),
        (BOUNDS_3D, (4, 3, 5), (23, 19, 17)),
    ],
)
def test_orthonormal_on_fine_grid(bounds, K, cells):
    basis = FourierBasis(bounds, K)
    grid = Grid(np.asarray(bounds), cells)
    F = basis.F(grid.points).reshape(grid.size, -1)  # (cells, #k)
    gram = F.T @ F * grid.cell_volume
    # the midpoint rule is exact for cos products with k < N (DCT-II orthogonality)
    np.testing.assert_allclose(gram, np.eye(basis.size), atol=1e-11)


def test_h_k_values_2d():
    basis = FourierBasis([[0.0, 2.0], [1.0, 4.0]], 3)  # L = (2, 3)
    expected = np.sqrt(
        np.array(
            [
                [2 * 3, 2 * 1.5, 2 * 1.5],
                [1 * 3, 1 * 1.5, 1 * 1.5],
                [1 * 3, 1 * 1.5, 1 * 1.5],
            ]
        )
    )
    np.testing.assert_allclose(basis.h_k, expected, rtol=1e-14)


def test_h_k_values_3d():
    basis = FourierBasis(BOUNDS_3D, (2, 3, 2))
    L = np.array([1.0, 1.5, 0.6])
    for k in itertools.product(range(2), range(3), range(2)):
        h2 = np.prod([L[i] if k[i] == 0 else L[i] / 2 for i in range(3)])
        assert basis.h_k[k] == pytest.approx(np.sqrt(h2), rel=1e-14)


def test_lambda_k_values():
    b2 = FourierBasis(BOUNDS_2D, 4)
    assert b2.Lambda_k[0, 0] == pytest.approx(1.0)
    assert b2.Lambda_k[1, 2] == pytest.approx(6.0**-1.5, rel=1e-14)
    assert b2.Lambda_k[3, 3] == pytest.approx(19.0**-1.5, rel=1e-14)
    assert b2.Lambda_k[2, 1] == b2.Lambda_k[1, 2]
    b3 = FourierBasis(BOUNDS_3D, 4)
    assert b3.Lambda_k[1, 2, 3] == pytest.approx(15.0**-2.0, rel=1e-14)
    assert b3.Lambda_k[0, 0, 1] == pytest.approx(0.25, rel=1e-14)
    # the weights depend only on k, not on the box
    np.testing.assert_array_equal(FourierBasis([[0, 1], [0, 1]], 4).Lambda_k, b2.Lambda_k)


def test_k_grid_and_size():
    basis = FourierBasis(BOUNDS_3D, (2, 3, 4))
    assert basis.shape == (2, 3, 4)
    assert basis.size == 24
    assert basis.k.shape == (2, 3, 4, 3)
    np.testing.assert_array_equal(basis.k[1, 2, 3], [1, 2, 3])


@pytest.mark.parametrize("K", [0, (3,), (3, 0), (2, 2, 2)])
def test_bad_K_raises(K):
    with pytest.raises(ConfigError):
        FourierBasis(BOUNDS_2D, K)


# -- coefficients and reconstruction ---------------------------------------------------------------
@pytest.mark.parametrize(
    ("bounds", "K", "cells"),
    [(BOUNDS_2D, (9, 6), (400, 150)), (BOUNDS_3D, (5, 4, 3), (100, 150, 60))],
)
def test_coefficients_of_narrow_gaussian(bounds, K, cells):
    b = np.asarray(bounds, float)
    L = b[:, 1] - b[:, 0]
    sigma = 0.05
    mu = b[:, 0] + 0.5 * L
    basis = FourierBasis(b, K)
    grid = Grid(b, cells)
    pts = grid.points
    dens = np.prod(np.exp(-0.5 * ((pts - mu) / sigma) ** 2) / (np.sqrt(2 * np.pi) * sigma), axis=1)
    phi = basis.coefficients(dens.reshape(grid.shape), grid)
    k = basis.k.astype(float)
    w = k * np.pi / L
    closed = np.prod(np.cos(w * (mu - b[:, 0])) * np.exp(-0.5 * (w * sigma) ** 2), axis=-1) / basis.h_k
    np.testing.assert_allclose(phi, closed, atol=1e-8 * np.abs(closed).max())
    # the mean of F_0 is 1/sqrt(volume) for a unit-mass density
    assert phi.flat[0] == pytest.approx(1.0 / np.sqrt(np.prod(L)), rel=1e-8)


def test_coefficients_shape_mismatch_raises():
    basis = FourierBasis(BOUNDS_2D, 4)
    grid = Grid(np.asarray(BOUNDS_2D), (10, 12))
    with pytest.raises(ValueError):
        basis.coefficients(np.ones((12, 10)), grid)


def test_reconstruct_in_span_is_exact():
    b = np.asarray(BOUNDS_2D)
    L = b[:, 1] - b[:, 0]
    grid = Grid(b, (64, 40))
    x, y = (grid.points - b[:, 0]).T
    dens = 1.0 + 0.3 * np.cos(np.pi * x / L[0]) * np.cos(2 * np.pi * y / L[1]) - 0.2 * np.cos(3 * np.pi * x / L[0])
    dens = dens.reshape(grid.shape)
    basis = FourierBasis(b, 5)
    c = basis.coefficients(dens, grid)
    np.testing.assert_allclose(basis.reconstruct(c, grid), dens, atol=1e-12)
    # exactly four non-zero coefficients with the known values
    V = np.prod(L)
    expected = np.zeros(basis.shape)
    expected[0, 0] = V / basis.h_k[0, 0]
    expected[1, 2] = 0.3 * V / 4 / basis.h_k[1, 2]
    expected[3, 0] = -0.2 * V / 2 / basis.h_k[3, 0]
    np.testing.assert_allclose(c, expected, atol=1e-12)


@pytest.mark.parametrize("bounds", [BOUNDS_2D, BOUNDS_3D])
def test_reconstruct_smooth_density(bounds):
    b = np.asarray(bounds, float)
    L = b[:, 1] - b[:, 0]
    ncell = (80, 60) if len(L) == 2 else (40, 36, 30)
    grid = Grid(b, ncell)
    # analytic and even about every wall, so its cosine series converges fast
    u = np.cos(np.pi * (grid.points - b[:, 0]) / L)
    dens = np.exp(0.8 * np.prod(u, axis=1) + 0.5 * u[:, 0]).reshape(grid.shape)
    basis = FourierBasis(b, 14)
    rec = basis.reconstruct(basis.coefficients(dens, grid), grid)
    err = np.abs(rec - dens).max() / dens.max()
    assert err < 1e-4
    # too few coefficients cannot represent it: the test can tell
    coarse = FourierBasis(b, 3)
    err3 = np.abs(coarse.reconstruct(coarse.coefficients(dens, grid), grid) - dens).max() / dens.max()
    assert err3 > 1e-2


def test_reconstruct_on_other_grid_matches_F():
    rng = np.random.default_rng(3)
    b = np.asarray(BOUNDS_2D)
    basis = FourierBasis(b, (6, 4))
    c = rng.normal(size=basis.shape)
    grid = Grid(b, (13, 7))
    via_F = np.einsum("mab,ab->m", basis.F(grid.points), c).reshape(grid.shape)
    np.testing.assert_allclose(basis.reconstruct(c, grid), via_F, atol=1e-12)


# -- separable helpers against naive forms ----------------------------------------------------------
@pytest.mark.parametrize(("bounds", "K"), [(BOUNDS_2D, (6, 4)), (BOUNDS_3D, (3, 4, 5)), ([[0.0, 2.0]], 7)])
def test_F_and_grad_F_match_naive(bounds, K):
    rng = np.random.default_rng(11)
    basis = FourierBasis(bounds, K)
    x = random_points(rng, bounds, 17)
    np.testing.assert_allclose(basis.F(x), naive_F(basis, x), atol=1e-13)
    np.testing.assert_allclose(basis.grad_F(x), naive_grad_F(basis, x), atol=1e-12)


@pytest.mark.parametrize(("bounds", "K"), [(BOUNDS_2D, (6, 4)), (BOUNDS_3D, (3, 4, 5)), ([[0.0, 2.0]], 7)])
def test_sum_F_and_grad_dot_match_einsum(bounds, K):
    rng = np.random.default_rng(12)
    basis = FourierBasis(bounds, K)
    x = random_points(rng, bounds, 33)
    w = rng.random(33)
    F = basis.F(x)
    np.testing.assert_allclose(basis.sum_F(x), F.sum(axis=0), atol=1e-12)
    np.testing.assert_allclose(basis.sum_F(x, w), np.tensordot(w, F, axes=1), atol=1e-12)
    W = rng.normal(size=basis.shape)
    gF = basis.grad_F(x)
    naive = np.einsum("mki,k->mi", gF.reshape(33, -1, basis.n), W.ravel())
    np.testing.assert_allclose(basis.grad_dot(x, W), naive, atol=1e-11)


def test_contract_and_outer_sum_generic():
    rng = np.random.default_rng(5)
    shapes = (3, 4, 2)
    tables = [rng.normal(size=(6, s)) for s in shapes]
    W = rng.normal(size=shapes)
    naive = np.einsum("ta,tb,tc,abc->t", *tables, W)
    np.testing.assert_allclose(contract(tables, W), naive, atol=1e-12)
    w = rng.random(6)
    np.testing.assert_allclose(outer_sum(tables, w), np.einsum("t,ta,tb,tc->abc", w, *tables), atol=1e-12)
    np.testing.assert_allclose(outer_sum(tables[:1]), tables[0].sum(0), atol=1e-12)


@pytest.mark.parametrize(("bounds", "K"), [(BOUNDS_2D, (8, 6)), (BOUNDS_3D, (4, 5, 3))])
def test_grad_F_finite_differences(bounds, K):
    rng = np.random.default_rng(21)
    basis = FourierBasis(bounds, K)
    x = random_points(rng, bounds, 5)
    W = rng.normal(size=basis.shape)
    n = basis.n

    # central differences, component by component
    g = basis.grad_F(x)
    eps = 1e-6
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        fd = (basis.F(x + e) - basis.F(x - e)) / (2 * eps)
        np.testing.assert_allclose(g[..., i], fd, atol=1e-6 * np.abs(g).max())

    # Taylor slope of a scalar functional s(x) = sum_k W_k F_k(x) at each point
    for m in range(x.shape[0]):
        d = rng.normal(size=n)
        d /= np.linalg.norm(d)

        def s(p):
            return float(np.sum(W * basis.F(p[None])[0]))

        gd = float(basis.grad_dot(x[m][None], W)[0] @ d)
        slope, rem = taylor_slope(s, x[m], d, gd)
        assert 1.8 < slope < 2.2, (slope, rem)
        # a wrong gradient gives slope ~1: the check can fail
        bad, _ = taylor_slope(s, x[m], d, -gd - np.copysign(1.0, gd))  # sign error
        assert bad < 1.5
