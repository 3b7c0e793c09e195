"""The paper-faithful estimator: scikit-learn's RBF SVC refitted on every raw sample, its
probabilities from 5-fold cross-validated Platt scaling, ``predict_proba`` on the grid.

This is the reference that the fast estimator (:mod:`ergoprobe.estimate.svm`) is measured
against; its update cost grows with the number of samples. Depends on scikit-learn.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ergoprobe._types import Array, GridValues, Points
from ergoprobe.estimate.base import check_samples, forget_fit
from ergoprobe.estimate.svm import _DEFAULTS, EstimatorConfig
from ergoprobe.grid import Grid
from ergoprobe.registry import register_estimator

if TYPE_CHECKING:
    from ergoprobe.config import RunConfig


class PaperSVM:
    """``SVC(kernel="rbf")`` + cross-validated sigmoid calibration on all raw samples.

    Parameters
    ----------
    sigma
        Kernel width of eq. 11, ``K(x_k, x) = exp(-|x_k - x|^2 / sigma^2)``.
    C
        SVM box constraint.
    random_state
        Seed of the cross-validation folds.

    :meth:`fit` forgets everything from earlier fits (scikit-learn's rule); the parameters
    are never changed.
    """

    auto_level = 0.5
    """``estimate_level = "auto"`` keeps the paper's ``P = 0.5``: the cross-validated Platt
    posterior (the sigmoid fitted on held-out decision values) already lies at or above 0.5
    at the surface contacts, so ``{P >= 0.5}`` reaches them without anchoring the level."""

    def __init__(self, sigma: float = _DEFAULTS.sigma, C: float = _DEFAULTS.C, random_state: int = 0):
        self.sigma = sigma
        self.C = C
        self.random_state = random_state
        self._reset()

    def _reset(self) -> None:
        """Back to the unfitted state: everything earlier fits computed is dropped."""
        forget_fit(self)
        self.fitted_ = False
        self._X = np.empty((0, 0))
        self._y = np.empty(0, dtype=np.int8)

    def reach(self, level: float) -> float | None:
        """``None``: the reported estimate is not restricted around the samples."""
        return None

    def _model(self):
        from sklearn.calibration import CalibratedClassifierCV
        from sklearn.model_selection import StratifiedKFold
        from sklearn.svm import SVC

        svc = SVC(kernel="rbf", gamma=1.0 / self.sigma**2, C=self.C)
        # the same procedure as SVC(probability=True): Platt scaling on 5-fold CV decision values
        cv = StratifiedKFold(5, shuffle=True, random_state=self.random_state)
        return CalibratedClassifierCV(svc, method="sigmoid", cv=cv, ensemble=False)

    def fit(self, X: Points, y: Array) -> PaperSVM:
        X, y = check_samples(X, y)
        self._reset()
        self._X, self._y = X.copy(), y.copy()
        return self._refit()

    def partial_fit(self, X: Points, y: Array) -> PaperSVM:
        X, y = check_samples(X, y, self._X.shape[1] if self._X.size else None)
        self._X = X.copy() if self._X.size == 0 else np.vstack([self._X, X])
        self._y = np.concatenate([self._y, y])
        return self._refit()

    def _refit(self) -> PaperSVM:
        counts = np.bincount(self._y, minlength=2) if self._y.size else np.zeros(2, int)
        self.n_samples_ = int(self._y.size)
        # 5-fold CV needs at least 5 samples of each class
        if counts.min() < 5:
            self.fitted_ = False
            self.rate_ = float((counts[1] + 1) / (counts.sum() + 2))
            return self
        self.model_ = self._model().fit(self._X, self._y)
        self.fitted_ = True
        return self

    def decision_function(self, X: Points) -> Array:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if not self.fitted_:
            return np.full(X.shape[0], -1.0)
        return self.model_.calibrated_classifiers_[0].estimator.decision_function(X)

    def predict_proba(self, X: Points) -> Array:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if not self.fitted_:
            return np.full(X.shape[0], self.rate_ if hasattr(self, "rate_") else 0.5)
        return self.model_.predict_proba(X)[:, 1]

    def grid_decision(self, grid: Grid) -> GridValues:
        return self.decision_function(grid.points).reshape(grid.shape)

    def grid_proba(self, grid: Grid) -> GridValues:
        return self.predict_proba(grid.points).reshape(grid.shape)

    def target(self, grid: Grid, proba: GridValues | None = None) -> GridValues:
        """The posterior ``P(y=1|x)`` on the grid (paper section IV-B)."""
        return self.grid_proba(grid) if proba is None else proba


@register_estimator("svm-paper", settings=EstimatorConfig, key="svm")
def make_paper_svm(bounds: Array, config: RunConfig) -> PaperSVM:
    """The paper-faithful reference: scikit-learn's SVC refitted on every sample, 5-fold Platt."""
    s = config.settings("svm")
    return PaperSVM(sigma=s.sigma_for(bounds.shape[0]), C=s.C)
