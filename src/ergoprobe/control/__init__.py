"""Controllers behind one interface: ``reset(rng)`` and ``act(obs) -> u``."""

from ergoprobe.control.base import Controller, Observation
from ergoprobe.control.esac import ESAC, ESACConfig

__all__ = ["ESAC", "Controller", "ESACConfig", "Observation"]
