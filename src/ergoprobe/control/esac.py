"""Ergodic Sequential Action Control, eSAC (paper section III-C, Algorithm 1).

At each sampling instant: predict the state on ``[t_i, t_i + T]`` under the default control
``u_0``; integrate the adjoint ``rho`` backwards; take the closed-form action ``u*`` of
eq. 12 and saturate it to the actuator limits. ``mode="sac"`` adds the full SAC search over
the application time ``tau`` and a backtracking search over the duration (Ansari & Murphey
2016).

Discretisation (exact for the linear models): horizon states ``x_1..x_N`` with
``x_{j+1} = A_d x_j + B_d u_0`` and ``N dt = T``; the time average is
``c_k = (S_k + dt sum_j F_k(x_j)) / (t_past + T)``. The discrete adjoint
``lambda_N = dt l_x(x_N)``, ``lambda_j = dt l_x(x_j) + A_d^T lambda_{j+1}`` is the exact gradient
of the discrete cost, and ``rho(t_j) = A_d^T lambda_{j+1}``; then the mode-insertion gradient
``dJ/dlambda = rho^T (f(x, u) - f(x, u_0))`` (eq. 11) is exact. The paper writes the adjoint
with the opposite sign and ``2q/T`` for ``2q/(t_past + T)``.

Depends on :mod:`ergoprobe.basis`, :mod:`ergoprobe.dynamics`, :mod:`ergoprobe.ergodic`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ergoprobe._types import Array, Coeffs, Points, Vector
from ergoprobe.basis import FourierBasis, contract, outer_sum
from ergoprobe.control.base import Observation
from ergoprobe.dynamics import ControlAffine, LinearDynamics
from ergoprobe.ergodic import ErgodicMemory, ergodic_metric
from ergoprobe.errors import ConfigError
from ergoprobe.registry import register_controller
from ergoprobe.validate import check_instance, rule, short

if TYPE_CHECKING:
    from ergoprobe.config import RunConfig


@dataclass(frozen=True)
class ESACConfig:
    """eSAC parameters (paper defaults: ``q=30, R=diag(0.01), T=0.8, alpha_d=-555``).

    Attributes
    ----------
    q
        Weight of the ergodic metric (eq. 6).
    R
        Control weight: a scalar ``r`` for ``r I`` or a list, the diagonal.
    T
        Prediction horizon in seconds.
    alpha_d
        Desired sensitivity of the cost to the action (negative).
    u_max
        Actuator limit (the paper gives none): a stronger probe turns around faster at a
        surface and so reaches the far sides of concave shapes sooner (see docs/tuning.md).
    saturation
        ``"norm"`` scales ``u*`` into the ball ``|u| <= u_max`` (keeps the action's direction);
        ``"box"`` clips each component to ``[-u_max, u_max]``.
    barrier_weight, barrier_margin
        Workspace barrier ``w sum_i relu(l_i + m - p_i)^2 + relu(p_i - u_i + m)^2``: the cosine
        basis mirrors at the walls, so without it nothing keeps the probe inside.
    mode
        ``"paper"``: apply ``u*(t_i)`` now (Algorithm 1). ``"sac"``: choose the application
        time and duration (full SAC).
    beta
        SAC's time penalty exponent in ``J_tau = |u*(tau)| + dJ/dlambda(tau) + (tau - t_i)^beta``.
    fast
        Use the vectorised closed-form path for linear dynamics (same numbers as the
        reference loop to 1e-9); set False to force the reference path.
    """

    q: float = field(default=30.0, metadata=rule(gt=0))
    R: float | tuple[float, ...] = 0.01
    T: float = field(default=0.8, metadata=rule(gt=0, le=60))
    alpha_d: float = field(default=-555.0, metadata=rule(lt=0))
    u_max: float = field(default=6.0, metadata=rule(gt=0))
    saturation: str = "norm"
    barrier_weight: float = field(default=500.0, metadata=rule(ge=0))
    barrier_margin: float = field(default=0.03, metadata=rule(ge=0))
    mode: str = "paper"
    beta: float = field(default=1.6, metadata=rule(gt=0, le=100))
    fast: bool = True

    def __post_init__(self) -> None:
        check_instance(self, "esac.")  # types and the ranges declared on the fields
        if self.saturation not in ("norm", "box"):
            raise ConfigError(f"unknown saturation {self.saturation!r}; allowed: norm, box", key="esac.saturation")
        if self.mode not in ("paper", "sac"):
            raise ConfigError(f"unknown mode {self.mode!r}; allowed: paper, sac", key="esac.mode")
        if np.any(np.asarray(self.R, dtype=float) <= 0):
            raise ConfigError(f"must be positive, got {short(self.R)}", key="esac.R")

    def horizon_points(self, dt: float) -> int:
        """Number of horizon points ``round(T / dt)`` at the sampling period ``dt``."""
        return max(1, int(round(self.T / dt)))


@dataclass
class Plan:
    """One eSAC solve, kept for inspection and tests.

    Attributes
    ----------
    xs : numpy.ndarray
        ``(N + 1, n_x)`` predicted states ``x_0..x_N`` under ``u_0``.
    lam : numpy.ndarray
        ``(N + 1, n_x)`` discrete adjoint ``lambda_j`` (row 0 holds ``rho(t_0)``).
    rho0 : numpy.ndarray
        ``(n_x,)`` ``rho(t_0)``.
    u_star : numpy.ndarray
        ``(n_u,)`` saturated action.
    c_k : numpy.ndarray
        ``(K_1, ..., K_n)`` predicted time average over history and horizon.
    """

    xs: Array
    lam: Array
    rho0: Vector
    u_star: Vector
    c_k: Coeffs
    tau_index: int = 0
    duration: float = 0.0
    extras: dict = field(default_factory=dict)


def saturate(u: Vector, u_max: float, kind: str = "norm") -> Vector:
    """Actuator limits: scale into ``|u| <= u_max`` (``"norm"``) or clip per axis (``"box"``)."""
    if kind == "box":
        return np.clip(u, -u_max, u_max)
    norm = float(np.linalg.norm(u))
    return u * (u_max / norm) if norm > u_max else u


def _grad_3d(tabs: list[Array], dtabs: list[Array], W: Coeffs) -> Points:
    """``sum_k W_k grad F_k`` ``(m, 3)`` at ``m`` points from their cos tables ``tabs`` and
    derivative tables ``dtabs`` (each ``(m, K_i)``): the three products of
    :func:`~ergoprobe.basis.contract` sharing their contraction of the last axis (one matrix
    product for all three) and of the second."""
    (c0, c1, c2), (d0, d1, d2) = tabs, dtabs
    m, (K0, K1, K2) = c0.shape[0], W.shape
    # sum_c W[a, b, c] t[c] for t = c_2 and t = d_2: (2, m, K0, K1)
    A = (np.concatenate([c2, d2]) @ W.reshape(K0 * K1, K2).T).reshape(2, m, K0, K1)
    Ac = np.einsum("stab,tb->sta", A, c1)  # then the second axis with c_1: (2, m, K0)
    Ad = np.einsum("tab,tb->ta", A[0], d1)  # or with d_1, for the derivative along it
    g = np.empty((m, 3))
    g[:, 0] = np.einsum("ta,ta->t", Ac[0], d0)
    g[:, 1] = np.einsum("ta,ta->t", Ad, c0)
    g[:, 2] = np.einsum("ta,ta->t", Ac[1], c0)
    return g


class ESAC:
    """The eSAC feedback law.

    Parameters
    ----------
    dynamics
        Control-affine model of the probe.
    basis
        Fourier basis of the ergodic metric over the workspace.
    config
        Parameters; defaults are the paper's.
    dt
        Sampling period ``t_s`` (the world's control period) and prediction step:
        ``round(T / dt)`` horizon points.
    """

    def __init__(self, dynamics: ControlAffine, basis: FourierBasis, config: ESACConfig | None = None, *, dt: float):
        if not (isinstance(dt, int | float) and 0 < dt <= (config or ESACConfig()).T):
            raise ConfigError(f"must be in (0, esac.T], got {dt!r}", key="dt")
        self.dynamics = dynamics
        self.basis = basis
        self.config = config or ESACConfig()
        self.dt = float(dt)
        self.N = self.config.horizon_points(self.dt)
        c = self.config
        m = dynamics.n_u
        R = np.asarray(c.R, dtype=float)
        if R.ndim == 1 and R.shape != (m,):
            raise ConfigError(f"must be one number or {m} (one per control), got {len(R)}", key="esac.R")
        self.R = np.diag(np.broadcast_to(R, (m,)).astype(float)) if R.ndim <= 1 else R
        self.u0 = np.zeros(m)
        self._lin = isinstance(dynamics, LinearDynamics)
        self._schedule: tuple[float, float, Vector] | None = None
        if self._lin:
            Ad, Bd = dynamics.discretize(self.dt)  # type: ignore[union-attr]
            N = self.N
            P = np.empty((N + 1, dynamics.n_x, dynamics.n_x))
            P[0] = np.eye(dynamics.n_x)
            for j in range(1, N + 1):
                P[j] = Ad @ P[j - 1]
            # Q_j = sum_{i<j} A_d^i B_d, so that x_j = P_j x_0 + Q_j u_0
            Q = np.zeros((N + 1, dynamics.n_x, m))
            for j in range(1, N + 1):
                Q[j] = Q[j - 1] + P[j - 1] @ Bd
            self._Ad, self._Bd, self._P, self._Q = Ad, Bd, P, Q
            # (N, n_pos, n_x): rows of A_d^j that see the position part of l_x
            self._P_pos = np.ascontiguousarray(P[1:, : dynamics.n_pos, :])
            npos = dynamics.n_pos
            # rho(t_0) = dt sum_j (A_d^j)^T_pos l_x(x_j) as one (n_x, N n_pos) matrix
            self._M_rho = np.ascontiguousarray(self.dt * self._P_pos.transpose(2, 0, 1).reshape(dynamics.n_x, N * npos))
            # positions of the prediction: x_j[:n_pos] = P_j[:n_pos] x_0 + Q_j[:n_pos] u_0
            self._Px_pos = np.ascontiguousarray(P[1:, :npos, :].reshape(N * npos, dynamics.n_x))
            self._Qu_pos = np.ascontiguousarray(Q[1:, :npos, :].reshape(N * npos, m))
            # the tables' frequencies and offsets stacked over axes, (n_pos, K_max), zero-padded
            Kmax = max(basis.shape)
            om = np.zeros((npos, Kmax))
            for i in range(npos):
                om[i, : basis.shape[i]] = basis.omega[i]
            self._omega = om
            self._omega1 = np.pi / basis.L[:npos]  # omega_1 per axis: the tables' base frequency
            self._low = basis.low[:npos]
            self._m_omega = [-w for w in basis.omega]
            self._dt_hk = self.dt / basis.h_k
            self._Lambda_hk = basis.Lambda_k / basis.h_k
            self._bar_lo = basis.bounds[:, 0] + c.barrier_margin
            self._bar_hi = basis.bounds[:, 1] - c.barrier_margin
            # h(x) is constant for linear dynamics
            self._hT = np.ascontiguousarray(dynamics.h(np.zeros(dynamics.n_x)).T)
        # the closed form of eq. 12 for u_0 = 0 and a diagonal R (Sherman-Morrison)
        self._R_inv_diag = 1.0 / np.diag(self.R) if np.allclose(self.R, np.diag(np.diag(self.R))) else None

    # -- the pieces of Algorithm 1 ----------------------------------------------------------
    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Forget a scheduled SAC action."""
        self._schedule = None

    def _step_jacobian(self, x: Vector, u: Vector) -> Array:
        if self._lin:
            return self._Ad
        # finite-difference Jacobian of the one-step map for nonlinear models
        dt, n = self.dt, x.shape[0]
        J = np.empty((n, n))
        for i in range(n):
            e = np.zeros(n)
            e[i] = 1e-6
            J[:, i] = (self.dynamics.step(x + e, u, dt) - self.dynamics.step(x - e, u, dt)) / 2e-6
        return J

    def barrier(self, p: Points) -> tuple[Array, Points]:
        """Workspace barrier value ``(N,)`` and gradient ``(N, n)`` at positions ``p``."""
        c = self.config
        lo = self.basis.bounds[:, 0] + c.barrier_margin
        hi = self.basis.bounds[:, 1] - c.barrier_margin
        below = np.minimum(p - lo, 0.0)
        above = np.maximum(p - hi, 0.0)
        val = c.barrier_weight * np.sum(below**2 + above**2, axis=1)
        grad = 2.0 * c.barrier_weight * (below + above)
        return val, grad

    def predict(self, x0: Vector, u: Array | None = None) -> Array:
        """Predicted states ``(N + 1, n_x)`` from ``x0`` under ``u`` ((N, n_u) schedule) or ``u_0``."""
        c = self.config
        if u is None and self._lin and c.fast:
            # closed form x_j = A_d^j x_0 + Q_j u_0
            return self._P @ x0 + self._Q @ self.u0
        xs = np.empty((self.N + 1, self.dynamics.n_x))
        xs[0] = x0
        for j in range(self.N):
            uj = self.u0 if u is None else u[j]
            xs[j + 1] = self.dynamics.step(xs[j], uj, self.dt)
        return xs

    def cost(self, xs: Array, memory: ErgodicMemory, phi_k: Coeffs) -> float:
        """Discrete trajectory cost ``q E(c_k) + sum_j dt b(x_j)`` over ``x_1..x_N`` (eq. 6
        without the control term, which the action search treats separately)."""
        c = self.config
        pos = xs[1:, : self.dynamics.n_pos]
        t_tot = memory.t + self.N * self.dt
        c_k = (memory.S + self.dt * self.basis.sum_F(pos)) / t_tot
        bval, _ = self.barrier(pos)
        return c.q * ergodic_metric(c_k, phi_k, self.basis.Lambda_k) + self.dt * float(bval.sum())

    def _l_x(self, pos: Points, memory: ErgodicMemory, phi_k: Coeffs) -> tuple[Points, Coeffs]:
        """Running-cost gradient in position ``(N, n_pos)`` and the predicted ``c_k``."""
        c = self.config
        t_tot = memory.t + self.N * self.dt
        if c.fast:
            c_k = (memory.S + self.dt * self.basis.sum_F(pos)) / t_tot
            W = self.basis.Lambda_k * (c_k - phi_k)
            g = (2.0 * c.q / t_tot) * self.basis.grad_dot(pos, W)
        else:
            # reference: form F_k and grad F_k per point
            F = self.basis.F(pos)
            c_k = (memory.S + self.dt * F.sum(axis=0)) / t_tot
            W = self.basis.Lambda_k * (c_k - phi_k)
            gF = self.basis.grad_F(pos)
            axes = tuple(range(1, 1 + self.basis.n))
            # dl/dx = (2q/(t_past+T)) sum_k Lambda_k (c_k - phi_k) grad F_k(x)
            g = (2.0 * c.q / t_tot) * np.sum(W[None, ..., None] * gF, axis=axes)
        _, bgrad = self.barrier(pos)
        return g + bgrad, c_k

    def adjoint(self, xs: Array, memory: ErgodicMemory, phi_k: Coeffs) -> tuple[Array, Coeffs]:
        """Discrete adjoint ``lambda`` ``(N + 1, n_x)``; row 0 is ``rho(t_0) = A_d^T lambda_1``."""
        npos = self.dynamics.n_pos
        lx, c_k = self._l_x(xs[1:, :npos], memory, phi_k)
        N, nx = self.N, self.dynamics.n_x
        lam = np.zeros((N + 1, nx))
        # lambda_N = dt l_x(x_N);  lambda_j = dt l_x(x_j) + A_d^T lambda_{j+1}
        lam[N, :npos] = self.dt * lx[N - 1]
        for j in range(N - 1, 0, -1):
            Aj = self._step_jacobian(xs[j], self.u0)
            lam[j] = Aj.T @ lam[j + 1]
            lam[j, :npos] += self.dt * lx[j - 1]
        lam[0] = self._step_jacobian(xs[0], self.u0).T @ lam[1]
        return lam, c_k

    def _plan_fast(self, x: Vector, memory: ErgodicMemory, phi_k: Coeffs) -> Plan:
        """Algorithm 1 for linear dynamics in a few array operations (same numbers as
        :meth:`predict`, :meth:`adjoint` and :meth:`action`; tested to 1e-9)."""
        u, rho0, c_k = self._step_fast(x, memory, phi_k)
        xs = np.concatenate([x[None], self._P[1:] @ x + self._Q[1:] @ self.u0])
        return Plan(xs, np.empty((0, x.shape[0])), rho0, u, c_k)

    def _step_fast(self, x: Vector, memory: ErgodicMemory, phi_k: Coeffs) -> tuple[Vector, Vector, Coeffs]:
        """``(u*, rho(t_0), c_k)`` of one eSAC step for linear dynamics.

        Prediction ``x_j = A_d^j x_0 + Q_j u_0``; one cos and one sin table for all axes;
        ``c_k`` and ``sum_k W_k grad F_k`` share them; ``rho(t_0)`` is one matrix-vector product;
        with ``u_0 = 0`` and a diagonal ``R`` the action of eq. 12 by Sherman-Morrison.
        """
        npos, N = self.dynamics.n_pos, self.N
        pos = (self._Px_pos @ x + self._Qu_pos @ self.u0).reshape(N, npos)
        lx, c_k = self._running_grad(pos, memory, phi_k, memory.t + N * self.dt)
        rho0 = self._M_rho @ lx.ravel()
        return self._act_on(x, rho0), rho0, c_k

    def _running_grad(self, pos: Points, memory: ErgodicMemory, phi_k: Coeffs, t_tot: float) -> tuple[Points, Coeffs]:
        """``l_x`` ``(m, n_pos)`` at the predicted sensing points ``pos`` ``(m, n_pos)`` and
        the predicted ``c_k``, the time average over ``t_tot`` seconds (history and horizon)."""
        c, b = self.config, self.basis
        npos, m = pos.shape[1], pos.shape[0]
        cs, sn = self._tables(pos)
        if npos == 2:
            K0, K1 = b.shape
            c0, c1 = cs[:, 0, :K0], cs[:, 1, :K1]
            c_k = (memory.S + (c0.T @ c1) * self._dt_hk) / t_tot
            Wh = self._Lambda_hk * (c_k - phi_k)
            # d/dx_i cos(w x) = -w sin(w x): the -w goes into the weights
            g = np.empty((m, 2))
            g[:, 0] = np.einsum("tb,tb->t", sn[:, 0, :K0] @ (self._m_omega[0][:, None] * Wh), c1)
            g[:, 1] = np.einsum("tb,tb->t", c0 @ (Wh * self._m_omega[1][None, :]), sn[:, 1, :K1])
        else:
            tabs = [cs[:, i, : b.shape[i]] for i in range(npos)]
            dtabs = [self._m_omega[i] * sn[:, i, : b.shape[i]] for i in range(npos)]
            c_k = (memory.S + outer_sum(tabs) * self._dt_hk) / t_tot
            Wh = self._Lambda_hk * (c_k - phi_k)
            if npos == 3:
                g = _grad_3d(tabs, dtabs, Wh)
            else:
                g = np.stack(
                    [contract([dtabs[j] if j == i else tabs[j] for j in range(npos)], Wh) for i in range(npos)], 1
                )
        # barrier gradient 2 w (p - clip(p, lo + m, hi - m))
        lx = (2.0 * c.q / t_tot) * g + (2.0 * c.barrier_weight) * (
            pos - np.minimum(np.maximum(pos, self._bar_lo), self._bar_hi)
        )
        return lx, c_k

    def _tables(self, pos: Points) -> tuple[Array, Array]:
        """``cos`` and ``sin`` of ``omega_k (x - l)`` ``(m, n_pos, K_max)`` at the points ``pos`` ``(m, n_pos)``.

        ``omega_k = k pi / L`` on each axis, so the tables are the powers ``z^k`` of one unit
        complex number per coordinate, ``z = exp(i pi (x - l) / L)``: filled by doubling
        (``z^(k + j) = z^k z^j``, about ``log2 K`` products) instead of ``2 m n K``
        trigonometric calls, which cost most of a step. Equal to them within a few
        ``1e-15`` for the basis's ``K`` (tested).
        """
        K = self._omega.shape[1]
        Z = np.empty((K, *pos.shape), dtype=complex)  # power-major: each product is contiguous
        Z[0] = 1.0
        if K > 1:
            theta = (pos - self._low) * self._omega1
            np.cos(theta, out=Z[1].real)
            np.sin(theta, out=Z[1].imag)
        k = 2
        while k < K:
            j = min(k, K - k)
            np.multiply(Z[:j], Z[k // 2] * Z[k - k // 2], out=Z[k : k + j])
            k += j
        Z = Z.transpose(1, 2, 0)
        return np.ascontiguousarray(Z.real), np.ascontiguousarray(Z.imag)

    def _act_on(self, x: Vector, rho0: Vector) -> Vector:
        """The saturated action of eq. 12 for the adjoint ``rho(t_0)`` ``(n_x,)``."""
        c = self.config
        if self._R_inv_diag is not None and not self.u0.any():
            hr = self._hT @ rho0
            Rh = self._R_inv_diag * hr
            u = Rh * (c.alpha_d / (1.0 + float(hr @ Rh)))
            if c.saturation == "norm":
                nu = math.sqrt(float(u @ u))
                u = u * (c.u_max / nu) if nu > c.u_max else u
            else:
                u = np.minimum(np.maximum(u, -c.u_max), c.u_max)
            return u
        return self.action(x, rho0)

    def action(self, x: Vector, rho: Vector) -> Vector:
        """Closed-form action of eq. 12, saturated.

        ``u* = (Lambda + R^T)^-1 [Lambda u_0 + h(x)^T rho alpha_d]``, ``Lambda = h^T rho rho^T h``.
        """
        h = self.dynamics.h(x)
        hr = h.T @ rho
        Lam = np.outer(hr, hr)
        u = np.linalg.solve(Lam + self.R.T, Lam @ self.u0 + hr * self.config.alpha_d)
        return saturate(u, self.config.u_max, self.config.saturation)

    def plan(self, x: Vector, memory: ErgodicMemory, phi_k: Coeffs) -> Plan:
        """Prediction, adjoint and action at state ``x`` (Algorithm 1, lines 2-3)."""
        c = self.config
        if not np.all(np.isfinite(x)):
            raise ValueError(f"eSAC got a non-finite state {x}")
        if c.mode == "paper" and self._lin and c.fast:
            return self._plan_fast(x, memory, phi_k)
        xs = self.predict(x)
        lam, c_k = self.adjoint(xs, memory, phi_k)
        rho0 = lam[0]
        if c.mode == "paper":
            return Plan(xs, lam, rho0, self.action(x, rho0), c_k)
        return self._sac_search(xs, lam, c_k, memory, phi_k)

    def _sac_search(self, xs: Array, lam: Array, c_k: Coeffs, memory: ErgodicMemory, phi_k: Coeffs) -> Plan:
        c = self.config
        N = self.N
        # rho(t_j) = A_d^T lambda_{j+1}: sensitivity to an action inserted at t_j
        rho = np.empty_like(lam[:N])
        rho[0] = lam[0]
        for j in range(1, N):
            rho[j] = self._step_jacobian(xs[j], self.u0).T @ lam[j + 1]
        us = np.array([self.action(xs[j], rho[j]) for j in range(N)])
        dJ = np.array([rho[j] @ (self.dynamics.h(xs[j]) @ (us[j] - self.u0)) for j in range(N)])
        t = np.arange(N) * self.dt
        J_tau = np.linalg.norm(us, axis=1) + dJ + t**c.beta
        j = int(np.argmin(J_tau))
        # backtrack the duration: lambda = T/4, T/8, ... until the predicted cost decreases
        J0 = self.cost(xs, memory, phi_k)
        n_steps = max(1, N // 4)
        chosen = 1
        while n_steps >= 1:
            sched = np.tile(self.u0, (N, 1))
            sched[j : j + n_steps] = us[j]
            if self.cost(self.predict(xs[0], sched), memory, phi_k) < J0:
                chosen = n_steps
                break
            n_steps //= 2
        return Plan(
            xs,
            lam,
            rho[0],
            us[j],
            c_k,
            tau_index=j,
            duration=chosen * self.dt,
            extras={"dJ_dlambda": dJ, "J_tau": J_tau},
        )

    def act(self, obs: Observation) -> Vector:
        """The control to hold for the next sampling period."""
        c = self.config
        if c.mode == "paper":
            if self._lin and c.fast:
                if not np.all(np.isfinite(obs.x)):
                    raise ValueError(f"eSAC got a non-finite state {obs.x}")
                return self._step_fast(obs.x, obs.memory, obs.phi_k)[0]
            return self.plan(obs.x, obs.memory, obs.phi_k).u_star
        if self._schedule is not None:
            t0, t1, u = self._schedule
            if t0 <= obs.t + 1e-12 < t1:
                return u
        plan = self.plan(obs.x, obs.memory, obs.phi_k)
        start = obs.t + plan.tau_index * self.dt
        self._schedule = (start, start + plan.duration, plan.u_star)
        return plan.u_star if plan.tau_index == 0 else self.u0.copy()


@register_controller("esac", settings=ESACConfig)
def make_esac(dynamics: ControlAffine, basis: FourierBasis, config: RunConfig) -> ESAC:
    """eSAC with the run's ``esac`` settings, sampling at the run's control period (for a
    team or an array, :class:`~ergoprobe.control.team.TeamESAC` with the ``probes`` settings)."""
    if hasattr(dynamics, "bodies"):
        from ergoprobe.control.team import TeamESAC

        team = config.settings("probes")
        return TeamESAC(  # type: ignore[return-value]
            dynamics,
            basis,
            config.settings("esac"),
            dt=config.dt,
            spacing=dynamics.spacing,  # type: ignore[attr-defined]
            separation_weight=team.separation_weight,
            separation_margin=team.separation_margin,
            share_every=team.share_every,
        )
    return ESAC(dynamics, basis, config.settings("esac"), dt=config.dt)
