"""Worlds: whatever produces readings for the algorithm. :class:`PointProbe` is the
simulated probe; :class:`Arm` is Baxter's arm in MuJoCo (extra ``arm``);
:class:`ReplayWorld` replays a recorded log. A new world is one class that
passes :func:`ergoprobe.testing.check_world`, registered with :func:`register_world`."""

from ergoprobe.registry import WORLDS, register_world
from ergoprobe.worlds.arm import ArmConfig
from ergoprobe.worlds.base import NO_READING, Reading, World, check_control
from ergoprobe.worlds.point import PointConfig, PointProbe
from ergoprobe.worlds.replay import ReplayWorld
from ergoprobe.worlds.team import ArrayConfig, TeamConfig, TeamDynamics, TeamWorld

__all__ = [
    "NO_READING",
    "WORLDS",
    "Arm",
    "ArmConfig",
    "ArrayConfig",
    "PointConfig",
    "PointProbe",
    "Reading",
    "ReplayWorld",
    "TeamConfig",
    "TeamDynamics",
    "TeamWorld",
    "World",
    "check_control",
    "register_world",
]


def __getattr__(name: str) -> object:
    if name == "Arm":  # imported lazily: it needs MuJoCo only when built
        from ergoprobe.worlds.arm.world import Arm

        return Arm
    raise AttributeError(name)
