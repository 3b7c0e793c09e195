"""Worlds: whatever produces readings for the algorithm. :class:`PointProbe` is the
simulated probe; :class:`ReplayWorld` replays a recorded log. A new world is one class that
passes :func:`ergoprobe.testing.check_world`, registered with :func:`register_world`."""

from ergoprobe.registry import WORLDS, register_world
from ergoprobe.worlds.base import NO_READING, Reading, World, check_control
from ergoprobe.worlds.point import PointConfig, PointProbe
from ergoprobe.worlds.replay import ReplayWorld

__all__ = [
    "NO_READING",
    "WORLDS",
    "PointConfig",
    "PointProbe",
    "Reading",
    "ReplayWorld",
    "World",
    "check_control",
    "register_world",
]
