"""Settings of the simulated Baxter arm (sub-table ``arm``): where the scene lies on the
table, the probe, the physics rate, the sensing noise of a Baxter-class arm and the contact
detector. Plain data; nothing here imports MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ergoprobe.errors import ConfigError
from ergoprobe.validate import check_instance, rule

#: ``metadata`` of a field that must be positive, and of one that must be at least 0.
_POS, _NONNEG = rule(gt=0), rule(ge=0)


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

    workspace: float = field(default=0.4, metadata=_POS)
    center: tuple[float, float] = (0.52, 0.0)
    table_z: float = -0.15
    tip_height: float = field(default=0.05, metadata=_POS)
    prism_height: float = field(default=0.1, metadata=_POS)
    probe_length: float = field(default=0.15, metadata=_POS)
    tip_radius: float = field(default=0.005, metadata=_POS)
    physics_dt: float = field(default=0.001, metadata=rule(gt=0, le=0.005))
    control_rate: float = field(default=500.0, metadata=_POS)
    model_rate: float = field(default=100.0, metadata=_POS)
    joint_noise: float = field(default=2e-4, metadata=_NONNEG)
    velocity_noise: float = field(default=2e-3, metadata=_NONNEG)
    torque_noise: float = field(default=0.2, metadata=_NONNEG)
    encoder_bias: float = field(default=2e-3, metadata=_NONNEG)
    observer_gain: float = field(default=60.0, metadata=_POS)
    force_on: float = field(default=2.0, metadata=_POS)
    force_off: float = field(default=1.0, metadata=_POS)
    force_limit: float = field(default=8.0, metadata=_POS)
    backoff_time: float = field(default=0.06, metadata=_NONNEG)
    backoff_speed: float = field(default=0.04, metadata=_NONNEG)
    baseline_tau: float = field(default=5.0, metadata=_POS)
    noise: bool = True

    def __post_init__(self) -> None:
        check_instance(self, "arm.")  # types, finite numbers, the ranges declared on the fields
        object.__setattr__(self, "center", (float(self.center[0]), float(self.center[1])))
        if self.force_off >= self.force_on:
            raise ConfigError(
                f"must be below arm.force_on = {self.force_on}, got {self.force_off}", key="arm.force_off"
            )
        if self.tip_height + self.tip_radius >= self.prism_height:
            raise ConfigError("the tip must pass below the prisms' tops", key="arm.tip_height")
        _divides(1.0 / self.physics_dt, self.control_rate, "arm.control_rate", "1 / arm.physics_dt")
        _divides(self.control_rate, self.model_rate, "arm.model_rate", "arm.control_rate")

    @property
    def tip_z(self) -> float:
        """Height of the tip's centre in the base frame."""
        return self.table_z + self.tip_height


def _divides(whole: float, rate: float, key: str, name: str) -> None:
    """``rate`` (Hz) must divide ``whole`` (Hz, named ``name``) a whole number of times."""
    per = whole / rate
    if per < 1 - 1e-9 or abs(per - round(per)) > 1e-6:
        raise ConfigError(f"must divide {name} = {whole:g} Hz, got {rate:g}", key=key)
