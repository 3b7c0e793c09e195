"""Run configuration: frozen dataclasses, validated at construction, loadable from
TOML/YAML/JSON with unknown keys rejected by name. :class:`RunConfig` is the single source
of every default; each component's settings are the dataclass registered with it
(:mod:`ergoprobe.registry`), held as the sub-table of that name.

Depends on the component modules for their settings dataclasses.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ergoprobe.control.esac import ESACConfig
from ergoprobe.control.tracking import BaselineConfig
from ergoprobe.errors import ConfigError
from ergoprobe.estimate import EstimatorConfig
from ergoprobe.estimate.gp import GPConfig
from ergoprobe.estimate.target import TargetConfig
from ergoprobe.registry import CONTROLLERS, ESTIMATORS, WORLDS
from ergoprobe.world.sensing import SensingConfig
from ergoprobe.worlds.arm.config import ArmConfig
from ergoprobe.worlds.point import PointConfig

#: The named rules of ``RunConfig.estimate_level``.
LEVEL_MODES = ("auto", "contacts", "surface")


@dataclass(frozen=True)
class RunConfig:
    """Everything that defines one closed-loop run (with the scene and the seed).

    Attributes
    ----------
    duration
        Simulated seconds.
    dt
        Control and sensor period (100 Hz by default).
    estimator_rate
        Estimator updates per second (10 Hz by default); rounded to a whole number of
        control periods.
    K, K_3d
        Fourier coefficients per axis, in 2D and in 3D.
    target_cells, target_cells_3d
        Cells per axis of the target-density grid, in 2D and in 3D.
    eval_cells, eval_cells_3d
        Cells per axis of the evaluation grid, in 2D and in 3D.
    noise
        Symmetric sensor flip probability (false positives and false negatives).
    p_drop
        Probability that a sensor sample is lost.
    position_noise
        Standard deviation of the probe position that the estimator and controller see
        (odometry error), workspace units: independent per reading.
    sensing
        The rest of the sensing-error model: jitter, a per-run offset, a drifting bias,
        contact latency, false and missed contacts, or a named preset such as ``"robot"``
        (:class:`ergoprobe.world.sensing.SensingConfig`).
    walls
        Clamp the probe to the workspace box.
    restitution
        Coefficient of restitution of object contacts (0: resting contact, 1: elastic).
    blocked_depth, blocked_depth_3d
        When a step is stopped by an object, a contact sample is also given to the
        estimator this far behind the impact point along the inward surface normal (the
        space the probe pushed against is solid), in 2D and in 3D; 0 disables it. The depth
        used is ``max(depth, 1.5 position_sd)``: behind a noisy contact the sample must
        clear the noise to lie inside the object (see :meth:`blocked_depth_for`).
    gate_contacts
        Keep a contact reading only when the probe's motion was blocked at that instant (a
        rigid probe that touches a surface is stopped by it; the contact model reports it,
        as a robot's joint sensing would). A contact reading during free motion is a false
        positive and is not given to the estimator. ``False`` feeds every reading.
    estimate_level
        Which level set of the posterior is the estimated solid (and the solid the target
        is masked with): ``"contacts"``, the level through the surface contacts (the
        count-weighted median of the posterior at contact readings taken while the probe was
        stopped, see :func:`ergoprobe.estimate.base.contact_level`); a number in ``(0, 1)``,
        where ``0.5`` is the paper's ``{P(y=1|x) >= 0.5}``; or ``"auto"`` (default):
        ``"surface"`` for the grid SVM (``svm``), 0.5 for the others (see
        :func:`ergoprobe.explorer.level_mode`); ``"surface"``: the contacts' level, its
        boundary then moved to pass through the surface contacts on average and, far from
        them, outward by 1.5 ``position_sd`` (:func:`ergoprobe.estimate.base.through_contacts`).
    level_width
        Kernel width of the ``"surface"`` rule's weights; ``None``: half the SVM kernel width.
    snapshot_every
        Seconds between saved estimate snapshots.
    threads
        BLAS threads inside the loop (its matrix products are small: one is fastest).
    estimator_lag
        Seconds from the start of an estimator update to the control tick that first steers
        by it, or ``None``: the world's own (``World.estimator_lag`` where it declares one,
        else 0). ``0`` is the paper's loop: the update finishes before the next control.
        A positive lag, below the update period ``1 / estimator_rate``, runs the update in a
        thread beside the loop, as a robot's estimator runs beside its control loop (the
        arm world's default: the loop then uses both cores). The reported estimates are the
        same either way; only the controller sees them later.
    controller, estimator, world
        Registered names of the controller, the estimator and the world
        (:data:`ergoprobe.registry.CONTROLLERS`, ``ESTIMATORS``, ``WORLDS``).
    esac, svm, target, gp, point, arm
        Settings of eSAC, the SVM estimators, the target density, the GP estimator, the
        simulated point probe and the simulated arm.
    extra
        Settings of components registered outside ergoprobe, by sub-table name (see
        :meth:`settings`); filled from a configuration file's unknown-to-ergoprobe tables
        that a registered component claims.
    baselines
        Parameters of the baseline controllers; they share eSAC's actuator limits
        ``esac.u_max`` and ``esac.saturation``.
    gp
        Parameters of the GP estimator (``estimator = "gp"``), :class:`ergoprobe.estimate.gp.GPConfig`.
    """

    duration: float = 30.0
    dt: float = 0.01
    estimator_rate: float = 10.0
    K: int = 10
    K_3d: int = 8
    target_cells: int = 100
    target_cells_3d: int = 32
    eval_cells: int = 200
    eval_cells_3d: int = 64
    noise: float = 0.0
    p_drop: float = 0.0
    position_noise: float = 0.0
    sensing: SensingConfig = field(default_factory=SensingConfig)
    walls: bool = True
    snapshot_every: float = 0.5
    controller: str = "esac"
    estimator: str = "svm"
    esac: ESACConfig = field(default_factory=ESACConfig)
    svm: EstimatorConfig = field(default_factory=EstimatorConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    gp: GPConfig = field(default_factory=GPConfig)
    restitution: float = 0.8
    blocked_depth: float = 0.01
    blocked_depth_3d: float = 0.03
    gate_contacts: bool = True
    estimate_level: str | float = "auto"
    level_width: float | None = None
    threads: int = 1
    estimator_lag: float | None = None
    baselines: BaselineConfig = field(default_factory=BaselineConfig)
    world: str = "point"
    point: PointConfig = field(default_factory=PointConfig)
    arm: ArmConfig = field(default_factory=ArmConfig)
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        def positive(name: str) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v <= 0:
                raise ConfigError(f"must be a positive number, got {v!r}", key=name)

        for name in ("duration", "dt", "estimator_rate", "snapshot_every"):
            positive(name)
        if isinstance(self.threads, bool) or not isinstance(self.threads, int) or self.threads < 1:
            raise ConfigError(f"must be an integer >= 1, got {self.threads!r}", key="threads")
        for name in ("K", "K_3d", "target_cells", "target_cells_3d", "eval_cells", "eval_cells_3d"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 2:
                raise ConfigError(f"must be an integer >= 2, got {v!r}", key=name)
        if not 0.0 <= self.noise < 0.5:
            raise ConfigError(f"must be in [0, 0.5), got {self.noise}", key="noise")
        if not 0.0 <= self.p_drop < 1.0:
            raise ConfigError(f"must be in [0, 1), got {self.p_drop}", key="p_drop")
        if not 0.0 <= self.restitution <= 1.0:
            raise ConfigError(f"must be in [0, 1], got {self.restitution}", key="restitution")
        if not isinstance(self.gate_contacts, bool):
            raise ConfigError(f"must be true or false, got {self.gate_contacts!r}", key="gate_contacts")
        for name in ("blocked_depth", "blocked_depth_3d"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not v >= 0.0:
                raise ConfigError(f"must be a number >= 0, got {v!r}", key=name)
        if not self.position_noise >= 0.0:
            raise ConfigError(f"must be >= 0, got {self.position_noise}", key="position_noise")
        lev = self.estimate_level
        if lev not in LEVEL_MODES and (
            isinstance(lev, bool) or not isinstance(lev, int | float) or not 0.0 < lev < 1.0
        ):
            msg = f"must be one of {', '.join(LEVEL_MODES)} or a number in (0, 1), got {lev!r}"
            raise ConfigError(msg, key="estimate_level")
        w = self.level_width
        if w is not None and (isinstance(w, bool) or not isinstance(w, int | float) or not w > 0):
            raise ConfigError(f"must be a positive number or null, got {w!r}", key="level_width")
        for reg, name in ((CONTROLLERS, self.controller), (ESTIMATORS, self.estimator), (WORLDS, self.world)):
            reg.get(name)  # an unknown name is a ConfigError listing the registered ones
        self._check_lag()
        if self.dt > self.esac.T:
            raise ConfigError(f"must be at most esac.T = {self.esac.T}, got {self.dt}", key="dt")
        self._check_extra()

    def _check_lag(self) -> None:
        """``estimator_lag``: ``None`` or a number in ``[0, 1 / estimator_rate)``."""
        lag, period = self.estimator_lag, 1.0 / self.estimator_rate
        if lag is None:
            return
        if isinstance(lag, bool) or not isinstance(lag, int | float) or not 0.0 <= lag < period:
            msg = f"must be null or a number of seconds in [0, {period:g}) (below the update period), got {lag!r}"
            raise ConfigError(msg, key="estimator_lag")

    def _check_extra(self) -> None:
        """``extra`` holds only tables of registered components, each its settings dataclass."""
        if not isinstance(self.extra, Mapping):
            raise ConfigError(f"must be a mapping of settings tables, got {self.extra!r}", key="extra")
        tables = _tables() if self.extra else {}
        for key, val in self.extra.items():
            if key in _FIELDS or key not in tables:
                raise ConfigError("not a table of a component registered outside ergoprobe", key=f"extra.{key}")
            if not isinstance(val, tables[key]):
                raise ConfigError(f"must be a {tables[key].__name__}, got {val!r}", key=f"extra.{key}")

    def settings(self, key: str) -> Any:
        """The settings sub-table ``key``: a field of this class, a table in :attr:`extra`, or
        the defaults of the component registered with that table."""
        if key in _FIELDS:
            return getattr(self, key)
        if key in self.extra:
            return self.extra[key]
        tables = _tables()
        if key not in tables:
            raise ConfigError(f"no settings table; known: {', '.join(sorted(tables))}", key=key)
        return tables[key]()

    @property
    def steps(self) -> int:
        """Number of control periods."""
        return int(round(self.duration / self.dt))

    def blocked_depth_for(self, dim: int) -> float:
        """Depth of the blocked-motion sample in ``dim`` dimensions (0: none).

        Shallow enough that the sample stays inside thin parts and near corners, deep
        enough to clear the position noise (a sample within the noise of the surface is as
        often outside the object as inside); 3D's coarser training cells need a deeper
        sample. The measurements behind the defaults are in docs/tuning.md.
        """
        depth = self.blocked_depth_3d if dim == 3 else self.blocked_depth
        return max(depth, 1.5 * self.position_sd) if depth > 0 else 0.0

    @property
    def position_sd(self) -> float:
        """Standard deviation of the position error the algorithm is told: ``position_noise``,
        the sensing table's jitter and drift (:meth:`SensingConfig.known_sd`)."""
        return self.sensing.known_sd(self.position_noise)

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping (JSON-ready) that :func:`config_from_dict` reads back: the tables of
        :attr:`extra` appear under their own names."""
        d = dataclasses.asdict(self)
        extra = d.pop("extra")
        return {**d, **extra}

    def replace(self, **changes: Any) -> RunConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


_FIELDS = frozenset(f.name for f in dataclasses.fields(RunConfig))


def _tables() -> dict[str, type]:
    """Sub-table name -> settings class: RunConfig's own, then every registered component's."""
    own = {f.name: type(getattr(_DEFAULT, f.name)) for f in dataclasses.fields(RunConfig)}
    tables = {k: v for k, v in own.items() if dataclasses.is_dataclass(v)}
    for reg in (CONTROLLERS, ESTIMATORS, WORLDS):
        for k, v in reg.tables().items():
            tables.setdefault(k, v)
    return tables


def _build(cls: type, data: Mapping[str, Any], source: str, prefix: str = "") -> Any:
    if not isinstance(data, Mapping):
        raise ConfigError(f"must be a mapping, got {data!r}", source=source, key=prefix.rstrip(".") or None)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    tables = _tables() if cls is RunConfig else {}
    kwargs: dict[str, Any] = {}
    extra: dict[str, Any] = {}
    for key, val in data.items():
        if key == "extra" or (key not in fields and key not in tables):
            allowed = [f for f in fields if f != "extra"] + [t for t in tables if t not in fields]
            raise ConfigError(f"unknown key; allowed: {', '.join(allowed)}", source=source, key=prefix + str(key))
        if key in tables:
            expand = getattr(tables[key], "from_mapping", None)  # a preset name or table
            if expand is not None:
                try:
                    val = expand(val)
                except ConfigError as exc:
                    raise ConfigError(exc.message, source=source, key=prefix + (exc.key or key)) from None
            built = _build(tables[key], val, source, prefix + key + ".")
            if key in fields:
                kwargs[key] = built
            else:
                extra[key] = built
        else:
            kwargs[key] = tuple(val) if isinstance(val, list) else val
    if extra:
        kwargs["extra"] = extra
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        key = (
            exc.key if exc.key is None or exc.key.startswith(prefix) or not prefix else prefix + exc.key.split(".")[-1]
        )
        raise ConfigError(exc.message, source=source, key=key) from None
    except TypeError as exc:
        raise ConfigError(str(exc), source=source) from None


_DEFAULT = RunConfig()


def config_from_dict(data: Mapping[str, Any], source: str = "config") -> RunConfig:
    """A :class:`RunConfig` from a mapping; unknown keys are an error naming the key."""
    return _build(RunConfig, data, source)


def load_config(path: str | Path) -> RunConfig:
    """Read a run configuration from a ``.toml``, ``.yaml``/``.yml`` or ``.json`` file."""
    p = Path(path)
    src = str(p)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read the file ({exc.strerror})", source=src) from None
    suffix = p.suffix.lower()
    try:
        if suffix == ".toml":
            data = tomllib.loads(text)
        elif suffix == ".json":
            data = json.loads(text)
        elif suffix in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text) or {}
        else:
            raise ConfigError("config files must end in .toml, .yaml, .yml or .json", source=src)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"does not parse: {exc}", source=src) from None
    except Exception as exc:  # yaml.YAMLError without importing yaml at module level
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"does not parse: {exc}", source=src) from None
    return config_from_dict(data, source=src)
