"""The cosine Fourier basis of the ergodic metric (paper eqs. 2-4, Mathew & Mezic 2011).

``F_k(x) = (1/h_k) prod_i cos(k_i pi (x_i - l_i) / L_i)`` on the box ``prod_i [l_i, u_i]``,
evaluated separably: one cos/sin table per axis, then products. Coefficients are stored in
tensor layout ``(K_1, ..., K_n)``. Depends on numpy and :mod:`ergoprobe.grid`.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ergoprobe._types import Array, Coeffs, GridValues, Points
from ergoprobe.errors import ConfigError
from ergoprobe.grid import Grid, as_bounds


def contract(tables: list[Array], W: Coeffs) -> Array:
    """``out[t] = sum_k W[k] prod_i tables[i][t, k_i]`` for every row ``t``.

    Parameters
    ----------
    tables
        One ``(m, K_i)`` table per axis.
    W
        ``(K_1, ..., K_n)`` weights.

    Returns
    -------
    numpy.ndarray
        ``(m,)``.
    """
    n = len(tables)
    m = tables[0].shape[0]
    # Contract the last axis with a matrix product, then fold the others in one by one.
    acc = tables[-1] @ W.reshape(-1, W.shape[-1]).T  # (m, K_1...K_{n-1})
    for i in range(n - 2, -1, -1):
        acc = acc.reshape(m, -1, W.shape[i])
        acc = np.einsum("tjk,tk->tj", acc, tables[i])
    return acc.reshape(m)


def outer_sum(tables: list[Array], weights: Array | None = None) -> Coeffs:
    """``out[k] = sum_t w[t] prod_i tables[i][t, k_i]`` (sum of separable products).

    Parameters
    ----------
    tables
        One ``(m, K_i)`` table per axis.
    weights
        ``(m,)`` row weights, or ``None`` for ones.

    Returns
    -------
    numpy.ndarray
        ``(K_1, ..., K_n)``.
    """
    first = tables[0] if weights is None else tables[0] * weights[:, None]
    if len(tables) == 1:
        return first.sum(axis=0)
    m = first.shape[0]
    kr = first
    for tab in tables[1:-1]:
        kr = (kr[:, :, None] * tab[:, None, :]).reshape(m, -1)
    out = kr.T @ tables[-1]
    return out.reshape([t.shape[1] for t in tables])


class FourierBasis:
    """Cosine basis ``F_k`` on a box, with its normalisers ``h_k`` and weights ``Lambda_k``.

    Parameters
    ----------
    bounds
        ``(n, 2)`` workspace box ``[l_i, u_i]``.
    K
        Number of coefficients per axis (an int, or one per axis); ``k_i`` runs over
        ``0..K_i-1``.
    """

    def __init__(self, bounds: object, K: int | tuple[int, ...] = 10):
        self.bounds = as_bounds(bounds)
        n = self.bounds.shape[0]
        Ks = (int(K),) * n if np.isscalar(K) else tuple(int(k) for k in K)  # type: ignore[arg-type]
        if len(Ks) != n or min(Ks) < 1:
            raise ConfigError(f"K must be a positive int or one per axis, got {K!r}")
        self.shape: tuple[int, ...] = Ks
        self.n = n
        self.L = self.bounds[:, 1] - self.bounds[:, 0]
        self.low = self.bounds[:, 0]
        #: per-axis angular frequencies k_i pi / L_i, each (K_i,)
        self.omega = [np.arange(Ks[i]) * np.pi / self.L[i] for i in range(n)]

    def __repr__(self) -> str:
        return f"FourierBasis(bounds={self.bounds.tolist()}, K={self.shape})"

    @property
    def size(self) -> int:
        """Number of coefficients ``prod_i K_i``."""
        return int(np.prod(self.shape))

    @cached_property
    def k(self) -> np.ndarray:
        """``(K_1, ..., K_n, n)`` integer multi-indices."""
        return np.stack(np.meshgrid(*[np.arange(s) for s in self.shape], indexing="ij"), -1)

    @cached_property
    def h_k(self) -> Coeffs:
        """``(K_1, ..., K_n)`` normalisers with ``int_X F_k^2 = 1``.

        ``h_k^2 = prod_i (L_i if k_i == 0 else L_i / 2)``.
        """
        fac = [np.where(np.arange(s) == 0, self.L[i], self.L[i] / 2) for i, s in enumerate(self.shape)]
        h2 = fac[0]
        for f in fac[1:]:
            h2 = np.multiply.outer(h2, f)
        return np.sqrt(h2)

    @cached_property
    def Lambda_k(self) -> Coeffs:
        """``(K_1, ..., K_n)`` metric weights ``(1 + |k|^2)^(-(n+1)/2)`` (eq. 2)."""
        k2 = (self.k.astype(float) ** 2).sum(-1)
        return (1.0 + k2) ** (-(self.n + 1) / 2.0)

    # -- separable tables -------------------------------------------------------------------
    def tables(self, x: Points) -> tuple[list[Array], list[Array]]:
        """Per-axis ``cos(omega_i (x_i - l_i))`` and their derivatives in ``x_i``.

        Parameters
        ----------
        x
            ``(m, n)`` points.

        Returns
        -------
        cos, dcos
            Lists of ``n`` arrays of shape ``(m, K_i)``.
        """
        x = np.atleast_2d(x)
        cos, dcos = [], []
        for i in range(self.n):
            arg = np.multiply.outer(x[:, i] - self.low[i], self.omega[i])
            cos.append(np.cos(arg))
            dcos.append(-self.omega[i] * np.sin(arg))
        return cos, dcos

    def cos_tables(self, x: Points) -> list[Array]:
        """The ``cos`` half of :meth:`tables` alone (the same numbers): ``n`` arrays ``(m, K_i)``."""
        x = np.atleast_2d(x)
        return [np.cos(np.multiply.outer(x[:, i] - self.low[i], self.omega[i])) for i in range(self.n)]

    def F(self, x: Points) -> Array:
        """Basis functions at points.

        Parameters
        ----------
        x
            ``(m, n)`` points.

        Returns
        -------
        numpy.ndarray
            ``(m, K_1, ..., K_n)``.
        """
        cos = self.cos_tables(x)
        out = cos[0]
        for c in cos[1:]:
            out = out[..., None] * c[:, *([None] * (out.ndim - 1)), :]
        return out / self.h_k

    def grad_F(self, x: Points) -> Array:
        """Gradients of the basis functions.

        Parameters
        ----------
        x
            ``(m, n)`` points.

        Returns
        -------
        numpy.ndarray
            ``(m, K_1, ..., K_n, n)``, the last axis is ``d/dx_i``.
        """
        cos, dcos = self.tables(x)
        grads = []
        for i in range(self.n):
            tabs = [dcos[j] if j == i else cos[j] for j in range(self.n)]
            out = tabs[0]
            for c in tabs[1:]:
                out = out[..., None] * c[:, *([None] * (out.ndim - 1)), :]
            grads.append(out / self.h_k)
        return np.stack(grads, -1)

    def sum_F(self, x: Points, weights: Array | None = None) -> Coeffs:
        """``sum_t w_t F_k(x_t)`` without forming ``F`` per point.

        Parameters
        ----------
        x
            ``(m, n)`` points.
        weights
            ``(m,)`` weights (e.g. time steps), or ``None`` for ones.

        Returns
        -------
        numpy.ndarray
            ``(K_1, ..., K_n)``.
        """
        return outer_sum(self.cos_tables(x), weights) / self.h_k

    def grad_dot(self, x: Points, W: Coeffs) -> Points:
        """``sum_k W_k grad F_k(x_t)`` for every point, separably.

        Parameters
        ----------
        x
            ``(m, n)`` points.
        W
            ``(K_1, ..., K_n)`` weights.

        Returns
        -------
        numpy.ndarray
            ``(m, n)``.
        """
        cos, dcos = self.tables(x)
        Wh = W / self.h_k
        out = np.empty((cos[0].shape[0], self.n))
        for i in range(self.n):
            tabs = [dcos[j] if j == i else cos[j] for j in range(self.n)]
            out[:, i] = contract(tabs, Wh)
        return out

    # -- gridded densities --------------------------------------------------------------------
    def grid_tables(self, grid: Grid) -> list[Array]:
        """``(N_i, K_i)`` cos tables at the grid's cell centres, one per axis."""
        return [np.cos(np.multiply.outer(grid.axes[i] - self.low[i], self.omega[i])) for i in range(self.n)]

    def coefficients(self, density: GridValues, grid: Grid) -> Coeffs:
        """``phi_k = int_X Phi(x) F_k(x) dx`` (eq. 4) by midpoint rule, separably.

        Parameters
        ----------
        density
            ``(N_1, ..., N_n)`` values of ``Phi`` at the cell centres of ``grid``.
        grid
            The grid, over the same box as the basis.

        Returns
        -------
        numpy.ndarray
            ``(K_1, ..., K_n)``.
        """
        if density.shape != grid.shape:
            raise ValueError(f"density shape {density.shape} != grid shape {grid.shape}")
        out = density
        for i, tab in enumerate(self.grid_tables(grid)):
            # contract axis i with tab (N_i, K_i); tensordot puts K_i last, move it back to i
            out = np.moveaxis(np.tensordot(out, tab, axes=([i], [0])), -1, i)
        return out * grid.cell_volume / self.h_k

    def reconstruct(self, coeffs: Coeffs, grid: Grid) -> GridValues:
        """``sum_k coeffs_k F_k(x)`` at the cell centres of ``grid``.

        Parameters
        ----------
        coeffs
            ``(K_1, ..., K_n)``.
        grid
            Target grid.

        Returns
        -------
        numpy.ndarray
            ``(N_1, ..., N_n)``.
        """
        out = coeffs / self.h_k
        for i, tab in enumerate(self.grid_tables(grid)):
            out = np.moveaxis(np.tensordot(out, tab, axes=([i], [1])), -1, i)
        return out
