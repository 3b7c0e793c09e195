"""Controllers behind one interface: ``reset(rng)`` and ``act(obs) -> u``."""

from ergoprobe.control.base import Controller, Observation
from ergoprobe.control.coverage import Lawnmower, RandomWaypoints
from ergoprobe.control.esac import ESAC, ESACConfig
from ergoprobe.control.geer import GEER
from ergoprobe.control.smc import SMC
from ergoprobe.control.tracking import BaselineConfig

__all__ = [
    "ESAC",
    "GEER",
    "SMC",
    "BaselineConfig",
    "Controller",
    "ESACConfig",
    "Lawnmower",
    "Observation",
    "RandomWaypoints",
]
