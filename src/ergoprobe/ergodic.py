"""The ergodic metric (paper eq. 2) and the running time average ``c_k`` (eq. 3).

:class:`ErgodicMemory` keeps ``S_k = int F_k(x(tau)) dtau`` over the executed trajectory as a
running sum, O(#k) per step; it never revisits the history. Depends on :mod:`ergoprobe.basis`.
"""

from __future__ import annotations

import numpy as np

from ergoprobe._types import Coeffs, Points, Vector
from ergoprobe.basis import FourierBasis


def ergodic_metric(c_k: Coeffs, phi_k: Coeffs, Lambda_k: Coeffs) -> float:
    """``E = sum_k Lambda_k (c_k - phi_k)^2`` (eq. 2).

    Parameters
    ----------
    c_k, phi_k, Lambda_k
        ``(K_1, ..., K_n)`` arrays.
    """
    d = c_k - phi_k
    return float(np.sum(Lambda_k * d * d))


class ErgodicMemory:
    """Running integral of ``F_k`` along the executed trajectory.

    Parameters
    ----------
    basis
        The Fourier basis.

    Attributes
    ----------
    S : numpy.ndarray
        ``(K_1, ..., K_n)`` ``int_{t0}^{t} F_k(x(tau)) dtau`` (left Riemann sum).
    t : float
        Elapsed time ``t - t0`` covered by ``S``.
    """

    def __init__(self, basis: FourierBasis):
        self.basis = basis
        self.S = np.zeros(basis.shape)
        self.t = 0.0

    def reset(self) -> None:
        """Forget the history."""
        self.S[...] = 0.0
        self.t = 0.0

    def add(self, x: Vector | Points, dt: float) -> None:
        """Add the sample(s) ``x`` (positions, ``(n,)`` or ``(m, n)``), each held for ``dt``."""
        x = np.atleast_2d(x)
        self.S += self.basis.sum_F(x) * dt
        self.t += dt * x.shape[0]

    @property
    def c_k(self) -> Coeffs:
        """``(K_1, ..., K_n)`` time-averaged statistics (eq. 3); zeros before any sample."""
        if self.t <= 0.0:
            return np.zeros(self.basis.shape)
        return self.S / self.t

    def metric(self, phi_k: Coeffs) -> float:
        """Ergodic metric of the executed trajectory against ``phi_k`` (eq. 2)."""
        return ergodic_metric(self.c_k, phi_k, self.basis.Lambda_k)

    def copy(self) -> ErgodicMemory:
        """An independent copy."""
        out = ErgodicMemory(self.basis)
        out.S = self.S.copy()
        out.t = self.t
        return out
