"""Run configuration: frozen dataclasses, validated at construction, loadable from
TOML/YAML/JSON with unknown keys rejected by name. :class:`RunConfig` is the single source
of every default; each component's settings are the dataclass registered with it
(:mod:`ergoprobe.registry`), held as the sub-table of that name.

Depends on the component modules for their settings dataclasses.
"""

from __future__ import annotations

import dataclasses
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
from ergoprobe.validate import Document, check_fields, check_instance, read_document, rule, short
from ergoprobe.world.sensing import SensingConfig
from ergoprobe.worlds.arm.config import ArmConfig
from ergoprobe.worlds.point import PointConfig

#: The named rules of ``RunConfig.estimate_level``.
LEVEL_MODES = ("auto", "contacts", "surface")
#: Longest run, simulated seconds (the memory of a run is checked apart, see :mod:`ergoprobe.budget`).
MAX_DURATION = 86400.0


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
        them, outward by 1.5 ``position_sd`` on raw positions (none on smoothed ones,
        ``position_smoothing``; :func:`ergoprobe.estimate.base.through_contacts`).
    level_width
        Kernel width of the ``"surface"`` rule's weights; ``None``: half the SVM kernel width.
    tangent_width
        ``"surface"`` rule on exact positions (``position_sd == 0`` and a world without an
        unknown position bias), in 2D: the reported boundary is then laid on the tangent lines
        of the surface contacts, with this kernel width in workspace units
        (:func:`ergoprobe.estimate.base.through_tangents`); 0 turns it off. Only the
        reported estimate changes, not the path.
    tangent_width_3d
        The same in 3D, where the tangent planes of the contacts are blended; 0 (default)
        turns it off (the planes of 40-200 contacts over a solid bulge past its edges:
        docs/3d.md).
    contact_level_width_3d
        ``"surface"`` rule on exact positions in 3D: the reported boundary is the posterior's
        level set at a level of its own near each surface contact, the posterior at the
        contacts averaged with this kernel width
        (:func:`ergoprobe.estimate.base.through_contact_levels`), instead of the level set
        moved onto the contacts by whole cells; 0 turns it off, and a positive
        ``tangent_width_3d`` takes its place. Only the reported estimate changes, not the path.
    position_smoothing
        Readings on each side over which the measured positions of the estimator's samples
        are smoothed when the independent position jitter the algorithm is told
        (``position_noise``, ``sensing.jitter``) is larger than its drift
        (:mod:`ergoprobe.smoothing`): the samples
        then reach the estimator that many readings late (the last ``h`` of a run never), and
        the position error the rules allow for (:attr:`smoothed_sd`) is that of a smoothed
        surface contact (0.6 of the jitter at ``h = 5``; free readings away from contacts:
        ``1 / sqrt(2 h + 1)``). Off where the contact signal is late and not compensated
        (``sensing.latency`` without ``compensate_latency``); 0 turns it off.
    snapshot_every
        Seconds between saved estimate snapshots.
    threads
        BLAS threads inside the loop (its matrix products are small: one is fastest).
    estimator_lag
        Seconds from the start of an estimator update to the control tick that first steers
        by it. ``0`` (default) is the paper's loop: the update finishes before the next
        control. A positive lag, below the update period ``1 / estimator_rate``, runs the
        update in a thread beside the loop and lets the controller follow an estimate that
        much older, as a robot's estimator beside its control loop would; the reported
        estimates are the same either way. (With CPython's global interpreter lock the
        thread does not make a run faster: docs/arm.md#speed.)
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

    duration: float = field(default=30.0, metadata=rule(gt=0, le=MAX_DURATION, why="a day, the run budget"))
    dt: float = field(default=0.01, metadata=rule(ge=1e-5, le=1.0))
    estimator_rate: float = field(default=10.0, metadata=rule(gt=0, le=1e4))
    K: int = field(default=10, metadata=rule(ge=2, le=64))
    K_3d: int = field(default=8, metadata=rule(ge=2, le=24))
    target_cells: int = field(default=100, metadata=rule(ge=2, le=2000))
    target_cells_3d: int = field(default=32, metadata=rule(ge=2, le=160))
    eval_cells: int = field(default=200, metadata=rule(ge=2, le=4000))
    eval_cells_3d: int = field(default=64, metadata=rule(ge=2, le=256))
    noise: float = field(default=0.0, metadata=rule(ge=0, lt=0.5))
    p_drop: float = field(default=0.0, metadata=rule(ge=0, lt=1))
    position_noise: float = field(default=0.0, metadata=rule(ge=0))
    sensing: SensingConfig = field(default_factory=SensingConfig)
    walls: bool = True
    snapshot_every: float = field(default=0.5, metadata=rule(gt=0))
    controller: str = "esac"
    estimator: str = "svm"
    esac: ESACConfig = field(default_factory=ESACConfig)
    svm: EstimatorConfig = field(default_factory=EstimatorConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    gp: GPConfig = field(default_factory=GPConfig)
    restitution: float = field(default=0.8, metadata=rule(ge=0, le=1))
    blocked_depth: float = field(default=0.01, metadata=rule(ge=0))
    blocked_depth_3d: float = field(default=0.03, metadata=rule(ge=0))
    gate_contacts: bool = True
    estimate_level: str | float = "auto"
    level_width: float | None = field(default=None, metadata=rule(gt=0))
    tangent_width: float = field(default=0.01, metadata=rule(ge=0, le=1))
    position_smoothing: int = field(default=5, metadata=rule(ge=0, le=100))
    tangent_width_3d: float = field(default=0.0, metadata=rule(ge=0, le=1))
    contact_level_width_3d: float = field(default=0.03, metadata=rule(ge=0, le=1))
    threads: int = field(default=1, metadata=rule(ge=1, le=1024))
    estimator_lag: float = 0.0
    baselines: BaselineConfig = field(default_factory=BaselineConfig)
    world: str = "point"
    point: PointConfig = field(default_factory=PointConfig)
    arm: ArmConfig = field(default_factory=ArmConfig)
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_instance(self)  # type, finite, range of every scalar field, declared on the field
        if not isinstance(self.extra, Mapping):
            raise ConfigError(f"must be a mapping of settings tables, got {short(self.extra)}", key="extra")
        lev = self.estimate_level
        if lev not in LEVEL_MODES and (
            isinstance(lev, bool) or not isinstance(lev, int | float) or not 0.0 < lev < 1.0
        ):
            msg = f"must be one of {', '.join(LEVEL_MODES)} or a number in (0, 1), got {short(lev)}"
            raise ConfigError(msg, key="estimate_level")
        for reg, name in ((CONTROLLERS, self.controller), (ESTIMATORS, self.estimator), (WORLDS, self.world)):
            reg.get(name)  # an unknown name is a ConfigError listing the registered ones
        self._check_lag()
        if self.dt > self.esac.T:
            raise ConfigError(f"must be at most esac.T = {self.esac.T}, got {self.dt}", key="dt")
        if self.steps < 1:
            raise ConfigError(
                f"must be at least one control period dt = {self.dt:g} s, got {self.duration:g}", key="duration"
            )
        self._check_extra()

    def _check_lag(self) -> None:
        """``estimator_lag``: a number in ``[0, 1 / estimator_rate)``."""
        lag, period = self.estimator_lag, 1.0 / self.estimator_rate
        if isinstance(lag, bool) or not isinstance(lag, int | float) or not 0.0 <= lag < period:
            msg = f"must be a number of seconds in [0, {period:g}) (below the update period), got {lag!r}"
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
        return max(depth, 1.5 * self.smoothed_sd) if depth > 0 else 0.0

    @property
    def smoothing_half(self) -> int:
        """Readings on each side the sample positions are smoothed over: ``position_smoothing``
        where the independent jitter the algorithm is told is larger than the drift, else 0
        (where the drift dominates, smoothing removes little and delays every sample)."""
        late = self.sensing.latency > 0 and not self.sensing.compensate_latency  # knots at the wrong readings
        dominant = self.sensing.known_jitter(self.position_noise) > self.sensing.drift
        return self.position_smoothing if dominant and not late else 0

    @property
    def smoothed_sd(self) -> float:
        """:attr:`position_sd` with its jitter part reduced as the smoothing reduces it at a
        surface contact, which the rules it sets are about (a blocked reading, a knot of the
        fit: :func:`ergoprobe.smoothing.jitter_factor`); the drift is shared by neighbouring
        readings and stays."""
        if self.smoothing_half == 0:
            return self.position_sd
        return float(np.hypot(self._smoothed_jitter(knot=True), self.sensing.drift))

    @property
    def free_jitter(self) -> float:
        """The independent position error the algorithm is told that is left in a free
        reading: the jitter, reduced by the smoothing of a reading off the knots. The drift is
        shared by neighbouring readings and moves them together; this error blurs the
        posterior across a surface."""
        return self._smoothed_jitter(knot=False)

    def _smoothed_jitter(self, knot: bool) -> float:
        """The told jitter left after the smoothing at a blocked reading (``knot``) or off the
        knots (:func:`ergoprobe.smoothing.jitter_factor`); the jitter itself without smoothing."""
        jitter = self.sensing.known_jitter(self.position_noise)
        h = self.smoothing_half
        if h == 0:
            return float(jitter)
        from ergoprobe.smoothing import jitter_factor

        return float(jitter * jitter_factor(h, knot=knot))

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
        raise ConfigError(f"must be a mapping, got {short(data)}", source=source, key=prefix.rstrip(".") or None)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    tables = _tables() if cls is RunConfig else {}
    kwargs: dict[str, Any] = {}
    extra: dict[str, Any] = {}
    for key, val in data.items():
        if not isinstance(key, str) or key == "extra" or (key not in fields and key not in tables):
            allowed = [f for f in fields if f != "extra"] + [t for t in tables if t not in fields]
            name = key if isinstance(key, str) else short(key)
            raise ConfigError(f"unknown key; allowed: {', '.join(allowed)}", source=source, key=prefix + name)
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
    try:
        check_fields(cls, kwargs, prefix)  # types and ranges first: no comparison of a string with a number
    except ConfigError as exc:
        raise ConfigError(exc.message, source=source, key=exc.key) from None
    if extra:
        kwargs["extra"] = extra
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        key = (
            exc.key if exc.key is None or exc.key.startswith(prefix) or not prefix else prefix + exc.key.split(".")[-1]
        )
        raise ConfigError(exc.message, source=source, key=key) from None
    except (TypeError, ValueError, OverflowError) as exc:
        raise ConfigError(
            f"invalid settings: {short(str(exc), 120)}", source=source, key=prefix.rstrip(".") or None
        ) from None


_DEFAULT = RunConfig()


def config_from_dict(data: Mapping[str, Any], source: str = "config") -> RunConfig:
    """A :class:`RunConfig` from a mapping; unknown keys are an error naming the key, and so
    is a component's table (``probes``) set away from its defaults when another component is
    chosen (``world``)."""
    cfg = _build(RunConfig, data, source)
    given = [k for k in data if isinstance(k, str) and k in cfg.extra]
    if given:
        tables = _tables()
        for key in given:
            if cfg.extra[key] != tables[key]():
                _check_table_used(cfg, key, source)
    return cfg


def _check_table_used(cfg: RunConfig, table: str, source: str) -> None:
    """Raise :class:`ConfigError` if no chosen component reads the registered sub-table
    ``table``, whose values differ from its defaults: they would be ignored without a word (a
    ``probes`` table on the point world). A table of defaults (``ergoprobe config defaults``
    writes every one) changes nothing and passes."""
    chosen = ((CONTROLLERS, cfg.controller), (ESTIMATORS, cfg.estimator), (WORLDS, cfg.world))
    for reg, name in chosen:
        owners = reg.owners(table)
        if owners and name not in owners:
            allowed = " or ".join(repr(o) for o in owners)
            raise ConfigError(
                f"the settings of {reg.kind} {allowed}, but this configuration's {reg.kind} is {name!r}: "
                f"set {reg.kind} = {owners[0]!r}, or drop the table",
                source=source,
                key=table,
            )


def load_config(path: str | Path) -> RunConfig:
    """Read a run configuration from a ``.toml``, ``.yaml``/``.yml`` or ``.json`` file.

    Every error is a one-line :class:`ConfigError` naming the file, the line where the
    parser knows it, and the key (see :mod:`ergoprobe.validate`).
    """
    doc = read_document(path)
    return config_from_document(doc)


def config_from_document(doc: Document) -> RunConfig:
    """A :class:`RunConfig` from a parsed file (errors located at their line)."""
    try:
        return config_from_dict(doc.data, source=doc.source)
    except ConfigError as exc:
        raise doc.located(exc) from None
