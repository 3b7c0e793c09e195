"""The GP shape estimator: exact agreement with closed forms (scikit-learn's GP regressor, a
dense Laplace classifier), the inducing-point approximation, the target, the configuration,
and the closed loop on the square."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import ndtr

import ergoprobe as ep
from ergoprobe.config import config_from_dict
from ergoprobe.errors import ConfigError
from ergoprobe.estimate import GPConfig, GPShape
from ergoprobe.grid import Grid

UNIT = np.array([[0.0, 1.0], [0.0, 1.0]])


def _on_centres(m1: int, n_cells: int, rng: np.random.Generator, repeats: int = 1):
    """Samples at the cell centres of an ``m1 x m1`` grid (the inducing points), some cells
    visited several times with both labels."""
    g = Grid(UNIT, (m1, m1))
    idx = rng.choice(g.size, n_cells, replace=False)
    idx = np.concatenate([idx] + [rng.choice(idx, n_cells // 2) for _ in range(repeats - 1)])
    X = g.points[idx]
    y = (np.linalg.norm(X - 0.5, axis=1) < 0.3).astype(np.int8)
    y[:: max(1, len(y) // 7)] ^= 1  # label noise, and cells holding both labels
    return X, y


def test_regression_is_the_exact_gp_of_scikit_learn():
    # observations on the inducing points: DTC is exact, and a cell with c samples of one
    # label ("count" weight) is the raw-sample GP with c duplicated observations
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel

    rng = np.random.default_rng(0)
    m1, sigma, sf2, s2, m0 = 8, 0.25, 1.7, 0.05, -0.5
    X, y = _on_centres(m1, 30, rng, repeats=3)
    est = GPShape(
        sigma=sigma, amplitude=sf2, prior_mean=m0, likelihood="gaussian", noise=s2,
        inducing=m1, cell=1.0 / m1, weight="count", bounds=UNIT,
    ).fit(X, y)  # fmt: skip
    kernel = ConstantKernel(sf2, "fixed") * RBF(sigma / np.sqrt(2.0), "fixed")  # exp(-d^2/sigma^2)
    ref = GaussianProcessRegressor(kernel, alpha=s2, optimizer=None).fit(X, 2.0 * y - 1.0 - m0)
    Xs = rng.random((60, 2))
    mu_ref, sd_ref = ref.predict(Xs, return_std=True)
    mu, var = est.posterior(Xs)
    np.testing.assert_allclose(mu, mu_ref + m0, atol=1e-5)
    np.testing.assert_allclose(var, sd_ref**2, atol=1e-5)
    g = Grid(UNIT, (13, 11))
    mu_g, var_g = est.grid_posterior(g)
    mu_ref_g, sd_ref_g = ref.predict(g.points, return_std=True)
    np.testing.assert_allclose(mu_g.ravel(), mu_ref_g + m0, atol=1e-5)
    np.testing.assert_allclose(var_g.ravel(), sd_ref_g**2, atol=1e-5)
    # P(y=1|x) = Phi(mu / sqrt(var + s^2))
    np.testing.assert_allclose(est.predict_proba(Xs), ndtr((mu_ref + m0) / np.sqrt(sd_ref**2 + s2)), atol=1e-5)


def _dense_laplace(X, t, Xs, sigma, sf2, m0):
    """Rasmussen & Williams Alg. 3.1 (mode) and 3.2 (prediction), probit likelihood."""
    from scipy.stats import norm

    def k(A, B):
        return sf2 * np.exp(-((A[:, None, :] - B[None, :, :]) ** 2).sum(-1) / sigma**2)

    K = k(X, X)
    f = np.full(len(t), m0)
    for _ in range(100):
        z = t * f
        r = norm.pdf(z) / norm.cdf(z)
        grad = t * r
        W = r * (r + z)
        sW = np.sqrt(W)
        L = np.linalg.cholesky(np.eye(len(t)) + sW[:, None] * K * sW[None, :])
        b = W * (f - m0) + grad
        a = b - sW * np.linalg.solve(L.T, np.linalg.solve(L, sW * (K @ b)))
        f_new = K @ a + m0
        if np.max(np.abs(f_new - f)) < 1e-12:
            f = f_new
            break
        f = f_new
    z = t * f
    r = norm.pdf(z) / norm.cdf(z)
    W = r * (r + z)
    sW = np.sqrt(W)
    L = np.linalg.cholesky(np.eye(len(t)) + sW[:, None] * K * sW[None, :])
    Ks = k(X, Xs)
    mu = m0 + Ks.T @ (t * r)
    v = np.linalg.solve(L, sW[:, None] * Ks)
    return mu, sf2 - np.sum(v * v, 0)


def test_probit_classifier_is_the_dense_laplace_gp():
    rng = np.random.default_rng(1)
    m1, sigma, sf2, m0 = 8, 0.3, 4.0, -1.0
    X, y = _on_centres(m1, 35, rng)
    est = GPShape(
        sigma=sigma, amplitude=sf2, prior_mean=m0, inducing=m1, cell=1.0 / m1, weight="count", bounds=UNIT, tol=1e-12
    ).fit(X, y)
    Xs = rng.random((50, 2))
    mu_ref, var_ref = _dense_laplace(X, 2.0 * y - 1.0, Xs, sigma, sf2, m0)
    mu, var = est.posterior(Xs)
    np.testing.assert_allclose(mu, mu_ref, atol=1e-5)
    np.testing.assert_allclose(var, var_ref, atol=1e-5)
    np.testing.assert_allclose(est.predict_proba(Xs), ndtr(mu_ref / np.sqrt(1.0 + var_ref)), atol=1e-5)
    # the shape is the zero level set of the mean: {P >= 0.5} = {mu >= 0}
    g = Grid(UNIT, (40, 40))
    np.testing.assert_array_equal(est.grid_proba(g) >= 0.5, est.grid_decision(g) >= 0)


def test_inducing_approximation_converges_to_the_exact_gp():
    # observations off the inducing points: the DTC error shrinks as the inducing grid refines
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel

    rng = np.random.default_rng(2)
    sigma, s2 = 0.1, 0.1
    X, y = _on_centres(40, 300, rng)  # count cells of side 1/40
    kernel = ConstantKernel(1.0, "fixed") * RBF(sigma / np.sqrt(2.0), "fixed")
    ref = GaussianProcessRegressor(kernel, alpha=s2, optimizer=None).fit(X, 2.0 * y)  # m0 = -1
    Xs = rng.random((200, 2))
    mu_ref, sd_ref = ref.predict(Xs, return_std=True)
    errors = []
    for m1 in (6, 12, 24):
        est = GPShape(
            sigma=sigma, amplitude=1.0, prior_mean=-1.0, likelihood="gaussian", noise=s2,
            inducing=m1, cell=1.0 / 40, weight="count", bounds=UNIT,
        ).fit(X, y)  # fmt: skip
        mu, var = est.posterior(Xs)
        errors.append((np.max(np.abs(mu - (mu_ref - 1.0))), np.max(np.abs(var - sd_ref**2))))
    (m6, v6), (m12, v12), (m24, v24) = errors
    assert m24 < m12 < m6 and v24 < v12 < v6
    assert m24 < 0.05 and v24 < 0.05


def test_update_cost_is_bounded_by_the_grids():
    # 20,000 samples: the fit works on at most G count cells and m inducing weights
    rng = np.random.default_rng(3)
    est = GPShape(bounds=UNIT)
    for _ in range(4):
        X = rng.random((5000, 2))
        est.partial_fit(X, (np.abs(X - 0.5).max(1) < 0.15).astype(int))
    assert est.n_samples_ == 20000
    assert est.n_train_ <= 2 * 100 * 100
    assert est.alpha_.shape == (16 * 16,) and est.Sigma_.shape == (256, 256)
    assert est.newton_steps_ <= est.newton_steps


def test_target_mixes_variance_and_boundary_and_skips_the_walls():
    rng = np.random.default_rng(4)
    X = rng.random((600, 2))
    y = (np.linalg.norm(X - 0.5, axis=1) < 0.2).astype(int)
    g = Grid.regular(UNIT, 50)
    pure_var = GPShape(boundary=0.0, bounds=UNIT).fit(X, y)
    _, var = pure_var.grid_posterior(g)
    np.testing.assert_allclose(pure_var.target(g), var / var.sum(), rtol=1e-12)  # the paper's GP target
    est = GPShape(boundary=0.8, margin=0.05, bounds=UNIT).fit(X, y)
    T = est.target(g)
    assert T.sum() == pytest.approx(1.0)
    wall = (g.axes[0] < 0.05) | (g.axes[0] > 0.95)
    assert np.all(T[wall, :] == 0) and np.all(T[:, wall] == 0)
    # the boundary share sits on the estimated boundary mu = 0
    boundary_only = GPShape(boundary=1.0, bounds=UNIT).fit(X, y)
    mu, _ = boundary_only.grid_posterior(g)
    Tb = boundary_only.target(g)
    b = 4.0 * ndtr(mu) * (1.0 - ndtr(mu))  # the label variance of the mean classifier
    np.testing.assert_allclose(Tb, b / b.sum(), rtol=1e-12)
    assert Tb[np.abs(mu) > 4].max() < 0.01 * Tb.max()


def test_gp_config_validation_and_files(tmp_path):
    for key, bad in (("sigma", 0.0), ("inducing", 1), ("weight", "all"), ("boundary", 1.5), ("likelihood", "x")):
        with pytest.raises(ConfigError) as exc:
            GPConfig(**{key: bad})
        assert exc.value.key == f"gp.{key}"
    with pytest.raises(ConfigError) as exc:
        config_from_dict({"gp": {"sigmaa": 0.1}}, source="run.toml")
    assert exc.value.key == "gp.sigmaa"
    path = tmp_path / "run.toml"
    path.write_text('estimator = "gp"\n[gp]\nsigma = 0.12\ninducing = 12\n')
    cfg = ep.load_config(path)
    assert cfg.estimator == "gp" and cfg.gp.sigma == 0.12
    comp = ep.build(ep.load_scene("square"), cfg)
    assert isinstance(comp.estimator, GPShape)
    assert comp.estimator.inducing == 12 and comp.estimator.margin == cfg.esac.barrier_margin
    torus = ep.build(ep.load_scene("torus"), cfg)
    assert torus.estimator.inducing == cfg.gp.inducing_3d and torus.estimator.cell == cfg.gp.cell_3d


def test_square_closed_loop_with_the_gp():
    r = ep.simulate(ep.load_scene("square"), ep.RunConfig(duration=8.0, estimator="gp"), seed=0)
    m = r.metrics
    assert m["iou"] >= 0.85
    assert m["area_error"] <= 0.15
    assert m["fraction_outside_domain"] == 0.0
    assert m["n_contacts"] > 20


def test_fit_forgets_earlier_fits_and_keeps_the_parameters():
    rng = np.random.default_rng(5)
    X = rng.random((500, 2))
    y = (np.linalg.norm(X - 0.5, axis=1) < 0.3).astype(int)
    g = Grid(UNIT + 2.0, (23, 17))
    for kwargs in ({}, {"likelihood": "gaussian"}):
        fresh = GPShape(**kwargs).fit(X + 2, y)
        est = GPShape(**kwargs).fit(X, y)
        est.grid_posterior(Grid(UNIT, (23, 17)))  # fills the cache of the first fit
        est.fit(X + 2, y)
        np.testing.assert_array_equal(est.predict_proba(X + 2), fresh.predict_proba(X + 2))
        np.testing.assert_array_equal(est.grid_proba(g), fresh.grid_proba(g))
        np.testing.assert_array_equal(est.target(g), fresh.target(g))
        np.testing.assert_array_equal(est.bounds_, fresh.bounds_)
        assert est.bounds is None and est.sigma == 0.1 and est.inducing is None and est.cell is None
        assert est.predict_proba([[2.5, 2.5]])[0] > 0.5  # the ball's centre is solid
    # given bounds are kept as given; a single-class fit leaves nothing of the earlier one
    box = UNIT.copy()
    est = GPShape(bounds=box).fit(X, y)
    np.testing.assert_array_equal(est.bounds, UNIT)
    assert est.bounds_ is not est.bounds
    est.fit(X, np.zeros(len(X), dtype=int))
    assert not est.fitted_ and not hasattr(est, "Sigma_") and not hasattr(est, "newton_steps_")
