"""Non-penetration: the probe stops at the surface ``phi = 0`` and never enters an object.

A step that would cross the surface is cut at the crossing (bisection on ``phi`` along the
step), the rest of the step slides along the tangent plane (frictionless contact), and the
inward normal velocity is removed. Workspace walls act the same way on the box faces.
Depends on :mod:`ergoprobe.world.scene`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ergoprobe._types import Vector
from ergoprobe.world.scene import Scene

#: A slid step ends this close outside the surface (``0 <= phi <= SURFACE_BAND``).
SURFACE_BAND = 1e-12
#: A step whose crossing lies within this distance of its start began on the surface.
RESTING_GAP = 1e-9


@dataclass(frozen=True)
class ContactResult:
    """Outcome of one resolved step.

    Attributes
    ----------
    p, v
        ``(n,)`` resolved position and velocity.
    contact
        True when the step was stopped by an object.
    wall
        True when the step was stopped by a workspace wall.
    normal
        ``(n,)`` outward unit surface normal at the impact (``None`` without contact).
    """

    p: Vector
    v: Vector
    contact: bool
    wall: bool
    normal: Vector | None = None


class ContactModel:
    """Resolve probe steps against a scene's objects and walls.

    Parameters
    ----------
    scene
        The world.
    walls
        Clamp the probe to the workspace box (a robot's reachable box). With ``False`` only
        the controller's barrier keeps it inside.
    restitution
        Coefficient of restitution ``e`` of object contacts: the normal velocity ``v_n < 0``
        becomes ``-e v_n``. ``0`` is a plastic contact (the probe rests on the surface while
        pushed), ``1`` an elastic bounce.
    bisection_steps
        Halvings' worth of refinement of the crossing (done ``march_points + 1`` to one per
        vectorised round); 40 shrink a 0.01 step to ~1e-14.
    march_points
        Points at which a step is tested for a crossing before bisection.
    """

    def __init__(
        self,
        scene: Scene,
        *,
        walls: bool,
        restitution: float,
        bisection_steps: int = 40,
        march_points: int = 8,
    ):
        if not 0.0 <= restitution <= 1.0:
            from ergoprobe.errors import ConfigError

            raise ConfigError(f"must be in [0, 1], got {restitution}", key="restitution")
        self.restitution = restitution
        self.scene = scene
        self.walls = walls
        self.bisection_steps = bisection_steps
        self.march_points = march_points
        self._s = np.linspace(0.0, 1.0, march_points + 1)[1:]
        self._s_inner = np.linspace(0.0, 1.0, march_points + 2)[1:-1]
        self._lo = scene.bounds[:, 0]
        self._hi = scene.bounds[:, 1]

    def phi(self, p: Vector) -> float:
        """Boundary function at one point."""
        return float(self.scene.sdf(p[None])[0])

    def normal(self, p: Vector, eps: float = 1e-7) -> Vector:
        """Outward unit normal ``grad phi / |grad phi|`` by central differences."""
        n = p.shape[0]
        pts = np.repeat(p[None], 2 * n, axis=0)
        pts[np.arange(n), np.arange(n)] += eps
        pts[n + np.arange(n), np.arange(n)] -= eps
        d = self.scene.sdf(pts)
        g = (d[:n] - d[n:]) / (2 * eps)
        norm = np.linalg.norm(g)
        return g / norm if norm > 0 else np.zeros(n)

    def resolve(self, p_old: Vector, p_new: Vector, v_new: Vector, phi_old: float | None = None) -> ContactResult:
        """Cut the step ``p_old -> p_new`` at the first surface it crosses.

        Parameters
        ----------
        p_old
            ``(n,)`` position before the step, outside every object (``phi >= 0``).
        p_new, v_new
            ``(n,)`` unconstrained position and velocity after the step.
        phi_old
            ``phi(p_old)`` if the caller has it: a step shorter than half the distance to the
            nearest surface cannot reach it (a signed distance is 1-Lipschitz; the factor 2
            covers the approximate distances of ellipses), so it is not marched.
        """
        p, v = p_new.copy(), v_new.copy()
        wall = False
        if self.walls:
            lo_hit, hi_hit = p < self._lo, p > self._hi
            if np.any(lo_hit | hi_hit):
                wall = True
                p = np.clip(p, self._lo, self._hi)
                v[lo_hit] = np.maximum(v[lo_hit], 0.0)
                v[hi_hit] = np.minimum(v[hi_hit], 0.0)
        # march the segment (a step can cut an object's corner with both ends outside), then
        # bisect on the first sub-interval that crosses phi = 0; keep the outside end
        d = p - p_old
        if phi_old is not None and phi_old > 2.0 * float(np.sqrt(d @ d)):
            return ContactResult(p, v, False, wall)
        s = self._s
        phis = self.scene.sdf(p_old[None] + s[:, None] * d[None])
        inside = np.nonzero(phis < 0.0)[0]
        if inside.size == 0:
            return ContactResult(p, v, False, wall)
        i = int(inside[0])
        lo, hi = (0.0 if i == 0 else float(s[i - 1])), float(s[i])
        # refine the bracket: march it again at march_points points per round, keep the first
        # crossing; each round shrinks it by march_points + 1 (one vectorised sdf call per round)
        shrink = np.log2(self.march_points + 1)
        for _ in range(int(np.ceil(self.bisection_steps / shrink))):
            s_in = lo + (hi - lo) * self._s_inner
            ph = self.scene.sdf(p_old[None] + s_in[:, None] * d[None])
            inside = np.nonzero(ph < 0.0)[0]
            if inside.size:
                j = int(inside[0])
                lo, hi = (lo if j == 0 else float(s_in[j - 1])), float(s_in[j])
            else:
                lo = float(s_in[-1])
        p_c = p_old + lo * d
        n = self.normal(p_c)
        # slide the rest of the step along the tangent plane, then back onto the surface (the
        # probe was pushing into it, so it ends on it, not floating just off a convex face)
        rest = (1.0 - lo) * d
        p_s = p_c + rest - np.dot(rest, n) * n
        for _ in range(4):
            ph = self.phi(p_s)
            if 0.0 <= ph <= SURFACE_BAND:
                break
            # from inside, aim at the middle of the band: a projection onto phi = 0 itself
            # lands on either side by round-off, and a point left inside would be dropped
            # below for the impact point, freezing a probe that slides along the surface
            p_s = p_s - (ph - (0.0 if ph > 0.0 else 0.5 * SURFACE_BAND)) * self.normal(p_s)
        if self.walls:
            p_s = np.clip(p_s, self._lo, self._hi)
        p_out = p_s if self.phi(p_s) >= 0.0 else p_c
        # a bouncing contact ends at the impact point; a step that starts on the surface is a
        # resting contact (the probe pushed against it) and slides, else a probe pushed into
        # a surface would stay at its first impact point however fast it moves along it
        resting = lo * float(np.sqrt(d @ d)) <= RESTING_GAP
        if self.restitution > 0.0 and not resting:
            p_out = p_c
        # remove (or reflect, with restitution) the inward normal velocity
        vn = float(np.dot(v, n))
        if vn < 0.0:
            v = v - (1.0 + self.restitution) * vn * n
        return ContactResult(p_out, v, True, wall, n)
