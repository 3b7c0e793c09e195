"""The 3D update of the fast SVM: the feature map on the sampled cells against the
straightforward one on the whole grid (the same products, the same iterates), and the short
streaming update against the converged fit."""

from __future__ import annotations

import numpy as np
import pytest

from ergoprobe.config import RunConfig
from ergoprobe.errors import ConfigError
from ergoprobe.estimate import EstimatorConfig, FastSVM
from ergoprobe.estimate.svm import GridOperator, SampledOperator
from ergoprobe.grid import Grid

BOX = np.array([[0.0, 1.0]] * 3)


def _torus_sdf(p: np.ndarray) -> np.ndarray:
    return np.hypot(np.hypot(p[:, 0] - 0.5, p[:, 1] - 0.5) - 0.25, p[:, 2] - 0.5) - 0.1


@pytest.fixture(scope="module")
def torus_samples():
    """Samples as a probe gathers them: free space along paths, many near the surface."""
    rng = np.random.default_rng(7)
    free = rng.random((1500, 3))
    theta, phi = rng.uniform(0, 2 * np.pi, (2, 1500))
    r = 0.1 + rng.normal(0, 0.02, 1500)
    near = np.stack(
        [
            0.5 + (0.25 + r * np.cos(phi)) * np.cos(theta),
            0.5 + (0.25 + r * np.cos(phi)) * np.sin(theta),
            0.5 + r * np.sin(phi),
        ],
        axis=1,
    )
    X = np.clip(np.concatenate([free, near]), 0, 1 - 1e-9)
    X = X[rng.permutation(len(X))]
    return X, (_torus_sdf(X) <= 0).astype(np.int8)


@pytest.mark.parametrize("shape", [(9, 11, 7), (13, 6)])
def test_sampled_products_equal_the_grid_products_on_the_sampled_cells(shape):
    rng = np.random.default_rng(1)
    P = [rng.standard_normal((n, max(2, n - 3))) for n in shape]
    cells = np.sort(rng.choice(int(np.prod(shape)), size=int(0.2 * np.prod(shape)), replace=False))
    grid, sampled = GridOperator(P), SampledOperator(P, cells)
    V = rng.standard_normal(tuple(p.shape[1] for p in P))
    np.testing.assert_allclose(sampled.forward(V), grid.forward(V).ravel()[cells], rtol=1e-12, atol=1e-12)
    r = rng.standard_normal(len(cells))
    full = np.zeros(int(np.prod(shape)))
    full[cells] = r
    np.testing.assert_allclose(sampled.adjoint(r), grid.adjoint(full.reshape(shape)), rtol=1e-12, atol=1e-12)
    full[cells] = np.abs(r)
    np.testing.assert_allclose(sampled.diagonal(np.abs(r)), grid.diagonal(full.reshape(shape)), rtol=1e-12, atol=1e-12)


def test_sampled_path_gives_the_iterates_of_the_grid_path(torus_samples):
    X, y = torus_samples
    fits = {}
    for op in ("sampled", "grid"):
        est = FastSVM(sigma=0.12, cell=0.04, bounds=BOX, operator=op, cg_steps=4)
        for j in range(0, 1200, 10):
            est.partial_fit(X[j : j + 10], y[j : j + 10])
        assert est.operator_ == op
        fits[op] = est
    s, g = fits["sampled"], fits["grid"]
    np.testing.assert_allclose(s.V_, g.V_, rtol=1e-8, atol=1e-10)
    assert s.intercept_ == pytest.approx(g.intercept_, rel=1e-8)
    assert (s.A_, s.B_) == pytest.approx((g.A_, g.B_), rel=1e-7)
    assert (s.newton_steps_, s.cg_steps_) == (g.newton_steps_, g.cg_steps_)


def test_auto_picks_the_sampled_cells_in_3d_while_they_are_few(torus_samples):
    X, y = torus_samples
    est = FastSVM(sigma=0.12, cell=0.02, bounds=BOX).fit(X[:500], y[:500])
    assert est.operator_ == "sampled"
    dense = FastSVM(sigma=0.12, cell=0.2, bounds=BOX).fit(X, y)  # 5^3 cells, nearly all sampled
    assert dense.operator_ == "grid"
    flat = FastSVM(bounds=BOX[:2]).fit(X[:500, :2], y[:500])
    assert flat.operator_ == "grid"


def test_short_3d_updates_track_the_converged_fit(torus_samples):
    X, y = torus_samples
    cfg = RunConfig()
    s = cfg.svm
    stream = FastSVM(sigma=s.sigma_for(3), cell=s.cell_for(3), bounds=BOX, cg_steps=s.cg_steps_for(3))
    for j in range(0, len(X), 10):
        stream.partial_fit(X[j : j + 10], y[j : j + 10])
    exact = FastSVM(sigma=s.sigma_for(3), cell=s.cell_for(3), bounds=BOX).fit(X, y)
    g = Grid(BOX, (32, 32, 32))
    Ps, Pe = stream.grid_proba(g), exact.grid_proba(g)
    dP = np.abs(Ps - Pe)
    assert dP.mean() < 0.01 and np.quantile(dP, 0.99) < 0.1
    a, b = Ps >= 0.3, Pe >= 0.3
    assert (a & b).sum() / (a | b).sum() > 0.97


def test_3d_grid_decision_equals_pointwise(torus_samples):
    X, y = torus_samples
    est = FastSVM(sigma=0.12, cell=0.02, bounds=BOX, rank_tol=1e-6).fit(X[:800], y[:800])
    g = Grid(BOX, (7, 5, 6))
    np.testing.assert_allclose(est.grid_decision(g).ravel(), est.decision_function(g.points), rtol=1e-10, atol=1e-10)
    assert [p.shape[1] for p in est.P_] == [22, 22, 22]  # the coarser feature map of svm.rank_tol_3d


def test_settings_of_the_3d_update():
    s = EstimatorConfig()
    assert s.cg_steps_for(3) == 10 and EstimatorConfig(cg_steps_3d=4).cg_steps_for(3) == 4
    assert EstimatorConfig(cg_steps_3d=None).cg_steps_for(3) == 10
    assert s.rank_tol_for(3) == 1e-6 and s.rank_tol_for(2) == 1e-9
    assert EstimatorConfig(rank_tol_3d=None).rank_tol_for(3) == 1e-9
    with pytest.raises(ConfigError, match=r"svm\.operator"):
        EstimatorConfig(operator="sparse")
    with pytest.raises(ConfigError, match=r"svm\.cg_steps_3d"):
        EstimatorConfig(cg_steps_3d=0)
    with pytest.raises(ValueError, match="operator"):
        FastSVM(operator="dense")


def test_bench_times_the_3d_update_beside_its_reference(torus_samples):
    from ergoprobe.bench import estimator_torus, ratios, table

    X, y = torus_samples
    f_ms, ref_ms, dP = estimator_torus(X[:400], y[:400], updates=2)
    assert f_ms > 0 and ref_ms > 0 and 0 <= dP < 0.02  # the same samples: nearly the same posterior
    res = {
        "estimator_update_ms": {"torus_40s": 4.0},
        "estimator_update_ms_reference": {"torus_40s": 40.0},
        "run_wall_s": {"torus_40s": 6.0},
        "run_wall_s_reference": {"torus_40s": 15.0},
    }
    r = ratios(res)
    assert r["estimator_torus_40s"] == 10.0 and r["run_torus_40s"] == 2.5
    text = table(res)
    assert "| estimator update (ms) | torus_40s | 4.00 | 40.0 | 10x |" in text
    assert "| run wall (s) | torus 40 s | 6.00 | 15.0 | 2.5x |" in text
    assert "`estimator_update_ms[torus_40s]` = 4 <= 5: met" in text
    assert "`run_wall_s[torus_40s]` = 6 <= 5: NOT met" in text
