"""A Gaussian-process shape estimate whose uncertainty is the exploration target (paper Fig.
gp_svm, after Matsubara & Shibata 2016), with bounded update cost.

A latent function ``f`` with prior ``GP(m0, k)`` and the RBF kernel of eq. 11,
``k(x, z) = s_f^2 exp(-|x - z|^2 / sigma^2)``, observed through the binary contact labels
``t = 2y - 1`` in {-1, +1}. Two likelihoods:

- ``"probit"`` (default), a GP classifier: ``P(t | f) = Phi(t f)``, posterior by the Laplace
  approximation (Rasmussen & Williams 2006, Alg. 3.1-3.2), ``P(y=1|x) = Phi(mu / sqrt(1 + var))``.
- ``"gaussian"``, GP regression on the labels: ``t = f + e``, ``e ~ N(0, s^2)``,
  ``P(y=1|x) = Phi(mu / sqrt(var + s^2))``.

Either way the estimated shape is the zero level set of the posterior mean ``mu(x)``, since
``{P >= 0.5} = {mu >= 0}``, and the target mixes the latent variance ``var(x)`` (the paper's
GP target) with the boundary likelihood ``4 Phi(mu) (1 - Phi(mu))`` (see :meth:`GPShape.target`:
variance alone only covers the workspace, as it does not depend on the labels and is as low
next to a surface as in explored free space). The classifier is the default because
regression on one-sided data is biased: free samples far outnumber contacts near a
surface (a probe cannot sample the inside of a solid), and least squares moves the zero
level set into the object; the probit likelihood stops counting a free sample once it is
classified with confidence, much as the SVM's hinge loss does.

Why this approximation: an exact GP costs ``O(N^3)`` in the raw samples, which a closed loop
gathering thousands of them cannot refit at every update. Here the raw samples are counted
per cell of a fine grid (:class:`~ergoprobe.estimate.svm.CellStore`; the samples of one
label in one cell are one observation at the cell centre with weight ``w(count)``), and the
GP is the deterministic training conditional (DTC, Quinonero-Candela & Rasmussen 2005) on
a tensor grid of ``m`` inducing points covering the workspace. The kernel, the count grid
and the inducing grid are all separable, so ``K_um W K_mu`` is a chain of per-axis
contractions whose cost depends on the grids, not on the number of samples: in 2D a Newton
step costs ``O(G m_1^2 + N_1 m^2 + m^3)`` (``G = N_1 N_2`` count cells, ``m = m_1^2``
inducing points) at 10 samples or at 100,000, and updates warm-start from the previous mode.
Local GPs or a subset of data would also be bounded, but they seam the estimate or forget
samples; DTC keeps every sample. When the observations lie on the inducing points (count grid equal to
the inducing grid) DTC is the exact GP, which the tests check against scikit-learn
(regression) and a dense Laplace classifier.
Depends on numpy and scipy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.linalg import cho_factor, cho_solve, lapack
from scipy.special import log_ndtr, ndtr

from ergoprobe._threads import one_blas_thread
from ergoprobe._types import Array, GridValues, Points
from ergoprobe.errors import ConfigError
from ergoprobe.estimate.base import bounds_from_samples, check_samples, forget_fit
from ergoprobe.estimate.svm import CellStore
from ergoprobe.grid import Grid
from ergoprobe.registry import register_estimator

if TYPE_CHECKING:
    from ergoprobe.config import RunConfig

_JITTER = 1e-8  # added to each per-axis inducing Gram matrix K_i
WEIGHTS = ("sqrt", "count", "one")
LIKELIHOODS = ("probit", "gaussian")


def _cholesky(A: Array) -> Array:
    """Lower Cholesky factor (LAPACK ``dpotrf``; the upper triangle is left as garbage)."""
    L, info = lapack.dpotrf(A, lower=1, clean=0)
    if info != 0:
        raise np.linalg.LinAlgError(f"the GP system is not positive definite (dpotrf {info})")
    return L


def _positive(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | float) and bool(np.isfinite(v)) and v > 0


@dataclass(frozen=True)
class GPConfig:
    """Parameters of the GP shape estimate (``--estimator gp``).

    Attributes
    ----------
    sigma
        Kernel width of eq. 11, ``exp(-|x - z|^2 / sigma^2)`` (length scale ``sigma / sqrt(2)``).
    amplitude
        Prior variance ``s_f^2`` of the latent function. Large against the probit's unit
        noise: the classifier then fits the contacts closely (as the SVM with ``C = 10``).
    prior_mean
        ``m0``: the latent function far from every sample (negative: free space; with
        ``s_f = 10``, ``P = 0.31`` in unexplored space).
    likelihood
        ``"probit"`` (GP classifier, Laplace) or ``"gaussian"`` (regression on the labels).
    noise
        Label noise variance ``s^2`` of one raw sample, ``"gaussian"`` only.
    inducing, inducing_3d
        Inducing points per axis of the DTC approximation, 2D and 3D.
    cell, cell_3d
        Side of a count cell (deduplication) in workspace units, 2D and 3D.
    weight
        Weight ``w(c)`` of ``c`` samples of one label in one cell: ``"count"`` (the raw-sample
        likelihood), ``"sqrt"`` (a spot the probe rests on does not drown the rest) or ``"one"``.
    boundary
        Share ``beta`` of the boundary likelihood ``4 P (1 - P)`` in the target; the rest is
        the normalised variance ``var / s_f^2``. 0 gives the pure-variance target of the paper.
    newton_steps
        Most Laplace Newton steps per update (each warm-started from the previous update).
    """

    sigma: float = 0.1
    amplitude: float = 100.0
    prior_mean: float = -5.0
    likelihood: str = "probit"
    noise: float = 0.1
    inducing: int = 16
    inducing_3d: int = 10
    cell: float = 0.01
    cell_3d: float = 0.02
    weight: str = "sqrt"
    boundary: float = 0.9
    newton_steps: int = 10

    def __post_init__(self) -> None:
        from ergoprobe.validate import check_instance

        check_instance(self, "gp.")  # types, finite numbers of bounded size
        for name in ("sigma", "noise", "amplitude", "cell", "cell_3d"):
            v = getattr(self, name)
            if not _positive(v):
                raise ConfigError(f"must be a positive number, got {v!r}", key=f"gp.{name}")
        for name, lo in (("inducing", 2), ("inducing_3d", 2), ("newton_steps", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ConfigError(f"must be an integer >= {lo}, got {v!r}", key=f"gp.{name}")
        m0 = self.prior_mean
        if isinstance(m0, bool) or not (isinstance(m0, int | float) and np.isfinite(m0)):
            raise ConfigError(f"must be a finite number, got {m0!r}", key="gp.prior_mean")
        if self.weight not in WEIGHTS:
            raise ConfigError(f"must be one of {', '.join(WEIGHTS)}, got {self.weight!r}", key="gp.weight")
        if self.likelihood not in LIKELIHOODS:
            raise ConfigError(f"must be one of {', '.join(LIKELIHOODS)}, got {self.likelihood!r}", key="gp.likelihood")
        b = self.boundary
        if isinstance(b, bool) or not (isinstance(b, int | float) and 0.0 <= b <= 1.0):
            raise ConfigError(f"must be in [0, 1], got {b!r}", key="gp.boundary")

    def estimator_kwargs(self, dim: int) -> dict[str, Any]:
        """Keyword arguments of :class:`GPShape` for a ``dim``-dimensional workspace."""
        three = dim == 3
        return {
            "sigma": self.sigma,
            "amplitude": self.amplitude,
            "prior_mean": self.prior_mean,
            "likelihood": self.likelihood,
            "noise": self.noise,
            "inducing": self.inducing_3d if three else self.inducing,
            "cell": self.cell_3d if three else self.cell,
            "weight": self.weight,
            "boundary": self.boundary,
            "newton_steps": self.newton_steps,
        }


def _tables(axes: list[Array], Z: list[Array], g: float) -> list[Array]:
    """Unit RBF tables ``E_i[a, p] = exp(-g (x_{i,a} - z_{i,p})^2)``, one ``(N_i, m_i)`` per axis."""
    return [np.exp(-g * (a[:, None] - z[None, :]) ** 2) for a, z in zip(axes, Z, strict=True)]


def _pair(E: Array) -> Array:
    """``(N, m, m)`` products ``E[a, p] E[a, r]`` flattened to ``(N, m^2)``."""
    return (E[:, :, None] * E[:, None, :]).reshape(E.shape[0], -1)


def _reorder(T: Array, m_ax: list[int]) -> Array:
    """``(m_1^2, ..., m_n^2)`` pair layout -> ``(m, m)`` with ``m = prod m_i`` (C order)."""
    n = len(m_ax)
    T = T.reshape([k for mi in m_ax for k in (mi, mi)])
    return T.transpose([*range(0, 2 * n, 2), *range(1, 2 * n, 2)]).reshape(int(np.prod(m_ax)), -1)


def _unorder(S: Array, m_ax: list[int]) -> Array:
    """Inverse of :func:`_reorder`: ``(m, m)`` -> ``(m_1^2, ..., m_n^2)``."""
    n = len(m_ax)
    S = S.reshape(m_ax + m_ax)
    order = [k for i in range(n) for k in (i, n + i)]
    return S.transpose(order).reshape([mi * mi for mi in m_ax])


#: The defaults of the GP settings, which the constructor shares.
_GP = GPConfig()


class GPShape:
    """GP shape estimate on counted cells with a tensor grid of inducing points (DTC).

    Parameters
    ----------
    sigma
        Kernel width of eq. 11.
    amplitude
        Prior variance ``s_f^2``.
    prior_mean
        Constant prior mean ``m0`` of the latent function.
    likelihood
        ``"probit"`` or ``"gaussian"``.
    noise
        Label noise variance ``s^2`` per raw sample (``"gaussian"``).
    inducing
        Inducing points per axis (the cell centres of a grid over ``bounds``); ``None``: 16 in
        2D, 10 in 3D.
    cell
        Side of a count cell; ``None``: 0.01 in 2D, 0.02 in 3D.
    weight
        ``"count"``, ``"sqrt"`` or ``"one"`` (see :class:`GPConfig`).
    boundary
        Share of the boundary likelihood in :meth:`target`.
    newton_steps
        Most Newton steps per :meth:`partial_fit` (``fit`` iterates to convergence).
    margin
        Width of the strip along the workspace walls left out of the target (a probe kept
        off the walls by the controller's barrier cannot reduce the variance there).
    bounds
        ``(n, 2)`` workspace box; when ``None``, each :meth:`fit` takes it from its samples
        (padded 5 %) and a :meth:`partial_fit` on an unfitted estimator from its first batch.
    tol
        Newton convergence: the largest change of ``f`` at the observations.

    Attributes
    ----------
    fitted_ : bool
        True once both classes were seen.
    bounds_ : numpy.ndarray
        ``(n, 2)`` box of the count and inducing grids (``bounds``, or taken from the samples).
    alpha_ : numpy.ndarray
        ``(m,)`` inducing weights, ``mu(x) = m0 + k_u(x)^T alpha_``.
    Sigma_ : numpy.ndarray
        ``(m, m)`` ``(K_uu + K_um W K_mu)^-1``, the inducing-space posterior covariance factor.
    newton_steps_ : int
        Newton steps taken by the last update (0 for regression).
    n_samples_, n_train_ : int
        Raw samples seen; occupied (cell, label) pairs.

    :meth:`fit` forgets everything from earlier fits (scikit-learn's rule); the parameters
    are never changed.
    """

    auto_level = 0.5
    """``estimate_level = "auto"`` keeps the paper's ``{P >= 0.5} = {mu >= 0}``. The GP's
    posterior far from data is its prior, which lies above a level anchored at the surface
    contacts: anchoring would fill the unexplored workspace."""

    def __init__(
        self,
        sigma: float = _GP.sigma,
        amplitude: float = _GP.amplitude,
        prior_mean: float = _GP.prior_mean,
        likelihood: str = _GP.likelihood,
        noise: float = _GP.noise,
        inducing: int | None = None,
        cell: float | None = None,
        weight: str = _GP.weight,
        boundary: float = _GP.boundary,
        newton_steps: int = _GP.newton_steps,
        margin: float = 0.0,
        bounds: Array | None = None,
        tol: float = 1e-4,
    ):
        if weight not in WEIGHTS:
            raise ValueError(f"weight must be one of {WEIGHTS}, got {weight!r}")
        if likelihood not in LIKELIHOODS:
            raise ValueError(f"likelihood must be one of {LIKELIHOODS}, got {likelihood!r}")
        if not 0.0 <= boundary <= 1.0:
            raise ValueError(f"boundary must be in [0, 1], got {boundary}")
        self.sigma = sigma
        self.amplitude = amplitude
        self.prior_mean = prior_mean
        self.likelihood = likelihood
        self.noise = noise
        self.inducing = inducing
        self.cell = cell
        self.weight = weight
        self.boundary = boundary
        self.newton_steps = newton_steps
        self.margin = margin
        self.bounds = None if bounds is None else np.asarray(bounds, dtype=float)
        self.tol = tol
        self._reset()

    def _reset(self) -> None:
        """Back to the unfitted state: everything earlier fits computed is dropped."""
        forget_fit(self)
        self.fitted_ = False
        self.store_: CellStore | None = None
        self._cache: tuple[int, Grid, Array, Array] | None = None
        self._version = 0

    def reach(self, level: float) -> float | None:
        """``None``: the reported estimate is not restricted around the samples (the prior
        mean, not the data, sets the posterior far from all samples)."""
        return None

    # -- data ------------------------------------------------------------------------------------
    def _ensure_store(self, X: Points) -> CellStore:
        if self.store_ is None:
            self.bounds_ = bounds_from_samples(X) if self.bounds is None else self.bounds.copy()
            L = self.bounds_[:, 1] - self.bounds_[:, 0]
            three = len(L) == 3
            cell = self.cell if self.cell is not None else (_GP.cell_3d if three else _GP.cell)
            m1 = self.inducing if self.inducing is not None else (_GP.inducing_3d if three else _GP.inducing)
            shape = tuple(max(1, int(np.ceil(Li / cell - 1e-9))) for Li in L)
            self.store_ = CellStore(Grid(self.bounds_, shape))
            self.inducing_grid_ = Grid(self.bounds_, (m1,) * len(L))
            self._setup()
        return self.store_

    def _setup(self) -> None:
        # everything that depends only on the grids: tables, K_uu and its per-axis factors
        assert self.store_ is not None
        g, Z = 1.0 / self.sigma**2, self.inducing_grid_.axes
        self._m_ax = [len(z) for z in Z]
        self._E = _tables(list(self.store_.grid.axes), list(Z), g)
        self._G = [_pair(e) for e in self._E]
        # K_uu = s_f^2 (K_1 + eps I) (x) ... (x) (K_n + eps I), exactly separable
        Ku = [np.exp(-g * (z[:, None] - z[None, :]) ** 2) + _JITTER * np.eye(len(z)) for z in Z]
        Kuu = Ku[0]
        for K in Ku[1:]:
            Kuu = np.kron(Kuu, K)
        self._Kuu = self.amplitude * Kuu
        self._Ku_chol = [cho_factor(K, lower=True) for K in Ku]
        self.alpha_ = np.zeros(int(np.prod(self._m_ax)))

    def fit(self, X: Points, y: Array) -> GPShape:
        """Fit on all samples ``X`` ``(m, n)`` with labels ``y`` ``(m,)`` in {0, 1}."""
        X, y = check_samples(X, y, None if self.bounds is None else self.bounds.shape[0])
        self._reset()
        self._ensure_store(X).add(X, y)
        with one_blas_thread():
            return self._refit(max_steps=100)

    def partial_fit(self, X: Points, y: Array) -> GPShape:
        """Add samples and refit, warm-started (the same mode as :meth:`fit` once converged)."""
        n = self.store_.grid.n if self.store_ is not None else (None if self.bounds is None else self.bounds.shape[0])
        X, y = check_samples(X, y, n)
        self._ensure_store(X).add(X, y)
        with one_blas_thread():
            return self._refit(max_steps=self.newton_steps)

    # -- fit -------------------------------------------------------------------------------------
    def _on_cells(self, a: Array) -> Array:
        """``K_fu a = s_f^2 sum_p a_p prod_i E_i`` at every count cell, ``store.grid.shape``."""
        out = self.amplitude * a.reshape(self._m_ax)
        for e in self._E:
            out = np.tensordot(out, e, axes=([0], [1]))
        return out

    def _gram(self, W: Array) -> Array:
        """``E^T diag(W) E`` ``(m, m)`` for cell weights ``W`` on the count grid, separably."""
        T = W
        for G in self._G:
            T = np.tensordot(T, G, axes=([0], [0]))  # count axis out, (m_i, m_i) pair in
        return _reorder(T, self._m_ax)

    def _project(self, V: Array) -> Array:
        """``E^T V`` ``(m,)`` for cell values ``V``."""
        b = V
        for e in self._E:
            b = np.tensordot(b, e, axes=([0], [0]))
        return b.reshape(-1)

    def _probit_terms(self, f: Array, wp: Array, wn: Array) -> tuple[Array, Array, float]:
        """Gradient, ``W = -d^2 log p / df^2`` and log-likelihood of the probit cells."""
        grad = np.zeros_like(f)
        W = np.zeros_like(f)
        loglik = 0.0
        for w, t in ((wp, 1.0), (wn, -1.0)):
            sel = w > 0
            z = t * f[sel]
            lc = log_ndtr(z)
            r = np.exp(-0.5 * z * z - 0.5 * np.log(2 * np.pi) - lc)  # N(z) / Phi(z)
            grad[sel] += w[sel] * t * r  # d log Phi(t f) / df
            W[sel] += w[sel] * r * (r + z)  # R&W eq. 3.16 (probit)
            loglik += float(np.sum(w[sel] * lc))
        return grad, W, loglik

    def _refit(self, max_steps: int) -> GPShape:
        store = self.store_
        assert store is not None
        self._version += 1
        self._cache = None
        cnt = store.count  # (2, G): per label, per count cell
        n_pos, n_all = float(cnt[1].sum()), float(cnt.sum())
        self.n_samples_ = store.n_samples
        self.n_train_ = int(np.count_nonzero(cnt))
        if not (0 < n_pos < n_all):
            self.fitted_ = False
            self.rate_ = (n_pos + 1.0) / (n_all + 2.0)
            return self
        w = {"sqrt": np.sqrt(cnt), "count": cnt, "one": (cnt > 0).astype(float)}[self.weight]
        shape = store.grid.shape
        wn, wp = w[0].reshape(shape), w[1].reshape(shape)
        sf2, m0 = self.amplitude, self.prior_mean
        if self.likelihood == "gaussian":
            # t = f + e, e ~ N(0, s^2 / w): precision W, precision-weighted residual V
            W = (wp + wn) / self.noise
            V = (wp * (1.0 - m0) + wn * (-1.0 - m0)) / self.noise
            A = self._Kuu + sf2 * sf2 * self._gram(W)
            L = _cholesky(A)
            # alpha = Sigma K_um Lambda^-1 (t - m0), Sigma = (K_uu + K_um Lambda^-1 K_mu)^-1
            self.alpha_ = cho_solve((L, True), sf2 * self._project(V))
            self.newton_steps_ = 0
        else:
            self._laplace(wp, wn, max_steps)
            L = self._L
        inv, info = lapack.dpotri(L, lower=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"dpotri failed ({info})")
        self.Sigma_ = np.tril(inv) + np.tril(inv, -1).T  # (K_uu + K_um W K_mu)^-1
        self._Sigma_pairs = _unorder(self.Sigma_, self._m_ax)
        self.fitted_ = True
        return self

    def _laplace(self, wp: Array, wn: Array, max_steps: int) -> None:
        """Newton iterations for the Laplace mode (R&W Alg. 3.1) in the inducing weights.

        With ``f = m0 + K_fu a``, maximise ``Psi(a) = sum log Phi(t f) - a^T K_uu a / 2``;
        a Newton step is the weighted regression ``(K_uu + K_uf W K_fu) a' = K_uf (W (f - m0) + grad)``.
        """
        sf2, m0 = self.amplitude, self.prior_mean
        a = self.alpha_
        f = m0 + self._on_cells(a)
        grad, W, ll = self._probit_terms(f, wp, wn)
        psi = ll - 0.5 * float(a @ self._Kuu @ a)
        occupied = (wp + wn) > 0
        steps = 0
        for steps in range(1, max_steps + 1):  # noqa: B007
            A = self._Kuu + sf2 * sf2 * self._gram(W)
            L = _cholesky(A)
            a_new = cho_solve((L, True), sf2 * self._project(W * (f - m0) + grad))
            step, t = a_new - a, 1.0
            while True:  # backtracking on Psi keeps the iteration monotone
                a_try = a + t * step
                f_try = m0 + self._on_cells(a_try)
                grad_t, W_t, ll_t = self._probit_terms(f_try, wp, wn)
                psi_t = ll_t - 0.5 * float(a_try @ self._Kuu @ a_try)
                if psi_t >= psi - 1e-12 * abs(psi) or t < 1e-3:
                    break
                t *= 0.5
            df = float(np.max(np.abs(f_try - f)[occupied]))
            a, f, grad, W, psi = a_try, f_try, grad_t, W_t, psi_t
            if df < self.tol:
                break
        # the predictive covariance uses the last factorisation: W a step (< tol in f) from the mode
        self._L = L
        self.alpha_ = a
        self.newton_steps_ = steps

    # -- posterior -------------------------------------------------------------------------------
    def _latent_noise(self) -> float:
        # P(y=1|x) = Phi(mu / sqrt(var + c)): c = 1 for the probit likelihood, s^2 for regression
        return 1.0 if self.likelihood == "probit" else self.noise

    def posterior(self, X: Points) -> tuple[Array, Array]:
        """Latent posterior mean ``mu`` and variance ``var`` at ``X`` ``(m, n)``, each ``(m,)``.

        DTC: ``mu = m0 + K_*u alpha``, ``var = k_** - Q_** + K_*u Sigma K_u*`` with
        ``Sigma = (K_uu + K_um W K_mu)^-1`` and ``Q_** = K_*u K_uu^-1 K_u*``.
        """
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if not self.fitted_:
            return np.full(X.shape[0], float(self.prior_mean)), np.full(X.shape[0], float(self.amplitude))
        with one_blas_thread():
            return self._posterior(X)

    def _posterior(self, X: Points) -> tuple[Array, Array]:
        sf2 = self.amplitude
        E = _tables([X[:, i] for i in range(X.shape[1])], list(self.inducing_grid_.axes), 1.0 / self.sigma**2)
        k = E[0]
        for e in E[1:]:
            k = (k[:, :, None] * e[:, None, :]).reshape(k.shape[0], -1)
        k = sf2 * k  # (N, m)
        mu = self.prior_mean + k @ self.alpha_
        var = sf2 - sf2 * np.prod(self._q(E), axis=0) + np.einsum("nm,nm->n", k @ self.Sigma_, k)
        return mu, np.maximum(var, 0.0)

    def grid_posterior(self, grid: Grid) -> tuple[GridValues, GridValues]:
        """``mu`` and ``var`` at the cell centres of ``grid``, each ``grid.shape`` (cached per fit)."""
        if not self.fitted_:
            return np.full(grid.shape, float(self.prior_mean)), np.full(grid.shape, float(self.amplitude))
        c = self._cache
        if c is not None and c[0] == self._version and c[1] is grid:
            return c[2], c[3]
        with one_blas_thread():
            mu, var = self._grid_posterior(grid)
        self._cache = (self._version, grid, mu, var)
        return mu, var

    def _grid_posterior(self, grid: Grid) -> tuple[GridValues, GridValues]:
        sf2 = self.amplitude
        E = _tables(list(grid.axes), list(self.inducing_grid_.axes), 1.0 / self.sigma**2)
        mu = self.prior_mean + self._contract_alpha(E)
        # K_*u Sigma K_u* = s_f^4 sum E_1[a,p] E_1[a,r] ... Sigma[(p..), (r..)], axis by axis in pairs
        S = self._Sigma_pairs
        for e in E:
            S = np.tensordot(S, _pair(e), axes=([0], [1]))
        Q = np.ones(())
        for qi in self._q(E):
            Q = np.multiply.outer(Q, qi)
        var = np.maximum(sf2 - sf2 * Q + sf2 * sf2 * S, 0.0)
        return mu, var

    def _q(self, E: list[Array]) -> list[Array]:
        """Per-axis factors of ``Q_** / s_f^2 = prod_i e_i^T (K_i + eps I)^-1 e_i``, each ``(N_i,)``."""
        return [np.einsum("ap,pa->a", e, cho_solve(c, e.T)) for e, c in zip(E, self._Ku_chol, strict=True)]

    def _contract_alpha(self, E: list[Array]) -> Array:
        out = self.amplitude * self.alpha_.reshape(self._m_ax)
        for e in E:
            out = np.tensordot(out, e, axes=([0], [1]))
        return out

    # -- the estimator interface -------------------------------------------------------------------
    def decision_function(self, X: Points) -> Array:
        """``phi_hat(x) = mu(x)``: the shape is its zero level set, ``(m,)``."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if not self.fitted_:
            return np.full(X.shape[0], -1.0)
        return self.posterior(X)[0]

    def predict_proba(self, X: Points) -> Array:
        """``P(y=1|x) = Phi(mu / sqrt(var + c))``, ``(m,)`` (``c = 1`` probit, ``s^2`` regression)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if not self.fitted_:
            return np.full(X.shape[0], getattr(self, "rate_", 0.5))
        mu, var = self.posterior(X)
        return ndtr(mu / np.sqrt(var + self._latent_noise()))

    def grid_decision(self, grid: Grid) -> GridValues:
        if not self.fitted_:
            return np.full(grid.shape, -1.0)
        return self.grid_posterior(grid)[0]

    def grid_proba(self, grid: Grid) -> GridValues:
        if not self.fitted_:
            return np.full(grid.shape, getattr(self, "rate_", 0.5))
        mu, var = self.grid_posterior(grid)
        return ndtr(mu / np.sqrt(var + self._latent_noise()))

    def target(self, grid: Grid, proba: GridValues | None = None) -> GridValues:
        """Unnormalised target on ``grid``: ``(1 - beta) var / sum var + beta b / sum b``.

        ``var`` is the latent predictive variance (the paper's GP target) and
        ``b = 4 Phi(mu) (1 - Phi(mu))`` the boundary likelihood: 1 on the estimated boundary
        ``mu = 0``, vanishing a few probit units away from it (unlike the predictive ``P``, it
        does not spread over unexplored space; covering that is the variance's job). Each is
        normalised to unit mass, so ``beta`` is the share of the target on the boundary. Both
        are zero in the wall strip of width ``margin``. Uniform until fitted; ``proba`` is
        not needed (accepted for the interface).
        """
        if not self.fitted_:
            return np.ones(grid.shape)
        mu, var = self.grid_posterior(grid)
        Pm = ndtr(mu)
        b = 4.0 * Pm * (1.0 - Pm)
        v = var.copy()
        if self.margin > 0:
            for i, ax in enumerate(grid.axes):
                off = (ax < grid.bounds[i, 0] + self.margin) | (ax > grid.bounds[i, 1] - self.margin)
                index = [slice(None)] * grid.n
                index[i] = off
                v[tuple(index)] = 0.0
                b[tuple(index)] = 0.0
        beta = self.boundary
        return (1.0 - beta) * v / max(float(v.sum()), 1e-300) + beta * b / max(float(b.sum()), 1e-300)


@register_estimator("gp", settings=GPConfig)
def make_gp(bounds: Array, config: RunConfig) -> GPShape:
    """The GP estimate, whose target is its own uncertainty (paper Fig. gp_svm)."""
    # the target leaves out the wall strip that the controller's barrier keeps the probe from
    kw = config.settings("gp").estimator_kwargs(bounds.shape[0])
    return GPShape(bounds=bounds, margin=config.settings("esac").barrier_margin, **kw)
