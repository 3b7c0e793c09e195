"""Greedy expected entropy reduction, gEER: the paper's baseline (section V, Fig. e_greedy_esac).

"The algorithm samples nearby states centered at the robot probe's current location for
regions with the largest probability of acquiring a collision measurement. The algorithm
then moves the probe to that location, sampling along the way." Here: ``m`` candidates
uniform in a ball of radius ``r`` around the probe (clipped into the workspace), scored by
``P(y=1|x)`` of the current estimate (or, as an option, by the expected reduction of the
binary entropy, which for a noise-free bit is ``H(P) = -P log P - (1-P) log(1-P)``); the
best is tracked with the saturated waypoint law until it is reached or ``geer_timeout``
passes. Before the estimate exists (one class seen) every candidate scores the same and
the first, a uniformly random one, is taken. Depends on :mod:`ergoprobe.control.tracking`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ergoprobe._types import Array, Points, Vector
from ergoprobe.basis import FourierBasis
from ergoprobe.control.base import Observation
from ergoprobe.control.tracking import BaselineConfig, WaypointController, actuator_limits
from ergoprobe.dynamics import ControlAffine
from ergoprobe.registry import register_controller

if TYPE_CHECKING:
    from ergoprobe.config import RunConfig


def binary_entropy(P: Array) -> Array:
    """``H(P) = -P log P - (1 - P) log(1 - P)`` in nats, ``0`` at ``P`` in {0, 1}."""
    P = np.clip(np.asarray(P, dtype=float), 0.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        H = -(P * np.log(P) + (1.0 - P) * np.log1p(-P))
    return np.nan_to_num(H, nan=0.0)


def geer_scores(P: Array, criterion: str = "probability") -> Array:
    """Score of each candidate from its ``P(y=1|x)``: ``P`` itself or ``H(P)``."""
    if criterion == "entropy":
        return binary_entropy(P)
    return np.asarray(P, dtype=float)


def sample_ball(center: Vector, radius: float, m: int, rng: np.random.Generator) -> Points:
    """``(m, n)`` points uniform in the ball ``|x - center| <= radius``."""
    n = center.shape[0]
    d = rng.normal(size=(m, n))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = radius * rng.random(m) ** (1.0 / n)
    return center + d * r[:, None]


class GEER(WaypointController):
    """The gEER baseline (see the module docstring).

    Attributes
    ----------
    candidates_ : numpy.ndarray or None
        ``(m, n)`` candidates of the last decision.
    scores_ : numpy.ndarray or None
        ``(m,)`` their scores.
    """

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self.candidates_: Points | None = None
        self.scores_: Array | None = None

    def candidate_probability(self, obs: Observation, candidates: Points) -> Array:
        """``(m,)`` ``P(y=1|x)`` of the current estimate at the candidates (their grid cells);
        ``0.5`` everywhere before the estimate exists."""
        if obs.probability is None:
            return np.full(candidates.shape[0], 0.5)
        return np.asarray(obs.probability, dtype=float).ravel()[obs.grid.cell_index(candidates)]

    def next_goal(self, obs: Observation) -> tuple[Vector, float]:
        c = self.config
        p = obs.x[: self.n]
        cand = sample_ball(p, c.geer_radius, c.geer_candidates, self.rng)
        cand = np.clip(cand, self.box[:, 0], self.box[:, 1])
        scores = geer_scores(self.candidate_probability(obs, cand), c.geer_criterion)
        self.candidates_, self.scores_ = cand, scores
        # greedy: the best candidate (ties: the first, which is a uniformly random one)
        return cand[int(np.argmax(scores))], c.geer_timeout


@register_controller("geer", settings=BaselineConfig, key="baselines")
def make_geer(dynamics: ControlAffine, basis: FourierBasis, config: RunConfig) -> GEER:
    """The paper's greedy expected entropy reduction baseline."""
    return GEER(dynamics, basis.bounds, config.settings("baselines"), **actuator_limits(config))
