"""Platt scaling, ``P(y=1|x) = 1 / (1 + exp(A phi(x) + B))`` (paper eq. 12).

The regularised maximum-likelihood fit of Platt (1999) with the target smoothing and the
Newton method with backtracking of Lin, Lin & Weng (2007), here with sample weights (a
deduplicated cell carries the count of the samples it stands for). Depends on numpy and
scipy (``expit``).
"""

from __future__ import annotations

import numpy as np
from scipy.special import expit

from ergoprobe._types import Array


def platt_fit(
    f: Array,
    y: Array,
    w: Array | None = None,
    max_iter: int = 100,
    tol: float = 1e-10,
    init: tuple[float, float] | None = None,
) -> tuple[float, float]:
    """Fit ``A, B`` of eq. 12 to decision values.

    Parameters
    ----------
    f
        ``(m,)`` decision values ``phi_hat(x_i)``.
    y
        ``(m,)`` labels in {0, 1}.
    w
        ``(m,)`` non-negative sample weights, or ``None`` for ones.
    max_iter, tol
        Newton iterations and the gradient tolerance.
    init
        Warm start ``(A, B)``; Platt's initial point when ``None``.

    Returns
    -------
    A, B : float
        ``A < 0`` when larger decision values mean contact.
    """
    f = np.asarray(f, dtype=float)
    y = np.asarray(y)
    w = np.ones_like(f) if w is None else np.asarray(w, dtype=float)
    pos = y == 1
    n_pos, n_neg = float(w[pos].sum()), float(w[~pos].sum())
    # Platt's smoothed targets: t+ = (N+ + 1)/(N+ + 2), t- = 1/(N- + 2)
    t = np.where(pos, (n_pos + 1.0) / (n_pos + 2.0), 1.0 / (n_neg + 2.0))
    if init is None:
        A, B = 0.0, float(np.log((n_neg + 1.0) / (n_pos + 1.0)))
    else:
        A, B = init
    sigma = 1e-12  # Hessian ridge, as in Lin et al.
    wt, ff = w * t, f * f  # the same at every iteration
    g_tol = tol * max(1.0, n_pos + n_neg)

    def objective(A: float, B: float) -> float:
        z = f * A + B
        # sum w [t z + log(1 + exp(-z))], log(1 + exp(-z)) evaluated stably
        return float(wt @ z + w @ np.logaddexp(0.0, -z))

    fval = objective(A, B)
    for _ in range(max_iter):
        p = expit(-(f * A + B))  # 1/(1+exp(fApB))
        d2 = w * p * (1.0 - p)
        d1 = wt - w * p  # w (t - p)
        h11 = float(ff @ d2) + sigma
        h22 = float(d2.sum()) + sigma
        h21 = float(f @ d2)
        g1 = float(f @ d1)
        g2 = float(d1.sum())
        if abs(g1) < g_tol and abs(g2) < g_tol:
            break
        det = h11 * h22 - h21 * h21
        dA = -(h22 * g1 - h21 * g2) / det
        dB = -(-h21 * g1 + h11 * g2) / det
        gd = g1 * dA + g2 * dB
        step = 1.0
        while step >= 1e-10:
            nA, nB = A + step * dA, B + step * dB
            nf = objective(nA, nB)
            if nf < fval + 1e-4 * step * gd:
                A, B, fval = nA, nB, nf
                break
            step /= 2.0
        else:
            break
    return float(A), float(B)


def platt_proba(f: Array, A: float, B: float, out: Array | None = None) -> Array:
    """``P(y=1|x) = 1 / (1 + exp(A f + B))`` (eq. 12), evaluated stably, same shape as ``f``.

    ``out``: a float64 array to write it to (``f`` itself for a grid's decision values that
    are not needed afterwards: no grid-sized temporaries).
    """
    z = np.multiply(np.asarray(f, dtype=float), A, out=out)
    z += B
    np.negative(z, out=z)
    return expit(z, out=z)  # one stable ufunc pass
