"""Contact sensing from joint torques: a generalized-momentum observer (De Luca and
Mattone, 2005; what torque-sensing arms such as Franka's and KUKA's use) and a detector
with a slowly tracked baseline and hysteresis on the contact force the residual implies.

The observer needs only the robot's model at the measured joint state and the measured
joint torques, never the simulator's contact list. Depends on numpy.
"""

from __future__ import annotations

import math

import numpy as np

from ergoprobe._types import Array, Vector


class MomentumObserver:
    """Residual ``r`` that follows the external joint torque ``tau_ext`` with time constant ``1/K_O``.

    With the generalized momentum ``p = M(q) qd``, the dynamics give
    ``dp/dt = tau + tau_ext - c(q, qd) + dM/dt qd`` (``c``: Coriolis, centrifugal, gravity
    and passive torques), and the observer
    ``r_k = K_O (p_k - p_0 - sum_j (tau_j - c_j + Mdot_j qd_j + r_{j-1}) dt)``
    obeys ``dr/dt = K_O (tau_ext - r)``.

    Parameters
    ----------
    gain
        ``K_O``, 1/s.
    dt
        Sample period, seconds.
    """

    def __init__(self, gain: float, dt: float):
        self.gain = gain
        self.dt = dt
        self.r: list[float] | None = None

    def reset(self, M: Array, qd: Vector) -> None:
        """Start from the momentum ``M qd`` with zero residual."""
        self._s = (M @ qd).tolist()  # p_0 + the integral
        self._M_prev = np.array(M, dtype=float)
        self.r = [0.0] * len(self._s)

    def update(self, M: Array, qd: Vector, c: Vector | list[float], tau: Vector | list[float]) -> list[float]:
        """One sample: mass matrix ``M`` ``(n, n)``, velocity ``qd``, bias ``c`` and torque ``tau`` ``(n,)``;
        the residual ``r`` ``(n,)``."""
        if self.r is None:
            raise RuntimeError("MomentumObserver.update before reset")
        p, p_prev = (M @ qd).tolist(), (self._M_prev @ qd).tolist()
        np.copyto(self._M_prev, M)
        return self.update_momentum(p, p_prev, (np.asarray(tau, float) - np.asarray(c, float)).tolist())

    def update_momentum(self, p: list[float], p_prev: list[float], net: list[float]) -> list[float]:
        """:meth:`update` from the momentum ``p = M qd``, ``p_prev = M_prev qd`` (``M_prev``:
        the mass matrix of the previous sample) and ``net = tau - c`` where the caller has
        them.

        With ``Mdot dt = M - M_prev`` the integral's step is
        ``(tau - c + r) dt + p - p_prev``, kept with ``p_0`` in one sum ``s``. It runs at
        the control rate: the ``n``-vectors are plain floats.
        """
        if self.r is None:
            raise RuntimeError("MomentumObserver.update before reset")
        dt, K = self.dt, self.gain
        self._s = s = [
            si + (ni + ri) * dt + pi - qi for si, ni, ri, pi, qi in zip(self._s, net, self.r, p, p_prev, strict=True)
        ]
        self.r = [K * (pi - si) for pi, si in zip(p, s, strict=True)]
        return self.r


def contact_force(J_pos: Array, r: Vector | list[float]) -> tuple[float, float, float]:
    """The force ``(3,)`` at the tip that explains the residual: the least-squares ``F`` of ``J^T F = r``
    (``F = pinv(J^T) r = (J J^T)^-1 J r``) for the position Jacobian ``J_pos`` ``(3, n)``."""
    (a, b, c), (_, d, e), (_, _, f) = (J_pos @ J_pos.T).tolist()
    g0, g1, g2 = (J_pos @ r).tolist()
    # the inverse of the symmetric 3 x 3 matrix [[a b c] [b d e] [c e f]] by cofactors
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    D, E, F = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * A + b * B + c * C
    return (A * g0 + B * g1 + C * g2) / det, (B * g0 + D * g1 + E * g2) / det, (C * g0 + E * g1 + F * g2) / det


class ContactDetector:
    """Contact when the horizontal force rises ``on`` newtons above its slowly tracked
    baseline, released below ``off``: the paper's "rapidly changing" torque signal.

    Parameters
    ----------
    on, off
        Hysteresis thresholds, newtons (``off < on``).
    baseline_tau
        Time constant of the baseline (the slowly varying model error), seconds; the
        baseline is frozen while in contact.
    dt
        Sample period, seconds.
    """

    def __init__(self, on: float, off: float, baseline_tau: float, dt: float):
        self.on, self.off = on, off
        self.alpha = min(1.0, dt / baseline_tau)
        self.reset()

    def reset(self) -> None:
        """No contact, zero baseline."""
        self.baseline = (0.0, 0.0)
        self.active = False
        self.force = (0.0, 0.0)

    @property
    def magnitude(self) -> float:
        """The force above the baseline, newtons."""
        return math.hypot(*self.force)

    def update(self, fx: float, fy: float) -> bool:
        """One sample of the estimated horizontal tip force; whether in contact now."""
        bx, by = self.baseline
        self.force = (fx - bx, fy - by)
        self.active = self.magnitude > (self.off if self.active else self.on)
        if not self.active:
            self.baseline = (bx + self.alpha * (fx - bx), by + self.alpha * (fy - by))
        return self.active
