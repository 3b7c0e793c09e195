"""The fast SVM + Platt shape estimate (paper eqs. 10-12) with bounded update cost.

The paper fits a kernel SVM with the RBF kernel of eq. 11,
``K(x, z) = exp(-|x - z|^2 / sigma^2)``, to all raw samples at every update; its cost grows
with the samples. Here the same kernel machine is trained in the primal, on a fixed grid:

1. Raw samples stream into a :class:`CellStore`: per grid cell and label a count. A sample
   stands at the centre of its cell (the default cell, 0.0075 of a unit workspace, is a
   tenth of ``sigma``), so the training set never holds more than two points per cell.
2. The RBF kernel is separable, ``K(x, z) = prod_i k(x_i, z_i)``. On the tensor grid its
   Gram matrix is ``K_1 (x) ... (x) K_n`` with one small ``(N_i, N_i)`` matrix per axis.
   With ``K_i = U_i S_i U_i^T`` (eigenvalues below ``rank_tol * max`` dropped), the feature
   map ``P_i = U_i S_i^(1/2)`` is exact on the grid: every kernel expansion
   ``phi_hat = sum_c alpha_c K(c, .) + b`` over grid cells is ``phi_hat = V x_1 P_1 ... x_n P_n + b``
   with RKHS norm ``|V|_F``. The Gaussian's spectrum decays fast, so ``P_i`` has only about
   ``3 L_i / sigma`` columns.
3. The L2-loss SVM (squared hinge; Chapelle 2007, "Training a support vector machine in the
   primal") is fitted by Newton's method on the active set, each Newton system solved by
   preconditioned conjugate gradients whose products are a few small matrix products on the
   grid; warm-started from the previous update, an update typically costs one Newton step.
4. Platt's ``A, B`` (eq. 12) are fitted on the training cells' decision values by our own
   weighted Newton method, warm-started too.

Evaluation off the training grid (the target grid, the evaluation grid, single points) uses
the Nystroem extension ``k(x_i, grid_i) U_i S_i^(-1/2)``, exact at the grid nodes.
The update cost depends on the grid, never on the number of samples.
Depends on numpy and scipy (sparse).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.sparse import csr_matrix

from ergoprobe._threads import one_blas_thread
from ergoprobe._types import Array, GridValues, Points
from ergoprobe.budget import check_svm_grid
from ergoprobe.errors import ConfigError
from ergoprobe.estimate.base import bounds_from_samples, check_samples, forget_fit
from ergoprobe.estimate.platt import platt_fit, platt_proba
from ergoprobe.grid import Grid
from ergoprobe.registry import register_estimator
from ergoprobe.validate import check_instance, rule

if TYPE_CHECKING:
    from ergoprobe.config import RunConfig

WEIGHTS = ("count", "balanced", "sqrt", "one")
OPERATORS = ("auto", "grid", "sampled")
#: ``operator = "auto"``: the largest share of the training grid's cells that may hold samples
#: for the Newton iteration to run on them alone, per dimension. In 2D the whole-grid product
#: is two matrix products (compute bound) and the sampled one is memory bound per cell: on the
#: square's 134^2 training grid they cost the same between 16 % and 21 % of the cells (60 to
#: 90 s of exploration). In 3D the whole-grid product costs ``N^3 r`` (docs/3d.md).
SAMPLED_SHARE = {2: 0.15, 3: 0.3}
PRECISIONS = ("float64", "float32")
CG_STEPS = 10  # conjugate-gradient steps of one streaming update (2D)
RANK_TOL = 1e-9  # relative eigenvalue cut of the per-axis feature maps (2D)


@dataclass(frozen=True)
class EstimatorConfig:
    """Shape-estimator parameters.

    Attributes
    ----------
    sigma
        RBF kernel width of eq. 11 in workspace units.
    C
        SVM box constraint.
    cell
        Training-grid cell side of the fast estimator (workspace units).
    weight
        How the fast estimator weighs a cell's samples: ``count``, ``balanced``, ``sqrt`` or ``one``
        (see :class:`ergoprobe.estimate.svm.FastSVM`).
    sigma_3d, cell_3d
        The same in 3D scenes (``None``: as in 2D). 3D gets fewer samples per unit of
        surface in the same time, so a wider kernel spreads each contact further along it.
    C_3d
        ``C`` in 3D scenes (``None``: as in 2D). A 3D training cell is coarser and gathers
        more readings than a 2D one (a team or a tactile array more still), and their loss
        outweighed the kernel's smoothness: on the torus at 40 s any value from 3 to 7 lifts
        the median volume IoU over 6 starts by about 0.02 over 10, and 5 is the middle of that
        range (docs/3d.md).
    weight_3d
        ``weight`` in 3D scenes (``None``: as in 2D). ``"sqrt"`` keeps the many free readings
        of a 3D cell beside a surface from outvoting its contacts as a lower ``C_3d`` does;
        it did less well on the torus and the held-out solids (docs/3d.md).
    operator
        Where the fast estimator's Newton iteration evaluates the feature map: ``auto``
        (on the sampled cells while they are few, see :data:`SAMPLED_SHARE` and
        :class:`SampledOperator`), ``grid`` (every training cell, the straightforward path)
        or ``sampled``. The iterates are the same.
    cg_steps_3d
        Conjugate-gradient steps of one streaming update in 3D; ``None``: as in 2D (10). Fewer
        make the update cheaper but let the estimate lag: 4 gave the torus a median volume
        IoU of 0.830 over 5 random starts against 0.885 with 10 (docs/3d.md).
    rank_tol_3d
        In 3D, eigenvalues of the per-axis Gram matrices below this share of the largest are
        dropped from the feature map (2D: ``1e-9``; ``None``: as in 2D). ``1e-6`` keeps 22 of
        50 columns per axis at ``sigma_3d = 0.12`` instead of 28 and moves the converged
        posterior of the 40 s torus by at most 5e-5.
    precision_3d
        In 3D, the precision of the conjugate-gradient steps' products on the sampled cells
        (:class:`SampledOperator`) and of their vectors: ``float32`` makes them about 1.7 times
        cheaper and rounds them to about ``1e-7`` of their size; they only steer the Newton
        direction, while the decision values, the gradient, the objective, the iterate and the
        Platt fit stay float64. It moved the 40 s torus run's streamed posterior by 3e-6 on
        average and gave a median volume IoU of 0.876 over 10 random starts against 0.847 for
        ``float64`` (docs/3d.md). 2D and the whole-grid path always use float64.
    """

    sigma: float = field(default=0.07, metadata=rule(ge=1e-6))
    C: float = field(default=10.0, metadata=rule(gt=0, le=1e6))
    cell: float = field(default=0.0075, metadata=rule(gt=0))
    weight: str = "count"
    sigma_3d: float | None = field(default=0.12, metadata=rule(ge=1e-6))
    cell_3d: float | None = field(default=0.02, metadata=rule(gt=0))
    C_3d: float | None = field(default=5.0, metadata=rule(gt=0, le=1e6))
    weight_3d: str | None = None
    operator: str = "auto"
    cg_steps_3d: int | None = field(default=None, metadata=rule(ge=1, le=10_000))
    rank_tol_3d: float | None = field(default=1e-6, metadata=rule(gt=0, lt=1))
    precision_3d: str = "float32"

    def __post_init__(self) -> None:
        check_instance(self, "svm.")  # types and the ranges declared on the fields
        if self.weight not in WEIGHTS:
            raise ConfigError(f"must be one of {', '.join(WEIGHTS)}, got {self.weight!r}", key="svm.weight")
        if self.weight_3d is not None and self.weight_3d not in WEIGHTS:
            got = self.weight_3d
            raise ConfigError(f"must be one of {', '.join(WEIGHTS)} or null, got {got!r}", key="svm.weight_3d")
        if self.operator not in OPERATORS:
            raise ConfigError(f"must be one of {', '.join(OPERATORS)}, got {self.operator!r}", key="svm.operator")
        if self.precision_3d not in PRECISIONS:
            raise ConfigError(
                f"must be one of {', '.join(PRECISIONS)}, got {self.precision_3d!r}", key="svm.precision_3d"
            )
        c = self.cg_steps_3d
        if c is not None and (isinstance(c, bool) or not isinstance(c, int) or c < 1):
            raise ConfigError(f"must be a positive integer or null, got {c!r}", key="svm.cg_steps_3d")

    def sigma_for(self, dim: int) -> float:
        """Kernel width in a ``dim``-dimensional scene."""
        return self.sigma_3d if dim == 3 and self.sigma_3d is not None else self.sigma

    def C_for(self, dim: int) -> float:
        """Box constraint in a ``dim``-dimensional scene."""
        return self.C_3d if dim == 3 and self.C_3d is not None else self.C

    def weight_for(self, dim: int) -> str:
        """How a training cell's samples weigh in a ``dim``-dimensional scene."""
        return self.weight_3d if dim == 3 and self.weight_3d is not None else self.weight

    def cell_for(self, dim: int) -> float:
        """Deduplication cell side in a ``dim``-dimensional scene."""
        return self.cell_3d if dim == 3 and self.cell_3d is not None else self.cell

    def rank_tol_for(self, dim: int) -> float:
        """Relative eigenvalue cut of the per-axis feature maps in a ``dim``-dimensional scene."""
        return self.rank_tol_3d if dim == 3 and self.rank_tol_3d is not None else RANK_TOL

    def precision_for(self, dim: int) -> str:
        """Precision of the products on the sampled cells in a ``dim``-dimensional scene."""
        return self.precision_3d if dim == 3 else "float64"

    def cg_steps_for(self, dim: int) -> int:
        """Conjugate-gradient steps of one streaming update in a ``dim``-dimensional scene."""
        return self.cg_steps_3d if dim == 3 and self.cg_steps_3d is not None else CG_STEPS


#: The defaults of the estimator settings, which the constructors share.
_DEFAULTS = EstimatorConfig()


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
        #: ``(p,)`` sorted flat indices of the cells that hold a sample, kept as samples come
        #: (a scan of the whole grid per update would cost more than the sampled-cell fit)
        self.cells = np.empty(0, dtype=np.int64)
        #: ``(2,)`` samples per label
        self.totals = np.zeros(2)

    def add(self, X: Points, y: Array) -> None:
        """Add samples ``X`` ``(m, n)`` with labels ``y`` ``(m,)``."""
        if X.shape[0] == 0:
            return
        idx = self.grid.cell_index(X)
        lab = y.astype(np.int64)
        fresh = np.unique(idx[self.count[0, idx] + self.count[1, idx] == 0])  # cells new to the store
        np.add.at(self.count, (lab, idx), 1.0)
        np.add.at(self.sum, (slice(None), lab, idx), X.T)  # every axis in one call
        self.n_samples += X.shape[0]
        if fresh.size:
            self.cells = np.insert(self.cells, np.searchsorted(self.cells, fresh), fresh)
        self.totals += np.bincount(lab, minlength=2)

    def points(self) -> tuple[Points, Array, Array]:
        """Training set: mean positions ``(p, n)``, labels ``(p,)`` and counts ``(p,)``."""
        lab, cell = np.nonzero(self.count)
        cnt = self.count[lab, cell]
        X = self.sum[:, lab, cell].T / cnt[:, None]
        return X, lab.astype(np.int8), cnt

    def images(self) -> tuple[GridValues, GridValues]:
        """Counts of no-contact and contact samples per cell, each ``grid.shape``."""
        return self.count[0].reshape(self.grid.shape), self.count[1].reshape(self.grid.shape)


def mode_products(T: np.ndarray, mats: list[Array]) -> np.ndarray:
    """``T x_1 M_1 x_2 M_2 ... x_n M_n``: multiply axis ``i`` of ``T`` by ``M_i`` ``(p_i, q_i)``.

    ``T`` has shape ``(q_1, ..., q_n)``; the result ``(p_1, ..., p_n)``.
    """
    if T.ndim == 2:
        return mats[0] @ T @ mats[1].T
    for i, M in enumerate(mats):
        T = np.moveaxis(np.tensordot(M, T, axes=(1, i)), 0, i)
    return T


def rbf_1d(a: Array, b: Array, sigma: float) -> Array:
    """``(len(a), len(b))`` one-axis factor ``exp(-(a_i - b_j)^2 / sigma^2)`` of eq. 11."""
    return np.exp(-((a[:, None] - b[None, :]) ** 2) / sigma**2)


def _lead_products(V: np.ndarray, mats: list[Array]) -> np.ndarray:
    """``V x_1 M_1 ... x_(n-1) M_(n-1)`` (every axis but the last), by contiguous matrix products."""
    if V.ndim == 2:
        return mats[0] @ V
    r1, r2, r3 = V.shape
    T = (mats[0] @ V.reshape(r1, r2 * r3)).reshape(-1, r2, r3)
    return np.matmul(mats[1], T)


class GridOperator:
    """The feature map ``Phi`` on every cell of the training grid: the straightforward path.

    ``forward(V)`` is ``phi_hat - b`` on the grid (``V x_i P_i``), ``adjoint(r)`` is
    ``Phi^T r`` and ``diagonal(D)`` the diagonal of ``Phi^T diag(D) Phi``.
    """

    def __init__(self, P: list[Array]):
        self.P = P
        self.Pt = [p.T for p in P]
        self.PT2 = [(p * p).T for p in P]

    def forward(self, V: np.ndarray) -> np.ndarray:
        return mode_products(V, self.P)

    def adjoint(self, r: np.ndarray) -> np.ndarray:
        return mode_products(r, self.Pt)

    def diagonal(self, D: np.ndarray) -> np.ndarray:
        return mode_products(D, self.PT2)


class SampledOperator:
    """The feature map ``Phi`` restricted to the training cells that hold samples.

    Every other cell has zero loss weight, so it adds nothing to the objective, its gradient
    or its Hessian: the Newton iteration on these cells alone is the one on the whole grid.
    The product runs densely over the leading axes, on their grid rows that hold a sampled
    cell only (small: ``r_1 x N_2 x r_3`` then ``N_1 x N_2 x r_3``, with ``N_i`` those rows),
    and only at the sampled cells along the last axis, where the dense product costs most
    (``N^3 r``). The adjoint sums each grid line's cells (a sparse line-by-cell matrix)
    before the dense products back. Each dense stage is one matrix product plus one stack
    of small ones, the larger as the single product.

    Parameters
    ----------
    P
        ``(N_i, r_i)`` per-axis feature maps.
    cells
        ``(m,)`` sorted flat indices of the sampled cells in the grid of shape ``(N_1, ..., N_n)``.

    :meth:`astype` gives the same operator in another precision (its inputs cast, its
    results float64 or, for the conjugate-gradient steps, in that precision too);
    :meth:`extended` the operator on more cells, reusing what it can.
    """

    def __init__(self, P: list[Array], cells: np.ndarray):
        self.maps = P  # the whole per-axis maps, for extended()
        self.shape = tuple(p.shape[0] for p in P)
        idx = np.unravel_index(cells, self.shape)
        self.dtype = self.result_dtype = np.dtype(np.float64)
        # the rows of each leading axis that hold a sampled cell (the others are skipped) and
        # each grid row's place among them
        self.held = [np.bincount(i, minlength=n) > 0 for i, n in zip(idx[:-1], self.shape, strict=False)]
        self.rows = [np.flatnonzero(h) for h in self.held]
        self.local = [np.cumsum(h) - 1 for h in self.held]
        self.lead = tuple(len(rows) for rows in self.rows)
        self.P = [np.ascontiguousarray(p[rows]) for p, rows in zip(P, self.rows, strict=False)]
        self.Pt = [p.T.copy() for p in self.P]
        self.Pt2 = [(p * p).T.copy() for p in self.P]
        self.last_map = P[-1]  # (N_n, r_n)
        self._ones = np.ones(P[-1].shape[1])
        self._cells(cells, idx)

    def _cells(self, cells: np.ndarray, idx: tuple[np.ndarray, ...]) -> None:
        """Set the per-cell part from the cells ``(m,)`` and their grid indices: each cell's grid
        line among the held rows, the line-by-cell matrix and the last axis's map at the
        cells ``(m, r_n)``."""
        self.cells = cells  # sorted, so their lines are too
        self.line = np.ravel_multi_index([loc[i] for loc, i in zip(self.local, idx[:-1], strict=True)], self.lead)
        m, n_lines = len(cells), int(np.prod(self.lead))
        indptr = np.zeros(n_lines + 1, dtype=np.int64)
        np.cumsum(np.bincount(self.line, minlength=n_lines), out=indptr[1:])
        # one matrix for every precision: each product sets its data (the cell values) first
        self.S = csr_matrix((np.ones(m), np.arange(m), indptr), shape=(n_lines, m))
        self.last = np.take(self.last_map, idx[-1], axis=0)  # (m, r_n)
        self.last2 = self.last * self.last

    def extended(self, cells: np.ndarray, share: SampledOperator | None = None) -> SampledOperator:
        """This operator on ``cells`` ``(m',)``, sorted, a superset of :attr:`cells`; its precision.

        When the new cells lie in rows already held, the row maps are kept and only the
        per-cell part is rebuilt; otherwise all of it. Equal to
        ``SampledOperator(P, cells).astype(...)`` either way. ``share``: the same operator on
        ``cells`` in another precision, extended first; its lines and line matrix are reused.
        """
        if share is not None:
            if share.rows is not self.rows:  # share holds other rows
                return share.astype(self.dtype, self.result_dtype)
            out = copy.copy(self)  # the per-cell part: share's, cast
            out.cells, out.line, out.S = share.cells, share.line, share.S
            out.last, out.last2 = share.last.astype(self.dtype), share.last2.astype(self.dtype)
            return out
        idx = np.unravel_index(cells, self.shape)
        if not all(h[i].all() for h, i in zip(self.held, idx[:-1], strict=False)):
            return SampledOperator(self.maps, cells).astype(self.dtype, self.result_dtype)
        out = copy.copy(self)
        out._cells(cells, idx)
        return out

    def astype(self, dtype: type, results: type = np.float64) -> SampledOperator:
        """This operator with its products in ``dtype`` (``numpy.float32`` halves their
        cost and rounds them to about ``1e-7`` of their size) and its results in ``results``;
        it shares the index structure."""
        out = copy.copy(self)
        out.dtype, out.result_dtype = np.dtype(dtype), np.dtype(results)
        for name in ("P", "Pt", "Pt2"):
            setattr(out, name, [m.astype(out.dtype) for m in getattr(self, name)])
        for name in ("last_map", "last", "last2", "_ones"):
            setattr(out, name, getattr(self, name).astype(out.dtype))
        return out

    def _lead(self, V: np.ndarray) -> np.ndarray:
        """``(lines, r_n)``: ``V`` times the leading axes' maps, on their sampled rows."""
        V = V.astype(self.dtype, copy=False)
        if V.ndim == 2:
            return self.P[0] @ V
        W = np.matmul(self.P[1], V)  # (r_1, N_2, r_3)
        return self.P[0] @ W.reshape(V.shape[0], -1)  # (N_1, N_2 r_3)

    def forward(self, V: np.ndarray) -> np.ndarray:
        T = self._lead(V).reshape(-1, V.shape[-1])
        rows = np.take(T, self.line, axis=0)  # (m, r_n): each cell's line (take: faster than indexing)
        rows *= self.last
        return (rows @ self._ones).astype(self.result_dtype, copy=False)  # the row sums: one matrix-vector product

    def _back(self, r: np.ndarray, last: np.ndarray, Pt: list[Array]) -> np.ndarray:
        self.S.data = np.asarray(r, dtype=self.dtype)  # the cells are sorted by line, so CSR order is cell order
        U = self.S @ last  # (lines, r_n): each line's cells summed
        if len(Pt) == 1:
            return (Pt[0] @ U).astype(self.result_dtype, copy=False)
        N1, N2, rn = *self.lead, last.shape[1]
        W = (Pt[0] @ U.reshape(N1, N2 * rn)).reshape(-1, N2, rn)  # (r_1, N_2, r_n)
        return np.matmul(Pt[1], W).astype(self.result_dtype, copy=False)

    def adjoint(self, r: np.ndarray) -> np.ndarray:
        return self._back(r, self.last, self.Pt)

    def diagonal(self, D: np.ndarray) -> np.ndarray:
        return self._back(D, self.last2, self.Pt2)

    def at_cells(self, V: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """``(k,)`` ``Phi V`` at a few flat cells ``(k,)`` of the grid, by their own contractions
        (``k r^n`` work: for the cells new since the last fit), float64."""
        k = len(cells)
        Q = [np.take(p, i, axis=0) for p, i in zip(self.maps, np.unravel_index(cells, self.shape), strict=True)]
        T = Q[0] @ V.reshape(V.shape[0], -1)  # (k, r_2 ... r_n)
        for q in Q[1:]:
            T = np.matmul(q[:, None, :], T.reshape(k, q.shape[1], -1))  # (k, 1, r_(i+1) ...): the next axis
        return T.reshape(k)


class FastSVM:
    """RBF SVM trained in the primal on a grid, with our own Platt fit (eqs. 10-12).

    Parameters
    ----------
    sigma
        Kernel width of eq. 11, ``K(x_k, x) = exp(-|x_k - x|^2 / sigma^2)``.
    C
        Weight of the squared-hinge loss per unit sample weight.
    cell
        Side of a training-grid cell in workspace units.
    weight
        How a cell's samples weigh: ``"count"`` (each raw sample counts once, the raw-sample
        objective), ``"balanced"`` (counts, except that in a cell holding both labels each
        label weighs half the cell's samples: such a cell holds the surface, and a probe that
        slides along a surface reads "no contact" a hair outside it several times for each
        contact, which with counts pulls the boundary inside), ``"sqrt"`` (``sqrt(count)``: a
        spot sampled over and over does not drown the rest) or ``"one"``.
    bounds
        ``(n, 2)`` workspace box; when ``None``, each :meth:`fit` takes it from its samples
        (padded by 5 %) and a :meth:`partial_fit` on an unfitted estimator from its first batch.
    rank_tol
        Eigenvalues of the per-axis Gram matrices below ``rank_tol * max`` are dropped.
    newton_steps, cg_steps, tol
        The work of one :meth:`partial_fit` (truncated Newton, warm-started): at most
        ``newton_steps`` Newton steps, each solved by at most ``cg_steps`` conjugate-gradient
        steps or to the relative residual ``tol``. New samples move the optimum little, so the
        iterate tracks it (tested against the converged fit) at a constant cost per update.
        :meth:`fit` always converges (relative gradient ``1e-7``).
    exact_share
        A :meth:`partial_fit` batch larger than this share of the samples already seen is
        fitted to convergence, like :meth:`fit`.
    operator, sampled_share
        Where the Newton iteration evaluates the feature map: ``"grid"`` on every training
        cell (:class:`GridOperator`, the straightforward path), ``"sampled"`` on the cells that
        hold samples (:class:`SampledOperator`; the same iterates, as every other cell has zero
        loss weight) or ``"auto"``: sampled while those cells are at most ``sampled_share``
        of the grid (``None``: :data:`SAMPLED_SHARE` of the dimension).
    precision
        ``"float64"`` or ``"float32"``: the precision of the conjugate-gradient steps'
        products and vectors on the sampled cells (:class:`SampledOperator`); everything
        else, and the whole-grid path, is float64.

    Attributes
    ----------
    fitted_ : bool
        True once both classes were seen.
    bounds_ : numpy.ndarray
        ``(n, 2)`` box of the training grid (``bounds``, or taken from the samples).
    store_ : CellStore or None
        The counted samples; ``None`` before the first fit.
    V_, intercept_, A_, B_ : numpy.ndarray, float
        Kernel expansion in the grid's feature space, its intercept and Platt's ``A, B``.
    operator_ : str
        The operator the last fit used (``"grid"`` or ``"sampled"``).

    :meth:`fit` forgets everything from earlier fits (scikit-learn's rule); the parameters
    are never changed.
    """

    auto_level = "surface"
    """``estimate_level = "auto"`` anchors the level at the surface contacts
    (:func:`~ergoprobe.estimate.base.contact_level`): a probe sliding along a surface reads
    many "no contact" samples a hair outside it for each contact, so this estimator's
    posterior at the surface contacts lies below 0.5 and ``{P >= 0.5}`` would shrink the shape.
    The reported estimate is that level set moved onto the surface contacts
    (:func:`~ergoprobe.estimate.base.through_contacts`), which removes what is left of the
    shrinkage under position noise; the target is masked with the level set."""

    def __init__(
        self,
        sigma: float = _DEFAULTS.sigma,
        C: float = _DEFAULTS.C,
        cell: float = _DEFAULTS.cell,
        weight: str = _DEFAULTS.weight,
        bounds: Array | None = None,
        rank_tol: float = RANK_TOL,
        newton_steps: int = 1,
        cg_steps: int = CG_STEPS,
        tol: float = 0.1,
        exact_share: float = 0.05,
        operator: str = "auto",
        sampled_share: float | None = None,
        precision: str = "float64",
    ):
        if weight not in WEIGHTS:
            raise ValueError(f"weight must be one of {', '.join(WEIGHTS)}, got {weight!r}")
        for name, v in (("sigma", sigma), ("C", C), ("cell", cell)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        self.sigma = float(sigma)
        self.C = float(C)
        self.cell = float(cell)
        self.weight = weight
        self.bounds = None if bounds is None else np.asarray(bounds, dtype=float)
        self.rank_tol = rank_tol
        self.newton_steps = int(newton_steps)
        self.cg_steps = int(cg_steps)
        self.tol = float(tol)
        self.exact_share = float(exact_share)
        if operator not in OPERATORS:
            raise ValueError(f"operator must be one of {', '.join(OPERATORS)}, got {operator!r}")
        self.operator = operator
        self.sampled_share = None if sampled_share is None else float(sampled_share)
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
        self.precision = precision
        self._reset()

    def _reset(self) -> None:
        """Back to the unfitted state: everything earlier fits computed is dropped."""
        forget_fit(self)
        self.fitted_ = False
        self.store_: CellStore | None = None
        self._platt: tuple[float, float] | None = None
        self._ext: dict[tuple, list[Array]] = {}
        self._sampled: SampledOperator | None = None
        self._sampled_cg: SampledOperator | None = None  # the same, in the CG's precision

    # -- data ----------------------------------------------------------------------------------
    def _setup(self, X: Points) -> CellStore:
        if self.store_ is None:
            self.bounds_ = bounds_from_samples(X) if self.bounds is None else self.bounds.copy()
            check_svm_grid(self.bounds_, self.cell)  # before the eigenproblems below
            L = self.bounds_[:, 1] - self.bounds_[:, 0]
            shape = tuple(max(1, int(np.ceil(Li / self.cell - 1e-9))) for Li in L)
            grid = Grid(self.bounds_, shape)
            self.store_ = CellStore(grid)
            # exact feature map of the kernel on the training grid, one factor per axis
            self.P_: list[Array] = []
            self.A_ext_: list[Array] = []
            for ax in grid.axes:
                s, U = np.linalg.eigh(rbf_1d(ax, ax, self.sigma))
                keep = s > self.rank_tol * s.max()
                s, U = s[keep], U[:, keep]
                self.P_.append(np.ascontiguousarray(U * np.sqrt(s)))
                self.A_ext_.append(np.ascontiguousarray(U / np.sqrt(s)))
            self.V_ = np.zeros(tuple(P.shape[1] for P in self.P_))
            self.intercept_ = -1.0
            self._ext = {}
            self._sampled = self._sampled_cg = None
            self._f_cells: np.ndarray | None = None  # the cells of f_train_ on the sampled path
        return self.store_

    def fit(self, X: Points, y: Array) -> FastSVM:
        """Fit on all samples (forgets earlier ones): ``X`` ``(m, n)``, ``y`` ``(m,)`` in {0, 1}."""
        X, y = check_samples(X, y, None if self.bounds is None else self.bounds.shape[0])
        self._reset()
        self._setup(X).add(X, y)
        with one_blas_thread():
            return self._refit(exact=True)

    def partial_fit(self, X: Points, y: Array) -> FastSVM:
        """Add samples ``X`` ``(m, n)``, ``y`` ``(m,)`` and refit from the previous solution."""
        n = self.store_.grid.n if self.store_ is not None else (None if self.bounds is None else self.bounds.shape[0])
        X, y = check_samples(X, y, n)
        before = self.n_samples_
        self._setup(X).add(X, y)
        # a batch that is a large share of the data moves the optimum far: converge then
        exact = not self.fitted_ or X.shape[0] > self.exact_share * max(before, 1)
        with one_blas_thread():
            return self._refit(exact=exact)

    @property
    def n_samples_(self) -> int:
        """Raw samples received."""
        return 0 if self.store_ is None else self.store_.n_samples

    # -- fit -------------------------------------------------------------------------------------
    def _weights(self, n0: GridValues, n1: GridValues) -> tuple[GridValues, GridValues]:
        if self.weight == "count":
            return n0, n1
        if self.weight == "balanced":
            # a cell that holds both labels holds the surface: both weigh the same there
            mixed = (n0 > 0) & (n1 > 0)
            half = 0.5 * (n0 + n1)
            return np.where(mixed, half, n0), np.where(mixed, half, n1)
        if self.weight == "sqrt":
            return np.sqrt(n0), np.sqrt(n1)
        return (n0 > 0).astype(float), (n1 > 0).astype(float)

    def _refit(self, exact: bool) -> FastSVM:
        store = self.store_
        assert store is not None
        n_pos, n_all = float(store.totals[1]), float(store.totals.sum())
        if not (0 < n_pos < n_all):
            self.fitted_ = False
            self.rate_ = (n_pos + 1.0) / (n_all + 2.0)
            return self
        op, w0, w1 = self._operator(store)
        if exact:
            budget = (50, 10 * max(self.V_.shape), 1e-2)
        else:
            budget = (self.newton_steps, self.cg_steps, self.tol)
        cg_op = self._sampled_cg if op is self._sampled else op
        self.newton_steps_, self.cg_steps_ = self._newton(op, self.C * w0, self.C * w1, *budget, cg_op=cg_op)
        self.fitted_ = True
        f = self.f_train_
        pos, neg = w1 > 0, w0 > 0
        fs = np.concatenate([f[pos], f[neg]])
        ys = np.concatenate([np.ones(int(pos.sum()), dtype=np.int8), np.zeros(int(neg.sum()), dtype=np.int8)])
        ws = np.concatenate([w1[pos], w0[neg]])
        self._platt = platt_fit(fs, ys, ws, init=self._platt)
        self.A_, self.B_ = self._platt
        self.n_train_ = int(pos.sum() + neg.sum())
        return self

    def _operator(self, store: CellStore) -> tuple[GridOperator | SampledOperator, np.ndarray, np.ndarray]:
        """The feature map the Newton iteration uses, with the loss weights ``w0, w1`` on its cells.

        ``operator = "auto"``: on the sampled cells alone while they are at most
        ``sampled_share`` of the grid (:data:`SAMPLED_SHARE`: where the sampled products,
        about ``m r`` per cell plus the held rows' dense part, cost what the whole grid's
        do), else on the whole grid. The sampled path reads the counts of its cells only,
        never the whole grid.
        """
        cells, grid = store.cells, store.grid
        mode = self.operator
        if mode == "auto":
            share = SAMPLED_SHARE.get(grid.n, 0.0) if self.sampled_share is None else self.sampled_share
            sparse = cells.size <= share * grid.size
            mode = "sampled" if sparse else "grid"
        self.operator_ = mode
        if mode == "grid":
            return GridOperator(self.P_), *self._weights(*store.images())
        op = self._sampled
        if op is None or not np.array_equal(op.cells, cells):  # new cells: a new structure
            op = self._sampled = SampledOperator(self.P_, cells) if op is None else op.extended(cells)
            cg = self._sampled_cg
            if self.precision == "float64":
                self._sampled_cg = op
            elif cg is None:  # the CG's vectors in its products' precision
                self._sampled_cg = op.astype(np.dtype(self.precision), results=np.dtype(self.precision))
            else:
                self._sampled_cg = cg.extended(cells, share=op)
        return op, *self._weights(np.take(store.count[0], cells), np.take(store.count[1], cells))

    def _newton(
        self,
        op: GridOperator | SampledOperator,
        c0: np.ndarray,
        c1: np.ndarray,
        max_newton: int,
        max_cg: int,
        tol: float,
        cg_op: GridOperator | SampledOperator | None = None,
    ) -> tuple[int, int]:
        """Minimise ``|V|^2/2 + eps b^2/2 + sum c1 (1 - f)_+^2/2 + c0 (1 + f)_+^2/2`` from the current iterate.

        ``f = V x_i P_i + b`` on the operator's cells (``op.forward``); ``c0, c1`` the per-cell
        loss weights there. At most ``max_newton`` Newton steps, each with at most ``max_cg``
        CG steps or to the residual ``tol |gradient|``; converged when the gradient falls below
        ``1e-7`` of the first one. ``cg_op``: the operator of the CG's Hessian products and
        preconditioner (``op`` if ``None``; the same map in a lower precision steers only the
        step's direction: the decision values, the gradient and the objective use ``op``).
        Returns the Newton and conjugate-gradient steps taken.
        """
        cg_op = op if cg_op is None else cg_op
        eps = 1e-6  # keeps the intercept's direction positive definite
        V, b = self.V_, self.intercept_
        f = self._decision_on(op, V, b)
        obj = self._objective(V, b, f, c0, c1, eps)
        cg_total = 0
        g_first = None
        step = 0
        while step < max_newton:
            step += 1
            a1 = (f < 1.0) & (c1 > 0)
            a0 = (f > -1.0) & (c0 > 0)
            D = c1 * a1 + c0 * a0  # the loss's Hessian weight per cell on the active set
            # Newton step d = [dV, db] from (I + Phi^T D Phi) d = -gradient, by Jacobi-preconditioned CG;
            # the gradient is [V, eps b] + Phi^T (D f - R) with R = c1 a1 - c0 a0
            G = D * f - (c1 * a1 - c0 * a0)
            gV, gb = V + op.adjoint(G), eps * b + float(G.sum())
            M_V = 1.0 + cg_op.diagonal(D)
            M_b = eps + float(D.sum())
            gnorm = np.sqrt(float(np.vdot(gV, gV)) + gb * gb)
            g_first = gnorm if g_first is None else g_first
            if gnorm <= 1e-7 * g_first or gnorm <= 1e-12:
                break
            D_cg = D.astype(M_V.dtype, copy=False)  # in the CG's precision, like its products
            dV, db, dF, n_cg = self._pcg((D_cg, cg_op, eps), gV, gb, (M_V, M_b), max_cg, tol * gnorm, cg_op is op)
            cg_total += n_cg
            # backtracking on the exact (piecewise quadratic, convex) objective; f is affine in t
            # the CG summed Phi dV from its products (Phi linear) when they were op's own
            df = (dF if cg_op is op else op.forward(dV)) + db
            t, new = self._backtrack((V, b, f), (dV, db, df), obj, c0, c1, eps)
            if new > obj:
                break
            V, b, f, obj = V + t * dV, b + t * db, f + t * df, new
        self.f_train_ = f
        self.V_, self.intercept_ = V, float(b)
        self._f_cells = op.cells if isinstance(op, SampledOperator) else None
        return step, cg_total

    def _decision_on(self, op: GridOperator | SampledOperator, V: np.ndarray, b: float) -> np.ndarray:
        """``f = V x_i P_i + b`` on the operator's cells.

        On the sampled cells, the last fit's ``f_train_`` (at this very ``V, b``) on the cells
        it had, and the cells new since then by their own contractions
        (:meth:`SampledOperator.at_cells`): a whole product saved per update. Equal to
        ``op.forward(V) + b`` to rounding (``f_train_`` was summed along the line searches).
        """
        old = getattr(self, "_f_cells", None)
        if not isinstance(op, SampledOperator) or old is None:
            return op.forward(V) + b
        cells = op.cells
        at = np.searchsorted(cells, old)  # the store only gains cells: old is a subset of cells
        if len(old) > len(cells) or not np.array_equal(np.take(cells, at, mode="clip"), old):
            return op.forward(V) + b
        f = np.empty(len(cells))
        f[at] = self.f_train_
        fresh = np.ones(len(cells), dtype=bool)
        fresh[at] = False
        if fresh.any():
            f[fresh] = op.at_cells(V, cells[fresh]) + b
        return f

    @staticmethod
    def _objective(V: np.ndarray, b: float, f: GridValues, c0: GridValues, c1: GridValues, eps: float) -> float:
        """The primal objective minimised by :meth:`_newton` at ``V, b`` with decision values ``f``."""
        return 0.5 * (
            float(np.vdot(V, V))
            + eps * b * b
            + float(np.vdot(c1, np.square(np.maximum(0.0, 1.0 - f))))
            + float(np.vdot(c0, np.square(np.maximum(0.0, 1.0 + f))))
        )

    @staticmethod
    def _hess_product(
        system: tuple[np.ndarray, GridOperator | SampledOperator, float], V: np.ndarray, b: float
    ) -> tuple[np.ndarray, float, np.ndarray]:
        """The Newton matrix ``I + Phi^T D Phi`` (``system = (D, Phi, eps)``) applied to ``[V, b]``,
        and ``Phi V`` on the way."""
        D, op, eps = system
        F = op.forward(V)
        r = F + b
        r *= D
        q = op.adjoint(r)  # a fresh array: V added in place
        q += V
        return q, eps * b + float(r.sum()), F

    @staticmethod
    def _pcg(
        system: tuple[np.ndarray, GridOperator | SampledOperator, float],
        gV: np.ndarray,
        gb: float,
        precond: tuple[np.ndarray, float],
        max_cg: int,
        stop: float,
        sum_F: bool = True,
    ) -> tuple[np.ndarray, float, np.ndarray | float, int]:
        """Jacobi-preconditioned CG for the Newton step ``[dV, db]`` from ``(I + Phi^T D Phi) d = -[gV, gb]``.

        ``precond = (M_V, M_b)`` the Hessian's diagonal; at most ``max_cg`` steps or until the
        residual norm falls to ``stop``. The vectors ``(r_1, ..., r_n)`` are kept in ``M_V``'s
        precision, that of the system's products. Returns ``dV`` (float64), ``db``, ``Phi dV``
        (summed from the products' ``Phi p``, which saves the line search a product; ``0.0``
        unless ``sum_F``) and the CG steps taken.
        """
        M_V, M_b = precond
        # z = M^-1 r: in float32 by products with the reciprocal (a division costs more), in
        # float64 by division, the float64 path's bits as before
        inv_M = np.reciprocal(M_V) if M_V.dtype == np.float32 else None
        rV, rb = -gV.astype(M_V.dtype, copy=False), -gb
        dV, db, dF = np.zeros_like(rV), 0.0, 0.0
        zV, zb = rV * inv_M if inv_M is not None else rV / M_V, rb / M_b
        pV, pb = zV.copy(), zb
        tmp = np.empty_like(rV)  # the vector updates run in place, in the same operations
        rz = float(np.vdot(rV, zV)) + rb * zb
        steps = 0
        for _ in range(max_cg):
            qV, qb, Fp = FastSVM._hess_product(system, pV, pb)
            alpha = rz / (float(np.vdot(pV, qV)) + pb * qb)
            dV += np.multiply(alpha, pV, out=tmp)  # d += alpha p
            db += alpha * pb
            if sum_F:
                dF = dF + alpha * Fp  # Phi d
            rV -= np.multiply(alpha, qV, out=tmp)  # r -= alpha q
            rb -= alpha * qb
            steps += 1
            if np.sqrt(float(np.vdot(rV, rV)) + rb * rb) <= stop:
                break
            zV = np.multiply(rV, inv_M, out=zV) if inv_M is not None else np.divide(rV, M_V, out=zV)
            zb = rb / M_b
            rz_new = float(np.vdot(rV, zV)) + rb * zb
            pV *= rz_new / rz  # p = z + beta p
            pV += zV
            pb = zb + (rz_new / rz) * pb
            rz = rz_new
        return dV.astype(np.float64, copy=False), db, dF, steps

    @staticmethod
    def _backtrack(
        at: tuple[np.ndarray, float, GridValues],
        step: tuple[np.ndarray, float, GridValues],
        obj: float,
        c0: GridValues,
        c1: GridValues,
        eps: float,
    ) -> tuple[float, float]:
        """Halve the step ``(dV, db, df)`` from ``(V, b, f)`` until the objective drops below ``obj``
        (or ``t`` reaches ``1e-6``). Returns ``t`` and the objective there."""
        V, b, f = at
        dV, db, df = step
        t = 1.0
        new = FastSVM._objective(V + dV, b + db, f + df, c0, c1, eps)
        while new > obj and t > 1e-6:
            t *= 0.5
            new = FastSVM._objective(V + t * dV, b + t * db, f + t * df, c0, c1, eps)
        return t, new

    # -- evaluation ------------------------------------------------------------------------------
    def _extension(self, grid: Grid) -> list[Array]:
        """Per-axis ``(N_i, r_i)`` maps ``k(x_i, train_i) U_i S_i^(-1/2)`` for ``grid``, cached."""
        key = (grid.shape, grid.bounds.tobytes())
        ext = self._ext.get(key)
        if ext is None:
            tr = self.store_.grid.axes  # type: ignore[union-attr]
            ext = [rbf_1d(grid.axes[i], tr[i], self.sigma) @ self.A_ext_[i] for i in range(grid.n)]
            if len(self._ext) > 8:
                self._ext.clear()
            self._ext[key] = ext
        return ext

    def decision_function(self, X: Points) -> Array:
        """``phi_hat(x)`` (eq. 10) at points ``X`` ``(m, n)``, ``(m,)``; positive on the contact side."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if not self.fitted_:
            return np.full(X.shape[0], -1.0)
        tr = self.store_.grid.axes  # type: ignore[union-attr]
        Q = [rbf_1d(X[:, i], tr[i], self.sigma) @ self.A_ext_[i] for i in range(X.shape[1])]
        if X.shape[1] == 2:
            out = np.einsum("mi,mi->m", Q[0] @ self.V_, Q[1])
        else:
            out = np.einsum("mi,mj,mk,ijk->m", Q[0], Q[1], Q[2], self.V_, optimize=True)
        return out + self.intercept_

    @property
    def prior_proba_(self) -> float:
        """``P(y=1|x)`` far from every sample, where the kernel expansion vanishes and
        ``phi_hat`` is the intercept (eq. 12 of the intercept); the empirical contact rate
        before the fit."""
        if not self.fitted_:
            return float(getattr(self, "rate_", 0.5))
        return float(platt_proba(np.array([self.intercept_]), self.A_, self.B_)[0])

    def reach(self, level: float) -> float | None:
        """Two kernel widths when the posterior far from all data (:attr:`prior_proba_`)
        reaches ``level``, else ``None``.

        A probe that pushed against one object for a long time gathers more contact than
        free samples, the intercept turns positive and ``{P >= level}`` would take in the
        unexplored workspace; beyond two kernel widths of every sample the kernel expansion
        has faded and the estimate there is the intercept alone, not evidence.
        """
        return 2.0 * self.sigma if self.prior_proba_ >= level else None

    def predict_proba(self, X: Points) -> Array:
        """``P(y=1|x)`` by eq. 12 at points ``X`` ``(m, n)``, ``(m,)``."""
        if not self.fitted_:
            return np.full(np.atleast_2d(X).shape[0], getattr(self, "rate_", 0.5))
        return platt_proba(self.decision_function(X), self.A_, self.B_)

    def grid_decision(self, grid: Grid) -> GridValues:
        """``phi_hat`` at the cell centres of a tensor grid by separable products, ``grid.shape``."""
        if not self.fitted_:
            return np.full(grid.shape, -1.0)
        phi = self._grid_products(grid, self.V_)
        phi += self.intercept_
        return phi

    def _grid_products(self, grid: Grid, V: np.ndarray) -> GridValues:
        """``V x_i E_i`` with the extension maps ``E_i`` of ``grid`` (:meth:`_extension`), ``grid.shape``."""
        with one_blas_thread():  # small products, as in partial_fit
            ext = self._extension(grid)
            if V.ndim == 3:  # contiguous matrix products: the sums of mode_products, without its copies
                T = _lead_products(V, ext[:2])
                return (T.reshape(-1, T.shape[-1]) @ ext[2].T).reshape(grid.shape)
            return mode_products(V, ext)

    def grid_proba(self, grid: Grid) -> GridValues:
        """``P(y=1|x)`` at the cell centres of ``grid``, ``grid.shape``.

        Eq. 12 in place on :meth:`grid_decision`'s fresh array, without grid-sized temporaries.
        """
        if not self.fitted_:
            return np.full(grid.shape, getattr(self, "rate_", 0.5))
        z = self.grid_decision(grid)
        return platt_proba(z, self.A_, self.B_, out=z)

    def target(self, grid: Grid, proba: GridValues | None = None) -> GridValues:
        """The posterior ``P(y=1|x)`` on the grid (paper section IV-B)."""
        return self.grid_proba(grid) if proba is None else proba


@register_estimator("svm", settings=EstimatorConfig)
def make_fast_svm(bounds: Array, config: RunConfig) -> FastSVM:
    """The bounded-cost grid SVM + Platt estimate."""
    s, dim = config.settings("svm"), bounds.shape[0]
    return FastSVM(
        sigma=s.sigma_for(dim),
        C=s.C_for(dim),
        cell=s.cell_for(dim),
        weight=s.weight_for(dim),
        bounds=bounds,
        cg_steps=s.cg_steps_for(dim),
        operator=s.operator,
        rank_tol=s.rank_tol_for(dim),
        precision=s.precision_for(dim),
    )
