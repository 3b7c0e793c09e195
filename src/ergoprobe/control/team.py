"""Centralized eSAC for a team of sensing bodies (:class:`~ergoprobe.worlds.team.TeamDynamics`).

One joint cost over the stacked state: the ergodic metric of the time average over every
sensing point of every body, history and horizon (Mathew & Mezic 2011: the team's ``c_k``
is the average over all agents' trajectories), the workspace barrier at every taxel, and a
separation term between bodies. Its discrete adjoint is block diagonal (the bodies'
dynamics are independent), and body ``b``'s block is the gradient of the joint cost in its
own state with the others held on their predicted plans (``u_0``). Each body then takes
eq. 12 with its own block, desired sensitivity ``alpha_d`` and actuator limit: the
sequential-action step of every body accounts for the others along their current plans.
A team of one body with one taxel is :class:`~ergoprobe.control.esac.ESAC`, number for
number. Depends on :mod:`ergoprobe.control.esac`.
"""

from __future__ import annotations

import numpy as np

from ergoprobe._types import Array, Coeffs, Points, Vector
from ergoprobe.basis import FourierBasis
from ergoprobe.control.base import Observation
from ergoprobe.control.esac import ESAC, ESACConfig
from ergoprobe.ergodic import ErgodicMemory, ergodic_metric


class TeamESAC:
    """eSAC over ``dynamics.bodies`` bodies carrying ``dynamics.offsets`` taxels each.

    Parameters
    ----------
    dynamics
        A :class:`~ergoprobe.worlds.team.TeamDynamics`.
    basis
        Fourier basis of the workspace.
    config
        eSAC parameters (``mode = "paper"``: the action applied at once).
    dt
        Sampling period and prediction step.
    spacing, separation_weight, separation_margin
        Bodies closer than ``D = spacing + separation_margin`` pay ``w relu(D - d)^2`` per pair
        and horizon point.
    share_every
        ``0``: centralized (above). ``s > 0``: decentralized (Abraham & Murphey 2018): body
        ``b`` knows its own statistics ``S_b`` (kept here from the measured states) and the
        others' ``S_l`` as last shared, at multiples of ``s`` seconds; its cost sees only its
        own horizon, and the others at their current positions for the separation term.
    """

    def __init__(
        self,
        dynamics,  # TeamDynamics (not imported: control does not depend on worlds)
        basis: FourierBasis,
        config: ESACConfig | None = None,
        *,
        dt: float,
        spacing: float = 0.0,
        separation_weight: float = 0.0,
        separation_margin: float = 0.0,
        share_every: float = 0.0,
    ):
        self.dynamics = dynamics
        self.basis = basis
        self.config = config or ESACConfig()
        #: the eSAC of one body: its prediction matrices, its ergodic gradient, its action
        self.single = ESAC(dynamics.body, basis, self.config, dt=dt)
        self.dt, self.N = self.single.dt, self.single.N
        self.B, self.n = int(dynamics.bodies), int(dynamics.n)
        self.offsets = np.asarray(dynamics.offsets, dtype=float)
        self.M = self.offsets.shape[0]
        self.D = float(spacing) + float(separation_margin)
        self.w_sep = float(separation_weight)
        self.share_every = float(share_every)
        self._own: list[ErgodicMemory] = []
        self._shared: list[tuple[Array, float]] = []
        self._next_share = 0.0

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Forget the bodies' own statistics (decentralized mode)."""
        self.single.reset(rng)
        self._own = [ErgodicMemory(self.basis) for _ in range(self.B)]
        self._shared = [(np.zeros(self.basis.shape), 0.0) for _ in range(self.B)]
        self._next_share = 0.0

    def predict_positions(self, x: Vector) -> Array:
        """``(B, N, n)`` body positions on the horizon under ``u_0``."""
        s, n = self.single, self.n
        xb = x.reshape(self.B, 2 * n)
        if self.B == 1 or s.u0.any():  # one body: exactly the single eSAC's prediction
            return np.stack([(s._Px_pos @ xb[b] + s._Qu_pos @ s.u0).reshape(self.N, n) for b in range(self.B)])
        return (xb @ s._Px_pos.T).reshape(self.B, self.N, n)  # u_0 = 0: x_j = A_d^j x_0

    def _points(self, pos: Array) -> Points:
        """``(B N M, n)`` taxel positions of the body positions ``pos`` ``(B, N, n)``."""
        return (pos[:, :, None, :] + self.offsets[None, None]).reshape(-1, self.n)

    def separation(self, pos: Array) -> tuple[float, Array]:
        """Separation cost ``sum_j sum_{b<l} w relu(D - |p_b - p_l|)^2`` and its gradient
        ``(B, N, n)`` at the body positions ``pos`` ``(B, N, n)``."""
        r = pos[:, None] - pos[None]  # (B, B, N, n): p_b - p_l
        d2 = np.einsum("blji,blji->blj", r, r)
        d2[np.arange(self.B), np.arange(self.B)] = np.inf  # no body repels itself
        if not (d2 < self.D * self.D).any():  # the usual case: every pair apart
            return 0.0, np.zeros_like(pos)
        d = np.sqrt(d2)
        gap = np.maximum(self.D - d, 0.0)
        val = 0.5 * self.w_sep * float(np.sum(gap * gap))  # each pair counted twice
        # d/dp_b w (D - d)^2 = -2 w (D - d) (p_b - p_l) / d
        coef = -2.0 * self.w_sep * gap / np.maximum(d, 1e-12)
        return val, np.einsum("blj,blji->bji", coef, r)

    def cost(self, x: Vector, memory: ErgodicMemory, phi_k: Coeffs) -> float:
        """The discrete joint cost of the predicted plans from ``x``: ``q E(c_k) + dt sum_j
        (barrier + separation)``, ``c_k`` over every taxel of every body."""
        s, c = self.single, self.config
        pos = self.predict_positions(x)
        pts = self._points(pos)
        t_tot = memory.t + self.N * self.dt * (self.B * self.M)
        c_k = (memory.S + self.dt * self.basis.sum_F(pts)) / t_tot
        bval, _ = s.barrier(pts)
        sval = self.separation(pos)[0] if self.B > 1 else 0.0
        return c.q * ergodic_metric(c_k, phi_k, self.basis.Lambda_k) + self.dt * (float(bval.sum()) + sval)

    def rho0(self, x: Vector, memory: ErgodicMemory, phi_k: Coeffs) -> tuple[Array, Coeffs]:
        """``(B, 2 n)`` each body's ``rho(t_0)`` (its block of the joint adjoint) and the
        predicted ``c_k``."""
        s = self.single
        pos = self.predict_positions(x)
        t_tot = memory.t + self.N * self.dt * (self.B * self.M)
        lx, c_k = s._running_grad(self._points(pos), memory, phi_k, t_tot)
        lx = lx.reshape(self.B, self.N, self.M, self.n)
        # a body's gradient sums over its taxels: d/dp F_k(p + o_m) = grad F_k at the taxel
        lx = lx.sum(axis=2) if self.M > 1 else lx[:, :, 0]
        if self.B > 1 and self.w_sep > 0:
            lx = lx + self.separation(pos)[1]
        if self.B == 1:
            return (s._M_rho @ lx[0].ravel())[None], c_k
        return lx.reshape(self.B, -1) @ s._M_rho.T, c_k

    def act(self, obs: Observation) -> Vector:
        """The stacked control ``(B n,)``: eq. 12 per body on its block of the adjoint."""
        x = obs.x
        if not np.all(np.isfinite(x)):
            raise ValueError(f"eSAC got a non-finite state {x}")
        if self.share_every > 0:
            rho = self._rho_decentralized(obs)
        else:
            rho, _ = self.rho0(x, obs.memory, obs.phi_k)
        s = self.single
        if self.B == 1 or s._R_inv_diag is None or s.u0.any():
            xb = x.reshape(self.B, 2 * self.n)
            return np.concatenate([s._act_on(xb[b], rho[b]) for b in range(self.B)])
        return self._act_all(rho).ravel()

    def _rho_decentralized(self, obs: Observation) -> Array:
        """``(B, 2 n)`` each body's ``rho(t_0)`` from its own statistics, the others' as last
        shared and its own horizon only."""
        s, n, x = self.single, self.n, obs.x
        if not self._own:
            self.reset()
        pts = (x.reshape(self.B, 2 * n)[:, None, :n] + self.offsets[None]).reshape(self.B, self.M, n)
        for b in range(self.B):  # what each body measured of itself this tick
            self._own[b].add(pts[b], self.dt)
        if obs.t + 1e-9 >= self._next_share:
            self._shared = [(m.S.copy(), m.t) for m in self._own]
            self._next_share = obs.t + self.share_every
        pos = self.predict_positions(x)
        here = np.repeat(pos[:, :1], self.N, axis=1)  # the others stay where they are
        rho = np.empty((self.B, 2 * n))
        for b in range(self.B):
            S = self._own[b].S + sum(self._shared[j][0] for j in range(self.B) if j != b)
            t = self._own[b].t + sum(self._shared[j][1] for j in range(self.B) if j != b)
            mem = _Stats(S, t)
            own = (pos[b][:, None, :] + self.offsets[None]).reshape(-1, n)
            lx, _ = s._running_grad(own, mem, obs.phi_k, t + self.N * self.dt * self.M)  # type: ignore[arg-type]
            lx = lx.reshape(self.N, self.M, n).sum(axis=1)
            if self.B > 1 and self.w_sep > 0:
                view = here.copy()
                view[b] = pos[b]
                lx = lx + self.separation(view)[1][b]
            rho[b] = s._M_rho @ lx.ravel()
        return rho

    def _act_all(self, rho: Array) -> Array:
        """``(B, n)`` eq. 12 for every body at once (``u_0 = 0``, diagonal ``R``: as
        :meth:`ESAC._act_on`), each saturated on its own."""
        s, c = self.single, self.config
        hr = rho @ s._hT.T  # (B, n_u)
        Rh = s._R_inv_diag * hr
        u = Rh * (c.alpha_d / (1.0 + np.sum(hr * Rh, axis=1)))[:, None]
        if c.saturation == "norm":
            nu = np.sqrt(np.sum(u * u, axis=1))
            return u * np.where(nu > c.u_max, c.u_max / np.maximum(nu, 1e-300), 1.0)[:, None]
        return np.minimum(np.maximum(u, -c.u_max), c.u_max)


class _Stats:
    """``S`` and ``t`` of a time average, as :class:`ErgodicMemory` holds them."""

    def __init__(self, S: Array, t: float):
        self.S, self.t = S, t
