"""Settings of the simulated Baxter arm (sub-table ``arm``): where the scene lies on the
table, the probe, the physics rate, the sensing noise of a Baxter-class arm and the contact
detector. Plain data; nothing here imports MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ergoprobe.errors import ConfigError

_POSITIVE = (
    "workspace",
    "prism_height",
    "probe_length",
    "tip_radius",
    "tip_height",
    "physics_dt",
    "control_rate",
    "model_rate",
    "observer_gain",
    "force_on",
    "force_off",
    "force_limit",
    "baseline_tau",
)
_NONNEGATIVE = ("joint_noise", "velocity_noise", "torque_noise", "encoder_bias", "backoff_time", "backoff_speed")


@dataclass(frozen=True)
class ArmConfig:
    """The arm world's settings; lengths in metres, angles in radians, forces in newtons.

    Attributes
    ----------
    workspace
        Side of the table square that the scene's longest side maps to. With the probe held
        vertical, Baxter reaches a band between about 0.25 m and 0.75 m from its shoulder
        axis; a 0.4 m square centred at ``center`` keeps the task Jacobian's smallest
        singular value above 0.1 (docs/arm.md).
    center
        ``(x, y)`` of the square's centre in the arm's base frame (x forward, z up).
    table_z
        Height of the table top in the base frame (the shoulder joint S0 is at 0).
    tip_height
        Height of the probe tip's centre above the table, held by the controller.
    prism_height
        Height of the prisms that a 2D scene's objects become.
    probe_length, tip_radius
        The rigid rod from the flange and the sphere at its end.
    physics_dt
        MuJoCo's time step (1 kHz).
    control_rate
        Rate of the torque controller and the momentum observer, Hz (torques are held
        between updates): a whole number of physics steps, and of updates per control
        period ``dt``. At 200 Hz (half the cost) free motion raises false contacts and the
        contact normal loses accuracy (docs/arm.md).
    model_rate
        Rate at which the controller re-evaluates the robot's model (mass matrix, bias
        torques, Jacobian, task-space inertia) at the measured joints, Hz; in between the
        servo uses it linearised (the usual split between a model loop and a servo loop).
        It must divide ``control_rate``; ``model_rate = control_rate`` re-evaluates it every
        update (docs/arm.md compares the two).
    joint_noise, velocity_noise
        Standard deviation of the measured joint angles and velocities (white).
    torque_noise
        Standard deviation of the measured joint torques (series-elastic sensing).
    encoder_bias
        Bound of the fixed per-joint encoder offset drawn once per run (odometry error):
        uniform in ``[-encoder_bias, encoder_bias]``.
    observer_gain
        Gain ``K_O`` (1/s) of the generalized-momentum observer; its residual follows the
        external torque with time constant ``1 / K_O``.
    force_on, force_off
        Hysteresis thresholds on the estimated horizontal contact force.
    force_limit
        Most force the controller pushes with into a detected contact.
    backoff_time, backoff_speed
        After a detection the probe retreats along the estimated normal at this speed for
        this long (so it does not drag along the object).
    baseline_tau
        Time constant of the slowly tracked force baseline (model error from encoder
        bias), frozen during contact; detection looks at rapid changes above it.
    noise
        ``False`` turns every sensing error off (an ideal arm).
    """

    workspace: float = 0.4
    center: tuple[float, float] = (0.52, 0.0)
    table_z: float = -0.15
    tip_height: float = 0.05
    prism_height: float = 0.1
    probe_length: float = 0.15
    tip_radius: float = 0.005
    physics_dt: float = 0.001
    control_rate: float = 500.0
    model_rate: float = 100.0
    joint_noise: float = 2e-4
    velocity_noise: float = 2e-3
    torque_noise: float = 0.2
    encoder_bias: float = 2e-3
    observer_gain: float = 60.0
    force_on: float = 2.0
    force_off: float = 1.0
    force_limit: float = 8.0
    backoff_time: float = 0.06
    backoff_speed: float = 0.04
    baseline_tau: float = 5.0
    noise: bool = True

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in _POSITIVE + _NONNEGATIVE + ("table_z",):
                if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
                    raise ConfigError(f"must be a finite number, got {v!r}", key=f"arm.{f.name}")
        for name in _POSITIVE:
            if getattr(self, name) <= 0:
                raise ConfigError(f"must be positive, got {getattr(self, name)!r}", key=f"arm.{name}")
        for name in _NONNEGATIVE:
            if getattr(self, name) < 0:
                raise ConfigError(f"must be >= 0, got {getattr(self, name)!r}", key=f"arm.{name}")
        c = self.center
        if not (isinstance(c, tuple | list) and len(c) == 2 and all(_finite(x) for x in c)):
            raise ConfigError(f"must be two numbers [x, y], got {c!r}", key="arm.center")
        object.__setattr__(self, "center", (float(c[0]), float(c[1])))
        if not isinstance(self.noise, bool):
            raise ConfigError(f"must be true or false, got {self.noise!r}", key="arm.noise")
        if self.force_off >= self.force_on:
            raise ConfigError(
                f"must be below arm.force_on = {self.force_on}, got {self.force_off}", key="arm.force_off"
            )
        if self.tip_height + self.tip_radius >= self.prism_height:
            raise ConfigError("the tip must pass below the prisms' tops", key="arm.tip_height")
        if self.physics_dt > 0.005:
            raise ConfigError(f"must be at most 0.005 s, got {self.physics_dt}", key="arm.physics_dt")
        per = 1.0 / (self.control_rate * self.physics_dt)
        if per < 1 - 1e-9 or abs(per - round(per)) > 1e-6:
            raise ConfigError(
                f"must divide 1 / arm.physics_dt = {1 / self.physics_dt:g} Hz, got {self.control_rate}",
                key="arm.control_rate",
            )
        per = self.control_rate / self.model_rate
        if per < 1 - 1e-9 or abs(per - round(per)) > 1e-6:
            raise ConfigError(
                f"must divide arm.control_rate = {self.control_rate:g} Hz, got {self.model_rate}",
                key="arm.model_rate",
            )

    @property
    def tip_z(self) -> float:
        """Height of the tip's centre in the base frame."""
        return self.table_z + self.tip_height


def _finite(x: object) -> bool:
    return not isinstance(x, bool) and isinstance(x, int | float) and bool(np.isfinite(x))
