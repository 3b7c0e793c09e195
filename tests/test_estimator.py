"""The fast SVM estimator against the paper-faithful one, and the estimator contract."""

from __future__ import annotations

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe.estimate import CellStore, FastSVM, PaperSVM, estimate_mask, shape_mask
from ergoprobe.estimate.svm import mode_products, rbf_1d
from ergoprobe.grid import Grid
from ergoprobe.metrics import iou


@pytest.fixture(scope="module")
def samples():
    # the samples of a real closed-loop run on the square
    r = ep.simulate(ep.load_scene("square"), ep.RunConfig(duration=30.0), seed=0)
    return r.arrays["train_X"], r.arrays["train_y"]


def test_cell_store_means_and_counts():
    g = Grid(np.array([[0.0, 1.0], [0.0, 1.0]]), (10, 10))
    st = CellStore(g)
    X = np.array([[0.01, 0.01], [0.03, 0.05], [0.55, 0.55], [0.02, 0.02]])
    y = np.array([1, 1, 0, 0])
    st.add(X[:2], y[:2])
    st.add(X[2:], y[2:])
    P, lab, cnt = st.points()
    assert len(P) == 3
    k = np.nonzero(lab == 1)[0][0]
    np.testing.assert_allclose(P[k], [0.02, 0.03])
    assert cnt[k] == 2
    assert st.n_samples == 4


def test_training_set_is_bounded_by_the_grid():
    rng = np.random.default_rng(0)
    est = FastSVM(bounds=[[0, 1], [0, 1]], cell=0.05)
    for _ in range(5):
        X = rng.random((4000, 2))
        est.partial_fit(X, (np.linalg.norm(X - 0.5, axis=1) < 0.2).astype(int))
    assert est.n_train_ <= 2 * 20 * 20
    assert est.n_samples_ == 20000


def test_fast_matches_paper_estimator_on_real_samples(samples):
    X, y = samples
    bounds = np.array([[0.0, 1.0], [0.0, 1.0]])
    g = Grid(bounds, (100, 100))
    true = (ep.load_scene("square").sdf(g.points) <= 0).reshape(g.shape)
    fast = FastSVM(bounds=bounds).fit(X, y)
    paper = PaperSVM().fit(X, y)
    i_fast = iou(estimate_mask(fast, g), true)
    i_paper = iou(estimate_mask(paper, g), true)
    # on a short run's samples the squared hinge and Platt on training values (not 5-fold
    # CV) cut sparsely sampled corners more than libsvm; on denser sample sets the fast
    # estimate is the better one
    assert i_fast >= i_paper - 0.06
    assert i_fast >= 0.85


def test_grid_decision_equals_pointwise(samples):
    X, y = samples
    est = FastSVM(bounds=[[0, 1], [0, 1]]).fit(X, y)
    g = Grid(np.array([[0.0, 1.0], [0.0, 1.0]]), (37, 41))
    np.testing.assert_allclose(est.grid_decision(g).ravel(), est.decision_function(g.points), atol=1e-10)
    P = est.grid_proba(g)
    assert P.min() >= 0 and P.max() <= 1


@pytest.mark.parametrize("cls", [FastSVM, PaperSVM])
def test_single_class_and_bad_input(cls):
    est = cls() if cls is PaperSVM else cls(bounds=[[0, 1], [0, 1]])
    X = np.random.default_rng(1).random((50, 2))
    est.fit(X, np.zeros(50, dtype=int))
    assert not est.fitted_
    p = est.predict_proba(X)
    assert p.shape == (50,) and np.all(p < 0.5)
    with pytest.raises(ValueError, match="NaN"):
        est.fit(np.array([[np.nan, 0.1]]), np.array([1]))
    with pytest.raises(ValueError, match="0 and 1"):
        est.fit(X, np.full(50, 2))


def test_feature_map_is_the_kernel_on_the_grid():
    est = FastSVM(bounds=[[0, 1], [0, 2]], sigma=0.1, cell=0.02).fit(
        np.array([[0.2, 0.2], [0.8, 1.5]]), np.array([0, 1])
    )
    axes = est.store_.grid.axes
    for i, P in enumerate(est.P_):
        K = rbf_1d(axes[i], axes[i], est.sigma)
        np.testing.assert_allclose(P @ P.T, K, atol=1e-7)
    # the Nystroem extension reproduces the training-grid features at the grid nodes
    ext = est._extension(est.store_.grid)
    for e, P in zip(ext, est.P_, strict=True):
        np.testing.assert_allclose(e, P, atol=1e-6)


def test_mode_products_match_einsum():
    rng = np.random.default_rng(0)
    T = rng.random((3, 4, 5))
    M = [rng.random((6, 3)), rng.random((2, 4)), rng.random((7, 5))]
    np.testing.assert_allclose(mode_products(T, M), np.einsum("ai,bj,ck,ijk->abc", *M, T))
    T2 = rng.random((3, 4))
    np.testing.assert_allclose(mode_products(T2, M[:2]), M[0] @ T2 @ M[1].T)


def _primal_objective(est, V, b, n0, n1):
    f = mode_products(V, est.P_) + b
    c1, c0 = est.C * n1, est.C * n0
    loss = np.sum(c1 * np.maximum(0, 1 - f) ** 2) + np.sum(c0 * np.maximum(0, 1 + f) ** 2)
    return 0.5 * (np.sum(V * V) + 1e-6 * b * b + loss)


def test_newton_reaches_the_primal_optimum():
    from scipy.optimize import minimize

    rng = np.random.default_rng(3)
    X = rng.random((400, 2))
    y = (np.linalg.norm(X - 0.5, axis=1) < 0.25).astype(int)
    est = FastSVM(bounds=[[0, 1], [0, 1]], sigma=0.15, C=5.0, cell=0.05, weight="count").fit(X, y)
    n0, n1 = est.store_.images()
    shape = est.V_.shape

    def fun(z):
        return _primal_objective(est, z[:-1].reshape(shape), z[-1], n0, n1)

    z0 = np.zeros(est.V_.size + 1)
    ref = minimize(fun, z0, method="L-BFGS-B", options={"maxiter": 20000, "ftol": 1e-15, "gtol": 1e-10})
    ours = fun(np.concatenate([est.V_.ravel(), [est.intercept_]]))
    assert ours <= ref.fun + 1e-6 * abs(ref.fun)
    assert ref.fun <= ours + 1e-4 * abs(ours)


def test_streaming_updates_track_the_converged_fit(samples):
    X, y = samples
    bounds = [[0, 1], [0, 1]]
    stream = FastSVM(bounds=bounds)
    for j in range(0, len(X), 10):
        stream.partial_fit(X[j : j + 10], y[j : j + 10])
    exact = FastSVM(bounds=bounds).fit(X, y)
    g = Grid(np.array(bounds, dtype=float), (100, 100))
    m_s, m_e = estimate_mask(stream, g), estimate_mask(exact, g)
    assert iou(m_s, m_e) > 0.98
    dP = np.abs(stream.grid_proba(g) - exact.grid_proba(g))
    assert dP.mean() < 0.01 and np.quantile(dP, 0.99) < 0.15  # steep at the boundary: f shifts of 1e-2 move P


def test_box_restricted_fill_and_depth_equal_the_whole_grid():
    from scipy.ndimage import binary_fill_holes, distance_transform_edt

    from ergoprobe.estimate.target import TargetConfig, posterior_target

    rng = np.random.default_rng(5)
    g = Grid(np.array([[0.0, 1.0], [0.0, 2.0]]), (60, 90))
    P = np.zeros(g.shape)
    P[10:40, 20:70] = 0.9  # a solid with an enclosed hole, touching nothing
    P[20:25, 30:40] = 0.1
    P[50:60, 0:5] = 0.8  # and one on the border
    P += 0.05 * rng.random(g.shape)
    m = shape_mask(P, 0.5)
    np.testing.assert_array_equal(m, binary_fill_holes(P >= 0.5))
    cfg = TargetConfig(band=0.05, uniform=0.0)
    depth = distance_transform_edt(m, sampling=g.spacing)
    ref = P * np.exp(-((depth / 0.05) ** 2))
    np.testing.assert_allclose(posterior_target(P, m, g, cfg), ref / (ref.sum() * g.cell_volume), rtol=1e-12)
    assert shape_mask(np.zeros(g.shape), 0.5).sum() == 0


def test_contact_density_is_the_kernel_sum_over_the_contacts():
    from ergoprobe.estimate.target import ContactDensity

    rng = np.random.default_rng(3)
    w = 0.07
    for bounds, shape in (([[0.0, 1.0], [0.0, 0.6]], (50, 40)), ([[0.0, 1.0], [0.0, 1.0], [0.0, 0.5]], (12, 10, 8))):
        g = Grid(np.array(bounds), shape)
        d = ContactDensity(g, w)
        X = g.bounds[:, 0] + (g.bounds[:, 1] - g.bounds[:, 0]) * rng.random((7, g.n))
        d.add(X[:3])
        d.add(X[3:])
        d.add(np.empty((0, g.n)))
        ref = np.exp(-((g.points[:, None, :] - X[None]) ** 2).sum(axis=2) / w**2).sum(axis=1)
        np.testing.assert_allclose(d.rho.ravel(), ref, rtol=1e-12)
    with pytest.raises(ValueError, match="width"):
        ContactDensity(g, 0.0)


def test_novelty_moves_target_mass_from_touched_to_untouched_surface():
    from ergoprobe.errors import ConfigError
    from ergoprobe.estimate.target import ContactDensity, TargetConfig, posterior_target

    g = Grid(np.array([[0.0, 1.0], [0.0, 1.0]]), (50, 50))
    P = np.full(g.shape, 0.5)
    density = ContactDensity(g, 0.07)
    density.add(np.repeat(g.points.reshape(50, 50, 2)[10, 10][None], 30, axis=0))  # a spot touched 30 times
    rho = density.rho
    plain = posterior_target(P, None, g, TargetConfig(band=None, uniform=0.0, novelty=None))
    cfg = TargetConfig(band=None, uniform=0.0, novelty=10.0)
    Phi = posterior_target(P, None, g, cfg, rho)
    # the score is divided by 1 + rho / novelty: a quarter at the spot, unchanged far from it
    assert Phi[10, 10] / Phi[40, 40] == pytest.approx(1.0 / (1.0 + rho[10, 10] / 10.0))
    assert rho[10, 10] == pytest.approx(30.0)
    assert Phi[40, 40] > plain[40, 40]  # the mass moved away from the touched spot
    assert float(Phi.sum() * g.cell_volume) == pytest.approx(1.0)
    np.testing.assert_allclose(posterior_target(P, None, g, cfg), plain)  # no counts: the plain target
    for bad in (0.0, -1.0, True, "10"):
        with pytest.raises(ConfigError, match=r"target\.novelty"):
            TargetConfig(novelty=bad)


def test_contact_level_is_the_weighted_median_of_the_posterior_at_contacts():
    from ergoprobe.estimate import contact_level
    from ergoprobe.estimate.base import LEVEL_RANGE

    P = np.array([[0.2, 0.3], [0.4, 0.7]])
    # counts 1, 1, 3, 0: the weighted median of (0.2, 0.3, 0.4 x3) is 0.4
    assert contact_level(P, np.array([1, 1, 3, 0])) == pytest.approx(0.4)
    # counts 1, 5, 1, 0: it is 0.3
    assert contact_level(P, np.array([[1, 5], [1, 0]])) == pytest.approx(0.3)
    # no contacts: the default; extremes are kept in the range
    assert contact_level(P, np.zeros(4), default=0.5) == 0.5
    assert contact_level(np.full((2, 2), 0.01), np.ones(4)) == LEVEL_RANGE[0]
    assert contact_level(np.full((2, 2), 0.99), np.ones(4)) == LEVEL_RANGE[1]


def test_balanced_weights_put_a_mixed_cell_on_the_boundary():
    # one axis of cells: solid on the left, free on the right; the surface cell holds one
    # contact and five "no contact" readings a hair outside it (a probe sliding along it)
    bounds = np.array([[0.0, 1.0], [0.0, 0.1]])
    xs = (np.arange(40) + 0.5) / 40
    X = np.stack([xs, np.full(40, 0.05)], 1)
    y = (xs < 0.5).astype(int)
    surface = np.array([[0.5 + 0.0125, 0.05]])  # centre of cell 20
    Xs = np.vstack([X, np.repeat(surface, 5, 0), surface])
    ys = np.concatenate([y, np.zeros(5, int), [1]])
    f = {}
    for w in ("count", "balanced"):
        est = FastSVM(bounds=bounds, sigma=0.05, cell=0.025, weight=w).fit(Xs, ys)
        f[w] = float(est.decision_function(surface)[0])
    # counts: five to one against contact, the cell is classified free; balanced: both
    # labels weigh the same and the boundary runs through the cell
    assert f["count"] < -0.3
    assert abs(f["balanced"]) < abs(f["count"]) / 3


def test_within_reach_keeps_only_solid_near_samples():
    from ergoprobe.estimate.base import within_reach

    g = Grid(np.array([[0.0, 1.0], [0.0, 1.0]]), (50, 50))
    seen = np.zeros(g.shape)
    seen[25, 25] = 1  # one sample at (0.51, 0.51)
    kept = within_reach(np.ones(g.shape, dtype=bool), seen, g, radius=0.1)
    d = np.linalg.norm(g.points - g.points[25 * 50 + 25], axis=1).reshape(g.shape)
    np.testing.assert_array_equal(kept, d <= 0.1 + 1e-12)
    # a free pocket enclosed by the kept solid is filled again; no sample, no solid
    ring = np.ones(g.shape, dtype=bool)
    ring[24:27, 24:27] = False
    assert within_reach(ring, seen, g, radius=0.1)[25, 25]
    assert not within_reach(ring, np.zeros(g.shape), g, radius=0.1).any()


def test_prior_posterior_is_the_posterior_far_from_the_samples():
    rng = np.random.default_rng(1)
    X = rng.random((400, 2)) * 0.2 + 0.4  # all samples in the middle, mostly contact
    y = (np.linalg.norm(X - 0.5, axis=1) < 0.09).astype(int)
    est = FastSVM(bounds=[[0, 1], [0, 1]]).fit(X, y)
    far = est.predict_proba(np.array([[0.02, 0.98]]))[0]
    assert est.prior_proba_ == pytest.approx(far, abs=1e-6)
    assert FastSVM().prior_proba_ == 0.5


def _ball(rng, m=400, n=2):
    X = rng.random((m, n))
    return X, (np.linalg.norm(X - 0.5, axis=1) < 0.3).astype(int)


@pytest.mark.parametrize("cls", [FastSVM, PaperSVM])
def test_fit_forgets_earlier_fits_and_keeps_the_parameters(cls):
    X, y = _ball(np.random.default_rng(2))
    fresh = cls().fit(X + 2, y)
    est = cls().fit(X, y)
    est.fit(X + 2, y)
    g = Grid(np.array([[2.0, 3.0], [2.0, 3.0]]), (23, 17))
    np.testing.assert_array_equal(est.predict_proba(X + 2), fresh.predict_proba(X + 2))
    np.testing.assert_array_equal(est.predict_proba([[2.5, 2.5]]), fresh.predict_proba([[2.5, 2.5]]))
    np.testing.assert_array_equal(est.grid_proba(g), fresh.grid_proba(g))
    np.testing.assert_array_equal(est.grid_decision(g), fresh.grid_decision(g))
    assert est.predict_proba([[2.5, 2.5]])[0] > 0.5  # the ball's centre is solid
    assert (est.sigma, est.C) == (0.07, 10.0) and getattr(est, "bounds", None) is None


def test_fast_svm_keeps_given_bounds_and_fits_its_own_box():
    X, y = _ball(np.random.default_rng(3))
    box = np.array([[0.0, 1.0], [0.0, 1.0]])
    est = FastSVM(bounds=box).fit(X, y)
    np.testing.assert_array_equal(est.bounds, [[0.0, 1.0], [0.0, 1.0]])
    np.testing.assert_array_equal(est.bounds_, box)
    assert est.bounds_ is not est.bounds
    own = FastSVM()
    own.partial_fit(X, y)
    own.partial_fit(X[:5] + 0.001, y[:5])  # partial_fit keeps the box of the first batch
    assert own.bounds is None
    np.testing.assert_array_equal(own.bounds_, ep.estimate.base.bounds_from_samples(X))
    own.fit(X * 0.5, y)  # fit takes a new box, and forgets the platt warm start and the caches
    np.testing.assert_array_equal(own.bounds_, ep.estimate.base.bounds_from_samples(X * 0.5))
    single = FastSVM().fit(X, y).fit(X, np.zeros(len(X), dtype=int))  # nothing of the first fit is left
    assert not single.fitted_ and not hasattr(single, "A_") and not hasattr(single, "f_train_")
    assert not single.V_.any() and single.prior_proba_ == pytest.approx(1.0 / (len(X) + 2))


def test_estimators_declare_level_and_reach():
    from ergoprobe.estimate import GPShape
    from ergoprobe.estimate.base import auto_level_of, reach_of

    assert FastSVM.auto_level == "surface" and auto_level_of(FastSVM()) == "surface"
    assert PaperSVM.auto_level == 0.5 and GPShape.auto_level == 0.5
    rng = np.random.default_rng(1)
    X = rng.random((400, 2)) * 0.2 + 0.4  # all samples in the middle, mostly contact
    y = (np.linalg.norm(X - 0.5, axis=1) < 0.09).astype(int)
    est = FastSVM(bounds=[[0, 1], [0, 1]], sigma=0.05).fit(X, y)
    p = est.prior_proba_
    # restricted around the samples exactly when the posterior far from data reaches the level
    assert est.reach(p) == reach_of(est, p) == pytest.approx(0.1)
    assert est.reach(np.nextafter(p, 1.0)) is None
    assert PaperSVM().fit(X, y).reach(0.0) is None
    assert GPShape(bounds=[[0, 1], [0, 1]]).fit(X, y).reach(0.0) is None


@pytest.mark.parametrize(("dim", "uniform_3d", "share"), [(2, 0.1, 0.2), (3, 0.1, 0.1), (3, None, 0.2), (3, 0.0, 0.0)])
def test_uniform_share_per_dimension(dim, uniform_3d, share):
    """``target.uniform_3d`` is the share of a 3D workspace (``None``: ``uniform``); the
    floor of the target is that share spread over the workspace."""
    from ergoprobe.errors import ConfigError
    from ergoprobe.estimate.target import TargetConfig, posterior_target

    g = Grid(np.array([[0.0, 1.0]] * dim), (12,) * dim)
    P = np.zeros(g.shape)
    P[(slice(2, 5),) * dim] = 0.9
    cfg = TargetConfig(band=None, uniform=0.2, uniform_3d=uniform_3d, novelty=None)
    Phi = posterior_target(P, None, g, cfg)
    assert cfg.uniform_for(dim) == share
    np.testing.assert_allclose(Phi.min(), share / (g.size * g.cell_volume), rtol=1e-12)
    with pytest.raises(ConfigError, match=r"target\.uniform_3d"):
        TargetConfig(uniform_3d=1.0)
