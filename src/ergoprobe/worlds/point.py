"""The simulated point probe as a :class:`~ergoprobe.worlds.base.World`: a double
integrator in a scene, stopped at every surface (non-penetration), with a binary contact
sensor, sensor faults and odometry noise, all seeded by ``reset(seed)``.

The readings carry the measured position (true position plus odometry noise), the label,
whether the last step was stopped by an object and, when ``point.normals`` is on, the
surface normal there (what a wrist force sensor gives). The truth goes to ``info``.
Depends on :mod:`ergoprobe.world` and :mod:`ergoprobe.dynamics`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ergoprobe._types import Vector
from ergoprobe.dynamics import DoubleIntegrator
from ergoprobe.errors import ConfigError
from ergoprobe.registry import register_world
from ergoprobe.world.contact import ContactModel
from ergoprobe.world.scene import Scene
from ergoprobe.world.sensing import Delay, PoseError, flip_rates
from ergoprobe.world.sensor import ContactSensor
from ergoprobe.worlds.base import NO_READING, Reading, check_control

if TYPE_CHECKING:
    from ergoprobe.config import RunConfig


@dataclass(frozen=True)
class PointConfig:
    """Settings of the simulated point probe (sub-table ``point``).

    The sensing and contact settings every simulated world shares stay top-level keys of
    the run configuration: ``noise``, ``p_drop``, ``position_noise``, ``walls``, ``restitution``,
    and the ``sensing`` table.

    Attributes
    ----------
    normals
        Report the outward surface normal with a blocked contact, as a probe with a force
        sensor could. ``False`` gives readings without normals, as from a probe that only
        knows that it was stopped; the algorithm then places its blocked-motion sample
        against the contact impulse (planned minus measured velocity, which for a
        frictionless contact is the normal itself), else along the attempted motion.
    """

    normals: bool = True

    def __post_init__(self) -> None:
        from ergoprobe.validate import check_instance

        check_instance(self, "point.")  # types, finite numbers of bounded size
        if not isinstance(self.normals, bool):
            raise ConfigError(f"must be true or false, got {self.normals!r}", key="point.normals")


class PointProbe:
    """A point probe (double integrator) in a scene.

    Parameters
    ----------
    scene
        The objects, the workspace and the start.
    config
        The run configuration: ``dt``, ``noise``, ``p_drop``, ``position_noise``, ``sensing``,
        ``walls``, ``restitution`` and ``point``; defaults if ``None``.
    """

    def __init__(self, scene: Scene, config: RunConfig | None = None):
        if config is None:
            from ergoprobe.config import RunConfig

            config = RunConfig()
        self.scene = scene
        self.config = config
        self.dynamics = DoubleIntegrator(scene.dim)
        self.bounds = scene.bounds
        self.dim = scene.dim
        self.n_u = self.dynamics.n_u
        self.dt = config.dt
        self.sensor = ContactSensor(*flip_rates(config.noise, config.sensing), config.p_drop)
        self.contact = ContactModel(scene, walls=config.walls, restitution=config.restitution)
        self.normals = config.settings("point").normals
        self._rng: np.random.Generator | None = None

    def reset(self, seed: int | None = None) -> Reading:
        """Put the probe at rest at the scene's start; seed sensor faults and odometry noise."""
        self._rng = np.random.default_rng(seed)
        cfg = self.config
        # offset and drift draw from their own stream: switching them on leaves the rest alone
        bias_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1])
        self._pose = PoseError(cfg.sensing, cfg.position_noise, self.dim, self.dt, self._rng, bias_rng)
        self._late = Delay(cfg.sensing.latency, (NO_READING, False, None))
        self._k = 0
        self._x = np.concatenate([self.scene.start, np.zeros(self.dynamics.n_x - self.dim)])
        self._blocked = False
        self._normal: Vector | None = None
        return self._measure()

    def step(self, u: Vector) -> Reading:
        """Move for one period under ``u`` (stopped at surfaces and walls), then measure."""
        if self._rng is None:
            raise RuntimeError("PointProbe.step before reset(seed)")
        u = check_control(u, self.n_u)
        n, x = self.dim, self._x
        x_new = self.dynamics.step(x, u, self.dt)
        res = self.contact.resolve(x[:n], x_new[:n], x_new[n:], phi_old=self._phi)
        self._x = np.concatenate([res.p, res.v])
        self._blocked = res.contact
        self._normal = res.normal if res.contact else None
        self._k += 1
        return self._measure()

    def _measure(self) -> Reading:
        """The reading at the current state: the sensor sees the truth, the robot a position
        with its sensing errors and the contact signal ``sensing.latency`` ticks late."""
        rng, n, x = self._rng, self.dim, self._x
        p_true = x[:n]
        self._phi = float(self.scene.sdf(p_true[None])[0])
        p_seen = p_true + self._pose.sample()  # odometry error: offset + drift + jitter
        y = self.sensor.measure(self._phi, rng)  # eq. 1 with faults
        touching = self._blocked or self._phi <= self.sensor.tolerance
        normal = self._normal[None].copy() if self.normals and self._normal is not None else None
        y, blocked, normal = self._late.push((NO_READING if y is None else y, self._blocked, normal))
        return Reading(
            t=self._k * self.dt,
            x=np.concatenate([p_seen, x[n:]]),
            points=np.array(p_seen, dtype=float).reshape(1, n),
            labels=np.array([y], dtype=np.int8),
            blocked=np.array([blocked]),
            normal=normal,
            info={
                "x": x.copy(),
                "contact": bool(touching),
                "object": int(self.scene.object_index(p_true[None])[0]) if touching else -1,
            },
        )


@register_world("point", settings=PointConfig)
def make_point_probe(scene: Scene, config: RunConfig) -> PointProbe:
    """The simulated point probe in ``scene``."""
    return PointProbe(scene, config)
