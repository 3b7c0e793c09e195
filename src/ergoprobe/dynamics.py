"""Control-affine dynamics ``x_dot = f(x, u) = g(x) + h(x) u`` (paper eq. 5).

A model gives ``g``, ``h``, the Jacobian ``A = df/dx`` and a one-step map. The double
integrator of the paper (eqs. 13-14) and the single integrator are linear time-invariant, so
they also expose exact discretisations ``(A_d, B_d)`` that the fast eSAC path uses.
Depends on numpy and scipy.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from scipy.linalg import expm

from ergoprobe._types import Array, Vector
from ergoprobe.errors import ConfigError


@runtime_checkable
class ControlAffine(Protocol):
    """Protocol for control-affine dynamics.

    Attributes
    ----------
    n_x : int
        State dimension.
    n_u : int
        Control dimension.
    n_pos : int
        The first ``n_pos`` state entries are the probe position.
    """

    n_x: int
    n_u: int
    n_pos: int

    def g(self, x: Vector) -> Vector:
        """Drift ``(n_x,)``."""
        ...

    def h(self, x: Vector) -> Array:
        """Control matrix ``(n_x, n_u)``."""
        ...

    def A(self, x: Vector, u: Vector) -> Array:
        """Jacobian ``df/dx`` ``(n_x, n_x)``."""
        ...

    def step(self, x: Vector, u: Vector, dt: float) -> Vector:
        """State after holding ``u`` for ``dt``."""
        ...


def f(dyn: ControlAffine, x: Vector, u: Vector) -> Vector:
    """``f(x, u) = g(x) + h(x) u`` (eq. 5)."""
    return dyn.g(x) + dyn.h(x) @ u


def rk4_step(dyn: ControlAffine, x: Vector, u: Vector, dt: float) -> Vector:
    """One classical Runge-Kutta step with ``u`` held constant; for nonlinear models."""
    k1 = f(dyn, x, u)
    k2 = f(dyn, x + 0.5 * dt * k1, u)
    k3 = f(dyn, x + 0.5 * dt * k2, u)
    k4 = f(dyn, x + dt * k3, u)
    return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


class LinearDynamics:
    """``x_dot = F x + G u`` with exact zero-order-hold discretisation.

    Parameters
    ----------
    F
        ``(n_x, n_x)`` state matrix.
    G
        ``(n_x, n_u)`` input matrix.
    n_pos
        Number of leading state entries that are the probe position.
    """

    def __init__(self, F: Array, G: Array, n_pos: int):
        self.F = np.asarray(F, dtype=float)
        self.G = np.asarray(G, dtype=float)
        self.n_x = self.F.shape[0]
        self.n_u = self.G.shape[1]
        self.n_pos = int(n_pos)
        self._cache: dict[float, tuple[Array, Array]] = {}

    def g(self, x: Vector) -> Vector:
        return self.F @ x

    def h(self, x: Vector) -> Array:
        return self.G

    def A(self, x: Vector, u: Vector) -> Array:
        return self.F

    def discretize(self, dt: float) -> tuple[Array, Array]:
        """Exact ``(A_d, B_d)`` with ``x_{j+1} = A_d x_j + B_d u_j`` for a hold of ``dt``.

        ``[[A_d, B_d], [0, I]] = expm([[F, G], [0, 0]] dt)`` (Van Loan).
        """
        key = float(dt)
        if key not in self._cache:
            M = np.zeros((self.n_x + self.n_u, self.n_x + self.n_u))
            M[: self.n_x, : self.n_x] = self.F
            M[: self.n_x, self.n_x :] = self.G
            E = expm(M * dt)
            self._cache[key] = (E[: self.n_x, : self.n_x], E[: self.n_x, self.n_x :])
        return self._cache[key]

    def step(self, x: Vector, u: Vector, dt: float) -> Vector:
        Ad, Bd = self.discretize(dt)
        return Ad @ x + Bd @ u


class DoubleIntegrator(LinearDynamics):
    """The paper's probe model (eqs. 13-14): ``x = [p, v]``, ``p_dot = v``, ``v_dot = u``.

    Parameters
    ----------
    n
        Workspace dimension (2 or 3); the state has ``2 n`` entries.
    """

    def __init__(self, n: int = 2):
        if n not in (1, 2, 3):
            raise ConfigError(f"DoubleIntegrator dimension must be 1, 2 or 3, got {n}")
        F = np.zeros((2 * n, 2 * n))
        F[:n, n:] = np.eye(n)
        G = np.zeros((2 * n, n))
        G[n:, :] = np.eye(n)
        super().__init__(F, G, n_pos=n)
        self.n = n

    def __repr__(self) -> str:
        return f"DoubleIntegrator({self.n})"

    def step(self, x: Vector, u: Vector, dt: float) -> Vector:
        # exact: p' = p + v dt + u dt^2 / 2, v' = v + u dt
        n = self.n
        out = np.empty_like(x, dtype=float)
        out[:n] = x[:n] + x[n:] * dt + 0.5 * u * dt * dt
        out[n:] = x[n:] + u * dt
        return out


class SingleIntegrator(LinearDynamics):
    """``p_dot = u``: velocity-controlled probe.

    Parameters
    ----------
    n
        Workspace dimension.
    """

    def __init__(self, n: int = 2):
        if n not in (1, 2, 3):
            raise ConfigError(f"SingleIntegrator dimension must be 1, 2 or 3, got {n}")
        super().__init__(np.zeros((n, n)), np.eye(n), n_pos=n)
        self.n = n

    def __repr__(self) -> str:
        return f"SingleIntegrator({self.n})"

    def step(self, x: Vector, u: Vector, dt: float) -> Vector:
        return x + u * dt


def make_dynamics(name: str, n: int) -> LinearDynamics:
    """Build a dynamics model by name (``double_integrator`` or ``single_integrator``)."""
    table = {"double_integrator": DoubleIntegrator, "single_integrator": SingleIntegrator}
    if name not in table:
        raise ConfigError(f"unknown dynamics {name!r}; allowed: {', '.join(sorted(table))}")
    return table[name](n)
