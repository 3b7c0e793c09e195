"""The controller interface: ``reset(rng)`` and ``act(obs) -> u``.

An :class:`Observation` carries everything a controller may use at one control tick: the
time, the measured state, the executed-trajectory memory and the current target. Depends
on :mod:`ergoprobe.ergodic`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ergoprobe._types import Coeffs, GridValues, Vector
from ergoprobe.ergodic import ErgodicMemory
from ergoprobe.grid import Grid


@dataclass(frozen=True, eq=False)
class Observation:
    """What a controller sees at one tick.

    Attributes
    ----------
    t : float
        Simulation time.
    x : numpy.ndarray
        ``(n_x,)`` measured state.
    memory : ErgodicMemory
        Running statistics of the executed trajectory (read only for controllers).
    phi_k : numpy.ndarray
        ``(K_1, ..., K_n)`` Fourier coefficients of the current target density.
    grid : Grid
        The grid of ``target`` and ``probability``.
    target : numpy.ndarray
        ``(N_1, ..., N_n)`` target density ``Phi`` (integrates to 1 over the workspace).
    probability : numpy.ndarray or None
        ``(N_1, ..., N_n)`` estimated ``P(y=1|x)``, or ``None`` before both classes are seen.
    """

    t: float
    x: Vector
    memory: ErgodicMemory
    phi_k: Coeffs
    grid: Grid
    target: GridValues
    probability: GridValues | None = None

    def __post_init__(self) -> None:
        # a controller never acts on a state it cannot trust (NaN would silently give u = 0)
        if not (math.isfinite(self.t) and all(map(math.isfinite, np.ravel(self.x).tolist()))):
            raise ValueError(f"an observation needs a finite time and state, got t={self.t}, x={self.x}")


@runtime_checkable
class Controller(Protocol):
    """A feedback law for the probe."""

    def reset(self, rng: np.random.Generator) -> None:
        """Forget internal state; take the run's generator."""
        ...

    def act(self, obs: Observation) -> Vector:
        """The control ``(n_u,)`` to hold for the next sampling period."""
        ...
