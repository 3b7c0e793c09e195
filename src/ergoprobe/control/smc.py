"""Spectral multiscale coverage, SMC (Mathew & Mezic 2011): the classic closed-form ergodic
feedback law, on the same Fourier basis, memory and target as eSAC.

With ``S_k(t) = int_0^t (F_k(x(tau)) - phi_k) dtau = t (c_k - phi_k)`` and
``B(t) = sum_k Lambda_k S_k(t) grad F_k(x(t))``, the law that makes the metric's decay
fastest under ``|u| <= u_max`` is, for first-order dynamics ``x_dot = u``,
``u = -u_max B / |B|``, and for the second-order dynamics ``x_ddot = u`` of the paper's probe,
``u = -u_max (c v + B) / |c v + B|`` with a velocity-feedback (damping) gain ``c > 0``
(Mathew & Mezic 2011, sec. 5). With box saturation the same direction is scaled so that the
largest component is ``u_max``. The workspace guard of :mod:`ergoprobe.control.tracking`
keeps the probe inside. Depends on :mod:`ergoprobe.basis` and :mod:`ergoprobe.ergodic`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ergoprobe._types import Coeffs, Vector
from ergoprobe.basis import FourierBasis
from ergoprobe.control.base import Observation
from ergoprobe.control.tracking import BaselineConfig, actuator_limits, guard
from ergoprobe.dynamics import ControlAffine
from ergoprobe.ergodic import ErgodicMemory
from ergoprobe.errors import ConfigError
from ergoprobe.registry import register_controller

if TYPE_CHECKING:
    from ergoprobe.config import RunConfig


def smc_S_k(memory: ErgodicMemory, phi_k: Coeffs) -> Coeffs:
    """``S_k(t) = int_0^t F_k(x(tau)) dtau - t phi_k`` ``(K_1, ..., K_n)``, from the running sum."""
    return memory.S - memory.t * phi_k


def smc_B(basis: FourierBasis, p: Vector, memory: ErgodicMemory, phi_k: Coeffs) -> Vector:
    """``B = sum_k Lambda_k S_k grad F_k(p)`` ``(n,)``."""
    return basis.grad_dot(np.asarray(p, dtype=float)[None], basis.Lambda_k * smc_S_k(memory, phi_k))[0]


class SMC:
    """The SMC feedback law of Mathew & Mezic (2011).

    Parameters
    ----------
    dynamics
        Double integrator (second-order law) or single integrator (first-order law).
    basis
        The Fourier basis of the ergodic metric.
    config
        Baseline parameters (``smc_c``, ``margin``).
    u_max, saturation
        Actuator limits (those of eSAC).
    dt
        Control period (the workspace guard's look-ahead).
    """

    def __init__(
        self,
        dynamics: ControlAffine,
        basis: FourierBasis,
        config: BaselineConfig | None = None,
        *,
        u_max: float,
        saturation: str,
        dt: float,
    ):
        if not u_max > 0:
            raise ConfigError(f"must be positive, got {u_max}", key="esac.u_max")
        self.dynamics = dynamics
        self.basis = basis
        self.config = config or BaselineConfig()
        self.u_max = float(u_max)
        self.saturation = saturation
        self.dt = float(dt)
        self.n = basis.n
        self.second_order = dynamics.n_x == 2 * self.n

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """SMC keeps no state of its own (the memory is the simulator's)."""

    def direction(self, obs: Observation) -> Vector:
        """``(n,)`` the vector whose negative the law follows: ``B`` or ``c v + B``."""
        p = obs.x[: self.n]
        B = smc_B(self.basis, p, obs.memory, obs.phi_k)
        if self.second_order:
            return self.config.smc_c * obs.x[self.n : 2 * self.n] + B
        return B

    def act(self, obs: Observation) -> Vector:
        """``u = -u_max w / |w|`` with ``w = B`` (first order) or ``c v + B`` (second order)."""
        w = self.direction(obs)
        scale = float(np.abs(w).max()) if self.saturation == "box" else float(np.linalg.norm(w))
        u = -self.u_max * w / scale if scale > 0 else np.zeros(self.n)
        return guard(obs.x, u, self.basis.bounds, self.config.margin, self.dt, self.u_max, self.saturation)


@register_controller("smc", settings=BaselineConfig, key="baselines")
def make_smc(dynamics: ControlAffine, basis: FourierBasis, config: RunConfig) -> SMC:
    """Spectral multiscale coverage on the same basis and target."""
    return SMC(dynamics, basis, config.settings("baselines"), **actuator_limits(config))
