"""The baseline controllers registered by name: ``geer``, ``smc``, ``lawnmower``, ``random``.

Each is built with the actuator limits of eSAC (``esac.u_max``, ``esac.saturation``), so a
comparison holds the control authority fixed, and with the shared ``baselines`` settings
(:class:`~ergoprobe.control.tracking.BaselineConfig`). Depends on the controller modules.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ergoprobe.basis import FourierBasis
from ergoprobe.control.base import Controller
from ergoprobe.control.coverage import Lawnmower, RandomWaypoints
from ergoprobe.control.geer import GEER
from ergoprobe.control.smc import SMC
from ergoprobe.control.tracking import BaselineConfig
from ergoprobe.dynamics import ControlAffine
from ergoprobe.registry import register_controller

if TYPE_CHECKING:
    from ergoprobe.config import RunConfig


def _limits(config: RunConfig) -> dict:
    e = config.settings("esac")
    return {"u_max": e.u_max, "saturation": e.saturation, "dt": config.dt}


@register_controller("geer", settings=BaselineConfig, key="baselines")
def make_geer(dynamics: ControlAffine, basis: FourierBasis, config: RunConfig) -> Controller:
    """The paper's greedy expected entropy reduction baseline."""
    return GEER(dynamics, basis.bounds, config.settings("baselines"), **_limits(config))


@register_controller("smc", settings=BaselineConfig, key="baselines")
def make_smc(dynamics: ControlAffine, basis: FourierBasis, config: RunConfig) -> Controller:
    """Spectral multiscale coverage on the same basis and target."""
    return SMC(dynamics, basis, config.settings("baselines"), **_limits(config))


@register_controller("lawnmower", settings=BaselineConfig, key="baselines")
def make_lawnmower(dynamics: ControlAffine, basis: FourierBasis, config: RunConfig) -> Controller:
    """A boustrophedon sweep of the workspace."""
    return Lawnmower(dynamics, basis.bounds, config.settings("baselines"), **_limits(config))


@register_controller("random", settings=BaselineConfig, key="baselines")
def make_random(dynamics: ControlAffine, basis: FourierBasis, config: RunConfig) -> Controller:
    """Uniformly random waypoints."""
    return RandomWaypoints(dynamics, basis.bounds, config.settings("baselines"), **_limits(config))
