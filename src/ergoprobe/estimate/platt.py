"""Platt scaling, ``P(y=1|x) = 1 / (1 + exp(A phi(x) + B))`` (paper eq. 12).

The regularised maximum-likelihood fit of Platt (1999) with the target smoothing and the
Newton method with backtracking of Lin, Lin & Weng (2007), here with sample weights (a
deduplicated cell carries the count of the samples it stands for). Depends on numpy.
"""

from __future__ import annotations

import numpy as np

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

    def objective(A: float, B: float) -> float:
        z = f * A + B
        # sum w [t z + log(1 + exp(-z))], with log(1 + exp(-z)) = max(-z, 0) + log1p(exp(-|z|))
        return float(np.sum(w * (t * z + np.maximum(-z, 0.0) + np.log1p(np.exp(-np.abs(z))))))

    fval = objective(A, B)
    for _ in range(max_iter):
        fApB = f * A + B
        e = np.exp(-np.abs(fApB))
        p = np.where(fApB >= 0, e / (1.0 + e), 1.0 / (1.0 + e))  # 1/(1+exp(fApB))
        q = 1.0 - p
        d2 = w * p * q
        d1 = w * (t - p)
        h11 = float(np.sum(f * f * d2)) + sigma
        h22 = float(np.sum(d2)) + sigma
        h21 = float(np.sum(f * d2))
        g1 = float(np.sum(f * d1))
        g2 = float(np.sum(d1))
        if abs(g1) < tol * max(1.0, n_pos + n_neg) and abs(g2) < tol * max(1.0, n_pos + n_neg):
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


def platt_proba(f: Array, A: float, B: float) -> Array:
    """``P(y=1|x) = 1 / (1 + exp(A f + B))`` (eq. 12), evaluated stably."""
    z = A * np.asarray(f, dtype=float) + B
    e = np.exp(-np.abs(z))
    return np.where(z >= 0, e / (1.0 + e), 1.0 / (1.0 + e))
