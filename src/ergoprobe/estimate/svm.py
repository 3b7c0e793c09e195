"""The fast SVM + Platt shape estimate (paper eqs. 10-12) with bounded update cost.

Raw samples stream into a :class:`CellStore`: per grid cell and label, a count and the sum
of positions. A fit sees at most two points per cell (the mean position of each label,
weighted by its count), so its cost is bounded by the workspace resolution, not by how long
the probe explores; no quantisation bias, because the points are the cells' mean positions.
The RBF kernel is separable, ``exp(-|x-z|^2/sigma^2) = prod_i exp(-(x_i-z_i)^2/sigma^2)``, so
the decision function on a tensor grid is a chain of small matrix products.
Platt's ``A, B`` are fitted on the training decision values (no cross-validation in the
hot loop), warm-started from the previous update. Depends on numpy and scikit-learn.
"""

from __future__ import annotations

import numpy as np

from ergoprobe._types import Array, GridValues, Points
from ergoprobe.estimate.base import check_samples
from ergoprobe.estimate.platt import platt_fit, platt_proba
from ergoprobe.grid import Grid


class CellStore:
    """Bounded summary of the raw samples: per (cell, label) a count and a position sum.

    Parameters
    ----------
    grid
        The deduplication grid over the workspace.
    """

    def __init__(self, grid: Grid):
        self.grid = grid
        self.count = np.zeros((2, grid.size))
        self.sum = np.zeros((grid.n, 2, grid.size))  # axis-major: each sum[i] is contiguous
        self.n_samples = 0

    def add(self, X: Points, y: Array) -> None:
        """Add samples ``X`` ``(m, n)`` with labels ``y`` ``(m,)``."""
        if X.shape[0] == 0:
            return
        idx = self.grid.cell_index(X)
        flat = y.astype(np.int64) * self.grid.size + idx
        size2 = 2 * self.grid.size
        self.count += np.bincount(flat, minlength=size2).reshape(2, -1)
        for i in range(self.grid.n):
            self.sum[i] += np.bincount(flat, weights=X[:, i], minlength=size2).reshape(2, -1)
        self.n_samples += X.shape[0]

    def points(self) -> tuple[Points, Array, Array]:
        """Training set: mean positions ``(p, n)``, labels ``(p,)`` and counts ``(p,)``."""
        lab, cell = np.nonzero(self.count)
        cnt = self.count[lab, cell]
        X = self.sum[:, lab, cell].T / cnt[:, None]
        return X, lab.astype(np.int8), cnt


class FastSVM:
    """RBF SVM on deduplicated cells, separable grid evaluation, our own Platt fit.

    Parameters
    ----------
    sigma
        Kernel width of eq. 11, ``K(x_k, x) = exp(-|x_k - x|^2 / sigma^2)``.
    C
        SVM box constraint per unit weight.
    cell
        Side of a deduplication cell in workspace units.
    weight
        How a deduplicated point is weighted: ``"sqrt"`` (``sqrt(count)``, default: a spot the
        probe rests on does not drown the rest), ``"count"`` (the raw-sample objective) or
        ``"one"``.
    bounds
        ``(n, 2)`` workspace box; taken from the first samples' grid if given to ``fit`` via
        :meth:`set_bounds`.
    """

    def __init__(
        self,
        sigma: float = 0.07,
        C: float = 10.0,
        cell: float = 0.01,
        weight: str = "sqrt",
        bounds: Array | None = None,
    ):
        if weight not in ("sqrt", "count", "one"):
            raise ValueError(f"weight must be 'sqrt', 'count' or 'one', got {weight!r}")
        self.sigma = sigma
        self.C = C
        self.cell = cell
        self.weight = weight
        self.bounds = None if bounds is None else np.asarray(bounds, dtype=float)
        self.fitted_ = False
        self.store_: CellStore | None = None
        self._platt: tuple[float, float] | None = None

    # -- data ----------------------------------------------------------------------------------
    def _ensure_store(self, X: Points) -> CellStore:
        if self.store_ is None:
            if self.bounds is None:
                lo, hi = X.min(0), X.max(0)
                pad = np.maximum(hi - lo, 1e-3) * 0.05
                self.bounds = np.stack([lo - pad, hi + pad], 1)
            L = self.bounds[:, 1] - self.bounds[:, 0]
            shape = tuple(max(1, int(np.ceil(Li / self.cell))) for Li in L)
            self.store_ = CellStore(Grid(self.bounds, shape))
        return self.store_

    def fit(self, X: Points, y: Array) -> FastSVM:
        X, y = check_samples(X, y)
        self.store_ = None
        self._platt = None
        self._ensure_store(X).add(X, y)
        return self._refit()

    def partial_fit(self, X: Points, y: Array) -> FastSVM:
        X, y = check_samples(X, y, None if self.store_ is None else self.store_.grid.n)
        self._ensure_store(X).add(X, y)
        return self._refit()

    # -- fit -------------------------------------------------------------------------------------
    def _refit(self) -> FastSVM:
        from sklearn.svm import SVC

        store = self.store_
        assert store is not None
        Xc, yc, cnt = store.points()
        n_pos, n_all = float(cnt[yc == 1].sum()), float(cnt.sum())
        self.n_samples_ = store.n_samples
        self.n_train_ = int(Xc.shape[0])
        if not (0 < n_pos < n_all):
            self.fitted_ = False
            self.rate_ = (n_pos + 1.0) / (n_all + 2.0)
            return self
        w = {"sqrt": np.sqrt(cnt), "count": cnt, "one": np.ones_like(cnt)}[self.weight]
        svc = SVC(kernel="rbf", gamma=1.0 / self.sigma**2, C=self.C, tol=1e-3)
        svc.fit(Xc, yc, sample_weight=w)
        self.support_vectors_ = svc.support_vectors_
        self.dual_coef_ = svc.dual_coef_[0]
        self.intercept_ = float(svc.intercept_[0])
        self.fitted_ = True
        f = self.decision_function(Xc)
        self._platt = platt_fit(f, yc, w, init=self._platt)
        self.A_, self.B_ = self._platt
        return self

    # -- evaluation ------------------------------------------------------------------------------
    def decision_function(self, X: Points) -> Array:
        """``phi_hat(x) = sum_k alpha_k y_k K(x_k, x) + b`` (eq. 10), ``(m,)``."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if not self.fitted_:
            return np.full(X.shape[0], -1.0)
        g = 1.0 / self.sigma**2
        d2 = (
            np.sum(X * X, 1)[:, None] - 2.0 * X @ self.support_vectors_.T + np.sum(self.support_vectors_**2, 1)[None, :]
        )
        return np.exp(-g * np.maximum(d2, 0.0)) @ self.dual_coef_ + self.intercept_

    def predict_proba(self, X: Points) -> Array:
        """``P(y=1|x)`` by eq. 12, ``(m,)``."""
        if not self.fitted_:
            return np.full(np.atleast_2d(X).shape[0], getattr(self, "rate_", 0.5))
        return platt_proba(self.decision_function(X), self.A_, self.B_)

    def grid_decision(self, grid: Grid) -> GridValues:
        """``phi_hat`` on a tensor grid by separable kernel products, ``grid.shape``."""
        if not self.fitted_:
            return np.full(grid.shape, -1.0)
        g = 1.0 / self.sigma**2
        sv = self.support_vectors_
        # E_i[a, s] = exp(-(x_{i,a} - sv_{s,i})^2 / sigma^2), one (N_i, n_sv) table per axis
        E = [np.exp(-g * (grid.axes[i][:, None] - sv[None, :, i]) ** 2) for i in range(grid.n)]
        if grid.n == 2:
            out = (E[0] * self.dual_coef_) @ E[1].T
        else:
            out = np.einsum("as,bs,cs->abc", E[0] * self.dual_coef_, E[1], E[2], optimize=True)
        return out + self.intercept_

    def grid_proba(self, grid: Grid) -> GridValues:
        if not self.fitted_:
            return np.full(grid.shape, getattr(self, "rate_", 0.5))
        return platt_proba(self.grid_decision(grid), self.A_, self.B_)

    def target(self, grid: Grid, proba: GridValues | None = None) -> GridValues:
        """The posterior ``P(y=1|x)`` on the grid (paper section IV-B)."""
        return self.grid_proba(grid) if proba is None else proba
