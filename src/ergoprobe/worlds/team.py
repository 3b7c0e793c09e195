"""Several sensing bodies sharing one estimate: a team of probes and tactile arrays as one
:class:`~ergoprobe.worlds.base.World`.

Each body is a double integrator carrying ``M`` binary taxels at fixed offsets (one at
offset 0: the point probe); the team's state stacks the bodies' ``[p_b, v_b]``, its control
their accelerations. Every taxel is stopped at surfaces by the point probe's
:class:`~ergoprobe.world.contact.ContactModel` (a body stops where any taxel does), bodies
of radius ``probes.radius`` never overlap, and each taxel gives a reading every tick. A team
of one body with one taxel is the point probe, number for number. Depends on
:mod:`ergoprobe.world` and :mod:`ergoprobe.dynamics`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ergoprobe._types import Array, Points, Vector
from ergoprobe.dynamics import DoubleIntegrator, LinearDynamics
from ergoprobe.errors import ConfigError
from ergoprobe.registry import register_world
from ergoprobe.world.contact import ContactModel
from ergoprobe.world.scene import Scene
from ergoprobe.world.sensing import Delay, PoseError, flip_rates
from ergoprobe.world.sensor import ContactSensor
from ergoprobe.worlds.base import NO_READING, Reading, check_control

if TYPE_CHECKING:
    from ergoprobe.config import RunConfig


def _ring(m: int, radius: float) -> tuple[tuple[float, ...], ...]:
    a = 2.0 * np.pi * np.arange(m) / m
    return tuple((float(radius * np.cos(t)), float(radius * np.sin(t))) for t in a)


#: Built-in taxel layouts by dimension and name, offsets from the body's centre.
#: ``line5`` lies along y (across a motion along x), 0.02 apart.
ARRAYS: dict[int, dict[str, tuple[tuple[float, ...], ...]]] = {
    2: {
        "line5": tuple((0.0, 0.02 * i) for i in range(-2, 3)),
        "ring8": _ring(8, 0.03),
    },
    3: {
        "ring8": tuple((*xy, 0.0) for xy in _ring(8, 0.03)),
        "cross7": ((0.0, 0.0, 0.0), *(tuple(s * 0.03 * (i == j) for j in range(3)) for i in range(3) for s in (1, -1))),
    },
}


#: ``spread = "uniform"``: draws over the free workspace at least this fraction of the
#: workspace's smallest side apart.
SPREAD_GAP = 0.15
#: ``spread = "near"``: draws within this fraction of the smallest side of the first body's
#: start (per axis), the separation distance apart. Spread-out probes circle the middle of
#: the workspace for seconds before touching an object there (docs/team.md).
NEAR_BOX = 0.15


@dataclass(frozen=True)
class TeamConfig:
    """The team (sub-table ``probes``).

    Attributes
    ----------
    count
        Number of bodies ``N``.
    starts
        ``N`` start positions, or ``None``: the first body at the scene's start, the others
        drawn from the seed (its own stream) as ``spread`` says.
    spread
        ``"near"``: free draws near the first body (:data:`NEAR_BOX`), the separation
        distance apart; ``"uniform"``: free draws over the workspace, :data:`SPREAD_GAP` apart.
    radius
        Radius of each body (workspace units) against the other bodies: their centres stay
        ``2 (radius + max |o_m|)`` apart. Against objects every taxel is a point, as the
        point probe's tip (the readings are where the surface stopped it).
    share_every
        ``0``: centralized eSAC (each body predicts the others along their plans); ``s > 0``:
        decentralized, each body knows the others' statistics ``c_k`` only as shared every
        ``s`` seconds (:class:`~ergoprobe.control.team.TeamESAC`).
    separation_weight, separation_margin
        Cost ``w relu(D + margin - |p_i - p_l|)^2`` per pair in the controller (``D``: the
        non-penetration distance).
    """

    count: int = 1
    starts: tuple[tuple[float, ...], ...] | None = None
    spread: str = "near"
    radius: float = 0.01
    separation_weight: float = 500.0
    separation_margin: float = 0.05
    share_every: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.count, bool) or not isinstance(self.count, int) or not 1 <= self.count <= 64:
            raise ConfigError(f"must be an integer in [1, 64], got {self.count!r}", key="probes.count")
        if self.spread not in ("near", "uniform"):
            raise ConfigError(f"unknown spread {self.spread!r}; allowed: near, uniform", key="probes.spread")
        for name in ("radius", "separation_weight", "separation_margin", "share_every"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not v >= 0:
                raise ConfigError(f"must be a number >= 0, got {v!r}", key=f"probes.{name}")
        if self.starts is not None:
            try:
                s = np.asarray(self.starts, dtype=float)
            except (TypeError, ValueError):
                raise ConfigError(f"must be a list of positions, got {self.starts!r}", key="probes.starts") from None
            if s.ndim != 2 or s.shape[0] != self.count or s.shape[1] not in (2, 3) or not np.isfinite(s).all():
                msg = f"must be {self.count} finite positions (probes.count), got {self.starts!r}"
                raise ConfigError(msg, key="probes.starts")
            object.__setattr__(self, "starts", tuple(tuple(map(float, r)) for r in s))


@dataclass(frozen=True)
class ArrayConfig:
    """The taxels of every body (sub-table ``array``).

    Attributes
    ----------
    offsets
        ``M`` offsets from the body's centre, or a built-in name (:data:`ARRAYS`); ``None``:
        one taxel at the centre (a point probe).
    """

    offsets: str | tuple[tuple[float, ...], ...] | None = None

    def __post_init__(self) -> None:
        o = self.offsets
        if o is None or isinstance(o, str):
            if isinstance(o, str) and not any(o in names for names in ARRAYS.values()):
                known = sorted({k for names in ARRAYS.values() for k in names})
                raise ConfigError(f"unknown array {o!r}; built-ins: {', '.join(known)}", key="array.offsets")
            return
        try:
            a = np.asarray(o, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f"must be a list of offsets or a built-in name, got {o!r}", key="array.offsets") from None
        if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] not in (2, 3) or not np.isfinite(a).all():
            raise ConfigError(f"must be M >= 1 finite offsets of 2 or 3 numbers, got {o!r}", key="array.offsets")
        object.__setattr__(self, "offsets", tuple(tuple(map(float, r)) for r in a))

    def resolve(self, dim: int) -> Points:
        """``(M, dim)`` offsets in a ``dim``-dimensional workspace."""
        o = self.offsets
        if o is None:
            return np.zeros((1, dim))
        if isinstance(o, str):
            if o not in ARRAYS[dim]:
                msg = f"no {dim}D array {o!r}; {dim}D built-ins: {', '.join(ARRAYS[dim])}"
                raise ConfigError(msg, key="array.offsets")
            return np.array(ARRAYS[dim][o], dtype=float)
        a = np.array(o, dtype=float)
        if a.shape[1] != dim:
            msg = f"offsets must have {dim} numbers in a {dim}D scene, got {a.shape[1]}"
            raise ConfigError(msg, key="array.offsets")
        return a


def array_from_arg(text: str) -> ArrayConfig:
    """``--array NAME|FILE``: a built-in name, or a ``.yaml``/``.json``/``.toml`` file holding
    ``offsets: [[x, y], ...]`` (or just the list)."""
    p = Path(text)
    if p.suffix.lower() not in (".yaml", ".yml", ".json", ".toml"):
        return ArrayConfig(text)
    try:
        raw = p.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read the file ({exc.strerror})", source=text) from None
    if p.suffix.lower() == ".toml":
        import tomllib

        data: Any = tomllib.loads(raw)
    else:
        import yaml  # JSON is YAML

        data = yaml.safe_load(raw)
    offsets = data.get("offsets") if isinstance(data, dict) else data
    try:
        return ArrayConfig(offsets)
    except ConfigError as exc:
        raise ConfigError(exc.message, source=text, key="offsets") from None


class TeamDynamics(LinearDynamics):
    """``B`` double integrators side by side: ``x = [p_1, v_1, ..., p_B, v_B]``,
    ``u = [a_1, ..., a_B]``, each body carrying the taxel ``offsets`` ``(M, n)``.

    Attributes
    ----------
    body : DoubleIntegrator
        The model of one body.
    bodies : int
        ``B``.
    offsets : numpy.ndarray
        ``(M, n)``.
    body_of : numpy.ndarray
        ``(B M,)`` the body of each sensing point (readings list them body by body).
    spacing : float
        Least distance between two bodies' centres, ``2 (radius + max |o_m|)``.
    """

    def __init__(self, n: int, bodies: int, offsets: Points, radius: float = 0.0):
        self.body = DoubleIntegrator(n)
        F = np.kron(np.eye(bodies), self.body.F)
        G = np.kron(np.eye(bodies), self.body.G)
        super().__init__(F, G, n_pos=n)
        self.n, self.bodies = n, int(bodies)
        self.offsets = np.array(offsets, dtype=float).reshape(-1, n)
        self.body_of = np.repeat(np.arange(self.bodies), self.offsets.shape[0])
        self.spacing = 2.0 * (float(radius) + float(np.linalg.norm(self.offsets, axis=1).max()))

    def __repr__(self) -> str:
        return f"TeamDynamics({self.n}, bodies={self.bodies}, taxels={self.offsets.shape[0]})"

    def step(self, x: Vector, u: Vector, dt: float) -> Vector:
        # each body exactly as DoubleIntegrator.step
        n = self.n
        xb, ub = x.reshape(self.bodies, 2 * n), u.reshape(self.bodies, n)
        out = np.empty_like(xb, dtype=float)
        out[:, :n] = xb[:, :n] + xb[:, n:] * dt + 0.5 * ub * dt * dt
        out[:, n:] = xb[:, n:] + ub * dt
        return out.reshape(-1)

    def positions(self, x: Vector) -> Points:
        """``(B, n)`` body positions of the state ``x``."""
        return x.reshape(self.bodies, 2 * self.n)[:, : self.n]

    def sensing_points(self, x: Vector) -> Points:
        """``(B M, n)`` every taxel's position at the state ``x``, body by body."""
        p = self.positions(x)
        return (p[:, None, :] + self.offsets[None]).reshape(-1, self.n)


class TeamWorld:
    """``probes.count`` bodies with ``array.offsets`` taxels each, in a scene.

    Parameters
    ----------
    scene
        The objects, the workspace and the first body's start.
    config
        The run configuration (``probes``, ``array``, and what :class:`PointProbe` reads).
    """

    def __init__(self, scene: Scene, config: RunConfig):
        if config.controller != "esac":
            raise ConfigError(f"a team or an array is driven by esac only, got {config.controller!r}", key="controller")
        if config.esac.mode != "paper":
            raise ConfigError(f"a team or an array needs esac.mode paper, got {config.esac.mode!r}", key="esac.mode")
        self.scene, self.config = scene, config
        self.team: TeamConfig = config.settings("probes")
        n = self.dim = scene.dim
        self.offsets = config.settings("array").resolve(n)
        self.dynamics = TeamDynamics(n, self.team.count, self.offsets, self.team.radius)
        self.bounds, self.dt = scene.bounds, config.dt
        self.n_u = self.dynamics.n_u
        self.spacing = self.dynamics.spacing  # least distance between two bodies' centres
        self.sensor = ContactSensor(*flip_rates(config.noise, config.sensing), config.p_drop)
        self.contact = ContactModel(scene, walls=config.walls, restitution=config.restitution)
        self.normals = config.settings("point").normals
        self._rng: np.random.Generator | None = None

    # -- starting ----------------------------------------------------------------------------
    def _free(self, P: Points, clearance: float) -> np.ndarray:
        """``(m,)`` whether bodies at ``P`` ``(m, n)`` have every taxel ``clearance`` off objects."""
        pts = (P[:, None, :] + self.offsets[None]).reshape(-1, self.dim)
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        ok = (self.scene.sdf(pts) > clearance) & np.all((pts >= lo) & (pts <= hi), axis=1)
        return ok.reshape(len(P), -1).all(axis=1)

    def starts(self, seed: int | None) -> Points:
        """``(B, n)`` start positions: ``probes.starts``, or the scene's start then free
        draws from the seed's own stream (``probes.spread``)."""
        B = self.team.count
        if self.team.starts is not None:
            S = np.array(self.team.starts, dtype=float)
            if S.shape[1] != self.dim:
                raise ConfigError(f"positions must have {self.dim} numbers in this scene", key="probes.starts")
        else:
            rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2])
            margin = self.config.settings("esac").barrier_margin
            lo, hi = self.bounds[:, 0] + margin, self.bounds[:, 1] - margin
            S = np.array(self.scene.start, dtype=float)[None]
            side = float(np.min(self.bounds[:, 1] - self.bounds[:, 0]))
            if self.team.spread == "near":  # around the first body, as deployed from one base
                half = NEAR_BOX * side
                lo, hi = np.maximum(lo, S[0] - half), np.minimum(hi, S[0] + half)
                gap = self.spacing + self.team.separation_margin
            else:
                gap = max(self.spacing, SPREAD_GAP * side)
            cand = rng.uniform(lo, hi, (2048, self.dim))
            cand = cand[self._free(cand, max(0.5 * self.spacing, margin))]
            for p in cand:  # uniform draws, each at least `gap` from those taken
                if len(S) == B:
                    break
                if np.min(np.linalg.norm(S - p, axis=1)) >= gap:
                    S = np.vstack([S, p])
        if len(S) < B or not self._free(S, 0.0).all() or (B > 1 and self._min_gap(S) < self.spacing):
            msg = f"{B} bodies do not fit apart ({self.spacing:g}) and outside every object; give other starts"
            raise ConfigError(msg, key="probes.starts")
        return S

    @staticmethod
    def _min_gap(P: Points) -> float:
        d = np.linalg.norm(P[:, None] - P[None], axis=2)
        return float(d[np.triu_indices(len(P), 1)].min())

    def reset(self, seed: int | None = None) -> Reading:
        """Every body at rest at its start; seed sensor faults and odometry noise (the first
        body's streams are the point probe's)."""
        self._rng = np.random.default_rng(seed)
        cfg, n, B = self.config, self.dim, self.team.count
        bias_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1])
        self._pose = [PoseError(cfg.sensing, cfg.position_noise, n, self.dt, self._rng, bias_rng) for _ in range(B)]
        k = B * len(self.offsets)
        self._late = Delay(cfg.sensing.latency, (np.full(k, NO_READING), np.zeros(k, bool), None))
        self._k = 0
        self._x = np.concatenate([np.concatenate([s, np.zeros(n)]) for s in self.starts(seed)])
        self._blocked = np.zeros(k, dtype=bool)
        self._normal = np.zeros((k, n))
        self._first: list[dict[int, float]] = [{} for _ in range(B)]
        self._touch_ticks = np.zeros(B, dtype=int)
        self._path = np.zeros(B)
        return self._measure()

    # -- moving ------------------------------------------------------------------------------
    def step(self, u: Vector) -> Reading:
        """Move every body for one period under ``u`` ``(B n,)`` (stopped at surfaces, walls
        and each other), then measure."""
        if self._rng is None:
            raise RuntimeError("TeamWorld.step before reset(seed)")
        u = check_control(u, self.n_u)
        n, B, M = self.dim, self.team.count, len(self.offsets)
        x_new = self.dynamics.step(self._x, u, self.dt).reshape(B, 2 * n)
        x_old = self._x.reshape(B, 2 * n)
        out = x_old.copy()
        for b in range(B):
            p, v, blocked, normal = self._resolve(x_old[b, :n], x_new[b, :n], x_new[b, n:], b)
            if B > 1:
                p, v = self._apart(b, x_old[b, :n], p, v, out[:, :n])
            self._path[b] += float(np.linalg.norm(p - x_old[b, :n]))
            out[b, :n], out[b, n:] = p, v
            self._blocked[b * M : (b + 1) * M], self._normal[b * M : (b + 1) * M] = blocked, normal
        self._x = out.reshape(-1)
        self._k += 1
        return self._measure()

    def _resolve(self, p_old: Vector, p_new: Vector, v_new: Vector, b: int) -> tuple[Vector, Vector, Array, Points]:
        """One body's step against the scene: each taxel in turn cuts it (the point probe's
        contact model); a body whose taxels cannot all be kept outside stays put."""
        M = len(self.offsets)
        blocked, normal = np.zeros(M, dtype=bool), np.zeros((M, self.dim))
        p, v = p_new, v_new
        for m, o in enumerate(self.offsets):
            res = self.contact.resolve(p_old + o, p + o, v, phi_old=float(self._phi[b * M + m]))
            p, v = res.p - o, res.v
            if res.contact:
                blocked[m], normal[m] = True, res.normal
        if M > 1 and blocked.any() and (self.scene.sdf(p[None] + self.offsets) < 0.0).any():
            p, v = p_old.copy(), np.zeros(self.dim)  # a later taxel's cut moved an earlier one in
        return p, v, blocked, normal

    def _apart(self, b: int, p_old: Vector, p: Vector, v: Vector, others: Points) -> tuple[Vector, Vector]:
        """Body ``b``'s move ``p_old -> p`` cut where it would come within ``spacing`` of
        another body (at its current position); the velocity towards it removed."""
        D, d = self.spacing, p - p_old
        s_cut, hit = 1.0, -1
        for j in range(len(others)):
            if j == b:
                continue
            w = p_old - others[j]
            a, bb, c = float(d @ d), 2.0 * float(w @ d), float(w @ w) - D * D
            if a == 0.0 or bb >= 0.0 or bb * bb - 4 * a * c < 0.0:
                continue
            s = (-bb - np.sqrt(bb * bb - 4 * a * c)) / (2 * a)
            if s < s_cut:
                s_cut, hit = max(0.0, float(s) * (1.0 - 1e-9)), j
        if hit < 0:
            return p, v
        p = p_old + s_cut * d
        if not self._free(p[None], 0.0)[0]:
            p = p_old.copy()
        e = p - others[hit]
        e = e / max(float(np.linalg.norm(e)), 1e-12)
        vn = float(v @ e)
        return p, (v - vn * e if vn < 0.0 else v)

    # -- measuring ---------------------------------------------------------------------------
    def _measure(self) -> Reading:
        """Every taxel's reading (as the point probe's: the sensor sees the truth, the robot a
        position with its sensing errors and the contact signal ``sensing.latency`` late)."""
        rng, n, B, M = self._rng, self.dim, self.team.count, len(self.offsets)
        xb = self._x.reshape(B, 2 * n)
        true_pts = (xb[:, None, :n] + self.offsets[None]).reshape(-1, n)
        self._phi = self.scene.sdf(true_pts)
        seen, y = np.empty((B, n)), np.empty(B * M, dtype=np.int8)
        for b in range(B):
            seen[b] = xb[b, :n] + self._pose[b].sample()  # odometry error: offset + drift + jitter
            for m in range(M):
                r = self.sensor.measure(float(self._phi[b * M + m]), rng)  # eq. 1 with faults
                y[b * M + m] = NO_READING if r is None else r
        touching = self._blocked | (self._phi <= self.sensor.tolerance)
        normal = self._normal.copy() if self.normals and self._blocked.any() else None
        y, blocked, normal = self._late.push((y, self._blocked.copy(), normal))
        objects = np.full(B * M, -1)
        if touching.any():
            objects[touching] = self.scene.object_index(true_pts[touching])
        self._keep_truth(objects)
        first = np.flatnonzero(objects >= 0)
        return Reading(
            t=self._k * self.dt,
            x=np.concatenate([seen, xb[:, n:]], axis=1).reshape(-1),
            points=(seen[:, None, :] + self.offsets[None]).reshape(-1, n),
            labels=y,
            blocked=blocked,
            normal=normal,
            info={
                "x": self._x.copy(),
                "contact": bool(touching.any()),
                "object": int(objects[first[0]]) if first.size else -1,
                "objects": objects,
            },
        )

    def _keep_truth(self, objects: np.ndarray) -> None:
        """Per body: the first time it touched each object and the ticks it touched any."""
        t, M = self._k * self.dt, len(self.offsets)
        for b in range(self.team.count):
            hit = objects[b * M : (b + 1) * M]
            hit = hit[hit >= 0]
            if hit.size:
                self._touch_ticks[b] += 1
                for j in np.unique(hit).tolist():
                    self._first[b].setdefault(int(j), t)

    def evaluation(self) -> dict[str, Any]:
        """Truth metrics of the last run: per body (detection times, contact ticks, path
        length) and the team's detection times (the first body to touch each object)."""
        n_obj = len(self.scene.objects)
        per = [
            {
                "detection_times": [self._first[b].get(j) for j in range(n_obj)],
                "contact_ticks": int(self._touch_ticks[b]),
                "path_length": float(self._path[b]),
            }
            for b in range(self.team.count)
        ]
        team = [
            min((p["detection_times"][j] for p in per if p["detection_times"][j] is not None), default=None)
            for j in range(n_obj)
        ]
        done = all(d is not None for d in team)
        return {
            "per_probe": per,
            "detection_times": team,
            "n_detected": sum(d is not None for d in team),
            "all_detected": done,
            "time_all_detected": max(team) if done else None,  # type: ignore[type-var]
            "team": {
                "bodies": self.team.count,
                "taxels_per_body": len(self.offsets),
                "sensing_points": self.team.count * len(self.offsets),
            },
        }


@register_world("team", settings=TeamConfig, key="probes", reads=("array",))
def make_team(scene: Scene, config: RunConfig) -> TeamWorld:
    """``probes.count`` bodies, each with the ``array`` taxels, in ``scene``."""
    return TeamWorld(scene, config)


@register_world("array", settings=ArrayConfig, reads=("probes",))
def make_array(scene: Scene, config: RunConfig) -> TeamWorld:
    """A tactile array (the same world: a team of ``probes.count`` bodies, one by default)."""
    return TeamWorld(scene, config)
