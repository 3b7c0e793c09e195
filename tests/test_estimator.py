"""The fast SVM estimator against the paper-faithful one, and the estimator contract."""

from __future__ import annotations

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe.estimate import CellStore, FastSVM, PaperSVM, estimate_mask
from ergoprobe.grid import Grid
from ergoprobe.metrics import iou


@pytest.fixture(scope="module")
def samples():
    # the samples of a real closed-loop run on the square
    r = ep.simulate(ep.load_scene("square"), ep.RunConfig(duration=20.0), seed=0)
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
    assert i_fast >= i_paper - 0.02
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
