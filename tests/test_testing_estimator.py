"""``check_estimator`` rejects an estimator that keeps state across ``fit`` or changes its
constructor parameters, and checks the optional ``auto_level`` and ``reach``."""

from __future__ import annotations

import numpy as np
import pytest

from ergoprobe.estimate.base import auto_level_of, bounds_from_samples, check_samples, reach_of
from ergoprobe.testing import check_estimator


class BoxCounts:
    """``P(y=1|x)``: the smoothed contact share of the samples in ``x``'s cell of a ``6^n``
    grid over the samples' box (``box``, or the box of the samples of each fit)."""

    cells = 6

    def __init__(self, box=None):
        self.box = box
        self.fitted_ = False

    def _box_for_fit(self, X):
        return bounds_from_samples(X) if self.box is None else np.asarray(self.box, dtype=float)

    def fit(self, X, y):
        X, y = check_samples(X, y)
        self.box_ = self._box_for_fit(X)
        self.counts_ = np.zeros((2,) + (self.cells,) * X.shape[1])
        return self._add(X, y)

    def partial_fit(self, X, y):
        X, y = check_samples(X, y, self.box_.shape[0] if hasattr(self, "box_") else None)
        if not hasattr(self, "box_"):
            self.box_ = self._box_for_fit(X)
            self.counts_ = np.zeros((2,) + (self.cells,) * X.shape[1])
        return self._add(X, y)

    def _cell(self, X):
        lo, hi = self.box_[:, 0], self.box_[:, 1]
        idx = np.floor((X - lo) / (hi - lo) * self.cells).astype(int)
        return tuple(np.clip(idx, 0, self.cells - 1).T)

    def _add(self, X, y):
        np.add.at(self.counts_, (y.astype(int), *self._cell(X)), 1.0)
        n1 = self.counts_[1].sum()
        self.fitted_ = bool(0 < n1 < self.counts_.sum())
        return self

    def predict_proba(self, X):
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if not self.fitted_:
            return np.full(X.shape[0], 0.5)
        c0, c1 = self.counts_[0][self._cell(X)], self.counts_[1][self._cell(X)]
        return (c1 + 0.5) / (c0 + c1 + 1.0)

    def decision_function(self, X):
        return self.predict_proba(X) - 0.5

    def grid_proba(self, grid):
        return self.predict_proba(grid.points).reshape(grid.shape)

    def grid_decision(self, grid):
        return self.grid_proba(grid) - 0.5

    def target(self, grid, proba=None):
        return self.grid_proba(grid) if proba is None else proba


class ChangesItsParameter(BoxCounts):
    """Stores the first fit's box in the constructor parameter ``box``."""

    def _box_for_fit(self, X):
        if self.box is None:
            self.box = bounds_from_samples(X)
        return self.box


class RemembersFirstBox(BoxCounts):
    """Keeps the first fit's box in ``box_`` for every later fit."""

    def _box_for_fit(self, X):
        return self.box_ if hasattr(self, "box_") else super()._box_for_fit(X)


@pytest.mark.parametrize(
    "estimator", [BoxCounts, BoxCounts(box=np.array([[0.0, 1.0], [0.0, 1.0]]))], ids=["own-box", "given-box"]
)
def test_a_stateless_toy_estimator_passes(estimator):
    check_estimator(estimator, dims=(2,))


def test_check_estimator_rejects_a_fit_that_changes_a_parameter():
    with pytest.raises(AssertionError, match=r"fit changed the constructor parameter 'box'"):
        check_estimator(ChangesItsParameter, dims=(2,))


def test_check_estimator_rejects_a_fit_that_remembers_an_earlier_fit():
    with pytest.raises(AssertionError, match="fit does not forget earlier fits"):
        check_estimator(RemembersFirstBox, dims=(2,))


def test_check_estimator_checks_auto_level_and_reach():
    class BadLevel(BoxCounts):
        auto_level = 1.5

    class NamedLevel(BoxCounts):
        auto_level = "median"

    class BoolLevel(BoxCounts):
        auto_level = True

    class NegativeReach(BoxCounts):
        def reach(self, level):
            return -0.1

    class NaNReach(BoxCounts):
        def reach(self, level):
            return float("nan")

    for cls, message in (
        (BadLevel, "auto_level"),
        (NamedLevel, "auto_level"),
        (BoolLevel, "auto_level"),
        (NegativeReach, r"reach\(0.5\)"),
        (NaNReach, r"reach\(0.5\)"),
    ):
        with pytest.raises(AssertionError, match=message):
            check_estimator(cls, dims=(2,))

    class Declares(BoxCounts):
        auto_level = "contacts"

        def reach(self, level):
            return 0.14 if level <= 0.5 else None

    check_estimator(Declares, dims=(2,))


def test_capability_helpers_default_for_estimators_without_them():
    plain, declares = BoxCounts(), BoxCounts()
    declares.auto_level = "contacts"
    declares.reach = lambda level: 0.2
    assert auto_level_of(plain) == 0.5 and reach_of(plain, 0.5) is None
    assert auto_level_of(declares) == "contacts" and reach_of(declares, 0.5) == 0.2
