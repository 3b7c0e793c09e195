"""The fast paths of the 3D loop against their straightforward references: the one-pass hole
filling against scipy's ``binary_fill_holes``, the target's in-place arithmetic against the
formula written out, the Platt fit and posterior against Lin et al.'s steps as first written,
eSAC's shared 3D gradient against three separate contractions, the cos-only tables."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import binary_fill_holes, distance_transform_edt

from ergoprobe.basis import FourierBasis, contract
from ergoprobe.control.esac import _grad_3d
from ergoprobe.estimate.base import fill_holes, normalize_density, shape_mask
from ergoprobe.estimate.platt import platt_fit, platt_proba
from ergoprobe.estimate.target import TargetConfig, posterior_target
from ergoprobe.grid import Grid


@pytest.mark.parametrize("shape", [(40, 37), (17, 19, 15), (1, 6, 5)])
@pytest.mark.parametrize("density", [0.3, 0.55, 0.8])
def test_fill_holes_equals_binary_fill_holes(shape, density):
    rng = np.random.default_rng(int(density * 100) + len(shape))
    for _ in range(5):
        m = rng.random(shape) < density
        np.testing.assert_array_equal(fill_holes(m), binary_fill_holes(m))
    full = np.ones(shape, dtype=bool)
    np.testing.assert_array_equal(fill_holes(full), full)
    ring = np.zeros((7, 7, 7), dtype=bool)
    ring[1:6, 1:6, 1:6] = True
    ring[3, 3, 3] = False  # an enclosed hole
    assert fill_holes(ring)[3, 3, 3] and shape_mask(ring.astype(float), 0.5)[3, 3, 3]


def _target_reference(P, solid, grid, cfg, contacts):
    """posterior_target as first written: whole-grid temporaries, depth zero outside the box."""
    score = np.clip(P, 0.0, 1.0)
    score = score / (1.0 + contacts / cfg.novelty)
    depth = np.zeros(grid.shape)
    idx = np.nonzero(solid)
    box = tuple(slice(max(0, i.min() - 1), min(n, i.max() + 2)) for i, n in zip(idx, grid.shape, strict=True))
    depth[box] = distance_transform_edt(solid[box], sampling=grid.spacing)
    score = score * np.exp(-((depth / cfg.band) ** 2))
    Phi = normalize_density(score, grid)
    return (1.0 - cfg.uniform) * Phi + cfg.uniform / (grid.size * grid.cell_volume)


def test_target_in_place_equals_the_formula():
    rng = np.random.default_rng(3)
    g = Grid(np.array([[0.0, 1.0]] * 3), (20, 18, 16))
    x = g.points.reshape(*g.shape, 3)
    d = np.hypot(np.hypot(x[..., 0] - 0.5, x[..., 1] - 0.5) - 0.25, x[..., 2] - 0.5) - 0.1
    P = 1.0 / (1.0 + np.exp(d / 0.05)) + 0.02 * rng.standard_normal(g.shape)  # outside [0, 1] too
    solid, rho = P >= 0.5, 30.0 * rng.random(g.shape)
    cfg = TargetConfig()
    np.testing.assert_array_equal(posterior_target(P, solid, g, cfg, rho), _target_reference(P, solid, g, cfg, rho))


def _platt_reference(f, y, w, init):
    """platt_fit as first written (Lin, Lin & Weng's Newton steps, one operation at a time)."""
    pos = y == 1
    n_pos, n_neg = float(w[pos].sum()), float(w[~pos].sum())
    t = np.where(pos, (n_pos + 1.0) / (n_pos + 2.0), 1.0 / (n_neg + 2.0))
    A, B = init if init is not None else (0.0, float(np.log((n_neg + 1.0) / (n_pos + 1.0))))

    def objective(A, B):
        z = f * A + B
        return float(np.sum(w * (t * z + np.maximum(-z, 0.0) + np.log1p(np.exp(-np.abs(z))))))

    fval = objective(A, B)
    for _ in range(100):
        fApB = f * A + B
        e = np.exp(-np.abs(fApB))
        p = np.where(fApB >= 0, e / (1.0 + e), 1.0 / (1.0 + e))
        d2, d1 = w * p * (1.0 - p), w * (t - p)
        h11, h22, h21 = float(np.sum(f * f * d2)) + 1e-12, float(np.sum(d2)) + 1e-12, float(np.sum(f * d2))
        g1, g2 = float(np.sum(f * d1)), float(np.sum(d1))
        if max(abs(g1), abs(g2)) < 1e-10 * max(1.0, n_pos + n_neg):
            break
        det = h11 * h22 - h21 * h21
        dA, dB = -(h22 * g1 - h21 * g2) / det, -(-h21 * g1 + h11 * g2) / det
        step = 1.0
        while step >= 1e-10:
            nf = objective(A + step * dA, B + step * dB)
            if nf < fval + 1e-4 * step * (g1 * dA + g2 * dB):
                A, B, fval = A + step * dA, B + step * dB, nf
                break
            step /= 2.0
        else:
            break
    return A, B


@pytest.mark.parametrize("init", [None, (-3.0, 0.4)])
def test_platt_fit_equals_the_reference_steps(init):
    rng = np.random.default_rng(5)
    f = rng.uniform(-3, 3, 900)
    y = (rng.random(900) < 1.0 / (1.0 + np.exp(-2.0 * f + 0.3))).astype(np.int8)
    w = rng.integers(1, 6, 900).astype(float)
    assert platt_fit(f, y, w, init=init) == pytest.approx(_platt_reference(f, y, w, init), rel=1e-9, abs=1e-12)


def test_platt_proba_equals_the_two_branch_formula():
    f = np.concatenate([np.linspace(-800, 800, 2001), [0.0, 1e-300, -1e-300]])
    for A, B in ((-5.1, -0.9), (2.0, 0.3)):
        z = A * f + B
        e = np.exp(-np.abs(z))
        ref = np.where(z >= 0, e / (1.0 + e), 1.0 / (1.0 + e))
        np.testing.assert_allclose(platt_proba(f, A, B), ref, rtol=1e-14, atol=1e-300)


def test_esac_3d_gradient_equals_three_contractions():
    rng = np.random.default_rng(2)
    K = (8, 7, 6)
    tabs = [rng.standard_normal((80, k)) for k in K]
    dtabs = [rng.standard_normal((80, k)) for k in K]
    W = rng.standard_normal(K)
    ref = np.stack([contract([dtabs[j] if j == i else tabs[j] for j in range(3)], W) for i in range(3)], 1)
    np.testing.assert_allclose(_grad_3d(tabs, dtabs, W), ref, rtol=1e-12, atol=1e-12)


def test_cos_tables_are_the_cos_half_of_tables():
    basis = FourierBasis(np.array([[0.0, 1.0], [-1.0, 2.0], [0.5, 1.5]]), (8, 5, 6))
    x = np.random.default_rng(4).random((9, 3))
    for c, ref in zip(basis.cos_tables(x), basis.tables(x)[0], strict=True):
        np.testing.assert_array_equal(c, ref)
