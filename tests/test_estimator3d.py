"""The 3D update of the fast SVM: the feature map on the sampled cells against the
straightforward one on the whole grid (the same products, the same iterates), and the short
streaming update against the converged fit."""

from __future__ import annotations

import numpy as np
import pytest

from ergoprobe.config import RunConfig
from ergoprobe.errors import ConfigError
from ergoprobe.estimate import EstimatorConfig, FastSVM
from ergoprobe.estimate.svm import PRECISIONS, GridOperator, SampledOperator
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


@pytest.mark.parametrize("shape", [(12, 10, 9), (14, 8)])
def test_sampled_products_skip_empty_rows_and_round_in_float32(shape):
    """Cells in a corner of the grid: most rows of the leading axes hold none and are skipped."""
    rng = np.random.default_rng(2)
    P = [rng.standard_normal((n, max(2, n - 3))) for n in shape]
    sub = np.zeros(shape, dtype=bool)
    sub[tuple(slice(2, n // 2 + 1) for n in shape)] = True
    sub &= rng.random(shape) < 0.5
    cells = np.flatnonzero(sub)
    grid, sampled = GridOperator(P), SampledOperator(P, cells)
    assert sampled.lead == tuple(np.unique(i).size for i in np.unravel_index(cells, shape)[:-1])
    assert sampled.lead[0] < shape[0]
    V = rng.standard_normal(tuple(p.shape[1] for p in P))
    r = rng.standard_normal(len(cells))
    full = np.zeros(int(np.prod(shape)))
    full[cells] = r
    single = sampled.astype(np.float32)
    for op, tol in ((sampled, 1e-12), (single, 1e-5)):
        f_ref = grid.forward(V).ravel()[cells]
        np.testing.assert_allclose(op.forward(V), f_ref, atol=tol * np.abs(f_ref).max())
        a_ref = grid.adjoint(full.reshape(shape))
        np.testing.assert_allclose(op.adjoint(r), a_ref, atol=tol * np.abs(a_ref).max())
        assert op.forward(V).dtype == np.float64 and op.adjoint(r).dtype == np.float64
    assert sampled.P[0].dtype == np.float64  # the copy in float32 left the operator alone


def test_store_keeps_its_sampled_cells_and_totals(torus_samples):
    X, y = torus_samples
    store = FastSVM(sigma=0.12, cell=0.05, bounds=BOX).partial_fit(X[:5], y[:5]).store_
    for j in range(5, 900, 37):
        store.add(X[j : j + 37], y[j : j + 37])
    n0, n1 = store.images()
    np.testing.assert_array_equal(store.cells, np.flatnonzero((n0 + n1).ravel() > 0))
    np.testing.assert_array_equal(store.totals, [n0.sum(), n1.sum()])


def test_float32_conjugate_gradients_keep_the_fit(torus_samples):
    """``svm.precision_3d = "float32"``: the CG's products rounded, the gradient, the decision
    values and the objective in float64; the converged fit stays within 1e-3 of float64's
    (the rounded directions end the line searches a little earlier: 1.3e-4 here)."""
    X, y = torus_samples
    fits = [FastSVM(sigma=0.12, cell=0.04, bounds=BOX, operator="sampled", precision=p).fit(X, y) for p in PRECISIONS]
    g = Grid(BOX, (16, 16, 16))
    np.testing.assert_allclose(fits[0].grid_proba(g), fits[1].grid_proba(g), atol=1e-3)
    assert EstimatorConfig().precision_for(3) == "float32"
    assert EstimatorConfig(precision_3d="float64").precision_for(3) == "float64"
    assert EstimatorConfig(precision_3d="float32").precision_for(2) == "float64"
    with pytest.raises(ConfigError, match=r"svm\.precision_3d"):
        EstimatorConfig(precision_3d="float16")
    with pytest.raises(ValueError, match="precision"):
        FastSVM(precision="half")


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


def test_auto_picks_the_sampled_cells_while_they_are_few(torus_samples):
    X, y = torus_samples
    est = FastSVM(sigma=0.12, cell=0.02, bounds=BOX).fit(X[:500], y[:500])
    assert est.operator_ == "sampled"
    dense = FastSVM(sigma=0.12, cell=0.2, bounds=BOX).fit(X, y)  # 5^3 cells, nearly all sampled
    assert dense.operator_ == "grid"
    flat = FastSVM(bounds=BOX[:2]).fit(X[:500, :2], y[:500])  # 500 samples on about 65,000 cells
    assert flat.operator_ == "sampled"
    coarse = FastSVM(cell=0.1, bounds=BOX[:2]).fit(X[:500, :2], y[:500])  # 7^2 cells, most sampled
    assert coarse.operator_ == "grid"
    share = FastSVM(bounds=BOX[:2], sampled_share=0.0).fit(X[:500, :2], y[:500])
    assert share.operator_ == "grid"


def test_sampled_path_gives_the_iterates_of_the_grid_path_in_2d(torus_samples):
    X, y = torus_samples
    fits = {}
    for op in ("sampled", "grid"):
        est = FastSVM(sigma=0.07, cell=0.0075, bounds=BOX[:2], operator=op)
        for j in range(0, 1200, 10):
            est.partial_fit(X[j : j + 10, :2], y[j : j + 10])
        fits[op] = est
    s, g = fits["sampled"], fits["grid"]
    np.testing.assert_allclose(s.V_, g.V_, rtol=1e-8, atol=1e-10)
    assert (s.A_, s.B_) == pytest.approx((g.A_, g.B_), rel=1e-7)
    assert (s.newton_steps_, s.cg_steps_) == (g.newton_steps_, g.cg_steps_)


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


@pytest.mark.parametrize("shape", [(12, 10, 9), (14, 8)])
def test_extended_operator_equals_one_built_anew(shape):
    """``SampledOperator.extended``: new cells in held rows are inserted, new rows rebuild; both
    give the operator built from scratch on the larger set (the same structure, the same bits)."""
    rng = np.random.default_rng(3)
    P = [rng.standard_normal((n, max(2, n - 3))) for n in shape]
    size = int(np.prod(shape))
    inner = np.zeros(shape, dtype=bool)
    inner[tuple(slice(1, n - 1) for n in shape)] = True
    cells = np.sort(rng.choice(np.flatnonzero(inner), size=size // 6, replace=False))
    op = SampledOperator(P, cells)
    same_rows = np.flatnonzero(np.isin(np.unravel_index(np.arange(size), shape)[0], op.rows[0]))
    if len(shape) == 3:
        same_rows = same_rows[np.isin(np.unravel_index(same_rows, shape)[1], op.rows[1])]
    more = np.union1d(cells, rng.choice(np.setdiff1d(same_rows, cells), size=7, replace=False))
    corner = np.union1d(more, [0, size - 1])  # rows no cell held before
    V = rng.standard_normal(tuple(p.shape[1] for p in P))
    for new in (more, corner):
        ext, ref = op.extended(new), SampledOperator(P, new)
        assert ext.lead == ref.lead
        for name in ("cells", "line", "last", "last2"):
            np.testing.assert_array_equal(getattr(ext, name), getattr(ref, name))
        np.testing.assert_array_equal(ext.S.indptr, ref.S.indptr)
        r = rng.standard_normal(len(new))
        np.testing.assert_array_equal(ext.forward(V), ref.forward(V))
        np.testing.assert_array_equal(ext.adjoint(r), ref.adjoint(r))
        # the float32 copy shares the line matrix; each product sets its data first
        single = ext.astype(np.float32)
        np.testing.assert_allclose(single.adjoint(r), ext.adjoint(r), atol=1e-5 * np.abs(ext.adjoint(r)).max())
        np.testing.assert_array_equal(ext.adjoint(r), ref.adjoint(r))
        # the float32 operator extended beside the float64 one: the same as the cast of the latter
        side = op.astype(np.float32, results=np.float32).extended(new, share=ext)
        cast = ext.astype(np.float32, results=np.float32)
        assert side.S is ext.S and side.lead == cast.lead and side.forward(V).dtype == np.float32
        for name in ("cells", "line", "last", "last2", "last_map"):
            np.testing.assert_array_equal(getattr(side, name), getattr(cast, name))
        np.testing.assert_array_equal(side.adjoint(r), cast.adjoint(r))
        few = new[rng.choice(len(new), size=5, replace=False)]
        np.testing.assert_allclose(
            ext.at_cells(V, few), GridOperator(P).forward(V).ravel()[few], rtol=1e-12, atol=1e-12
        )
    assert op.extended(more).P[0] is op.P[0]  # held rows: the row maps shared


def test_streamed_decision_values_equal_a_fresh_product(torus_samples):
    """The decision values a 3D update starts from (the last fit's, plus the new cells' own
    contractions) equal the whole product at the iterate, to rounding."""
    X, y = torus_samples
    est = FastSVM(sigma=0.12, cell=0.02, bounds=BOX, rank_tol=1e-6, operator="sampled", precision="float32")
    for j in range(0, 1500, 10):
        est.partial_fit(X[j : j + 10], y[j : j + 10])
        op, _, _ = est._operator(est.store_)
        fresh = op.forward(est.V_) + est.intercept_
        np.testing.assert_allclose(est.f_train_, fresh[np.isin(op.cells, est._f_cells)], rtol=0, atol=1e-10)
    est.store_.add(X[1500:1510], y[1500:1510])
    op, _, _ = est._operator(est.store_)
    assert len(op.cells) > len(est._f_cells)
    np.testing.assert_allclose(
        est._decision_on(op, est.V_, est.intercept_), op.forward(est.V_) + est.intercept_, rtol=0, atol=1e-10
    )


@pytest.mark.parametrize("dim", [2, 3])
def test_grid_proba_equals_platt_of_the_grid_decision(torus_samples, dim):
    """``grid_proba`` applies eq. 12 in place: the bits of ``platt_proba(grid_decision)``."""
    from ergoprobe.estimate.platt import platt_proba

    X, y = torus_samples
    est = FastSVM(sigma=0.12, cell=0.04, bounds=BOX[:dim]).fit(X[:800, :dim], y[:800])
    g = Grid(BOX[:dim], (13,) * dim)
    ref = platt_proba(est.grid_decision(g), est.A_, est.B_)
    np.testing.assert_array_equal(est.grid_proba(g), ref)


def test_the_3d_settings_reach_the_3d_estimator_only():
    """``svm.C_3d`` and ``svm.weight_3d`` set the fitted estimator's ``C`` and ``weight`` in 3D
    scenes; 2D scenes keep ``svm.C`` and ``svm.weight``; ``null`` follows 2D."""
    from ergoprobe.config import config_from_dict
    from ergoprobe.estimate.svm import make_fast_svm

    b2, b3 = np.array([[0.0, 1.0]] * 2), np.array([[0.0, 1.0]] * 3)
    cfg = config_from_dict({"svm": {"C": 8.0, "C_3d": 2.5, "weight": "count", "weight_3d": "sqrt"}})
    e2, e3 = make_fast_svm(b2, cfg), make_fast_svm(b3, cfg)
    assert (e2.C, e2.weight, e3.C, e3.weight) == (8.0, "count", 2.5, "sqrt")
    same = config_from_dict({"svm": {"C": 8.0, "C_3d": None, "weight_3d": None}})
    assert (make_fast_svm(b3, same).C, make_fast_svm(b3, same).weight) == (8.0, "count")
