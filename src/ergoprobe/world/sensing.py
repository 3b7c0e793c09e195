"""A robot's sensing errors beyond symmetric flips: where the robot thinks its probe is, and
when and how reliably it learns of a contact (the ``sensing`` table of a run configuration).

The measured position is the true one plus three errors: a constant offset drawn once per
run (calibration), a slowly drifting bias (an Ornstein-Uhlenbeck process with time constant
``drift_tau``: cable stretch, joint elasticity, thermal drift, correlated over seconds) and
independent jitter per reading (today's ``position_noise``). The contact signal (label,
blocked flag, normal) arrives ``latency`` ticks late, and contacts are missed and invented
at separate rates. Named presets (:data:`PRESETS`) give the values of a whole robot.
Depends on numpy; randomness comes only from the generator passed in.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ergoprobe._types import Vector
from ergoprobe.errors import ConfigError


@dataclass(frozen=True)
class SensingConfig:
    """Sensing errors of the simulated robot (sub-table ``sensing``).

    Every value is 0 by default (ideal sensing apart from the top-level ``noise``,
    ``p_drop`` and ``position_noise``). Lengths are workspace units, per axis standard
    deviations.

    Attributes
    ----------
    preset
        Name of the preset the values were taken from (:data:`PRESETS`); keys given beside
        it override the preset's values. ``"none"``: no preset.
    jitter
        Independent position error of each reading; adds in quadrature to the top-level
        ``position_noise`` (the same kind of error).
    offset
        Standard deviation of a constant position offset drawn once per run.
    drift
        Stationary standard deviation of the drifting position bias ``b``, an
        Ornstein-Uhlenbeck process ``b_{k+1} = a b_k + sqrt(1 - a^2) drift w_k`` with
        ``a = exp(-dt / drift_tau)``, ``w_k ~ N(0, I)``, started from its stationary law.
    drift_tau
        Time constant of the drift, seconds.
    latency
        Ticks by which the contact signal (label, blocked flag, normal) lags the position
        it is reported with.
    p_false_contact, p_missed_contact
        Probability that a free reading reads contact, and that a contact reading reads
        free. Independent of the top-level ``noise``: a reading is flipped when either
        fault strikes.
    compensate_latency
        The algorithm knows the latency and pairs each contact signal with the position
        ``latency`` ticks earlier (:class:`ergoprobe.explorer.Explorer`); ``False`` takes it
        with the current position, as a naive driver would.
    """

    preset: str = "none"
    jitter: float = 0.0
    offset: float = 0.0
    drift: float = 0.0
    drift_tau: float = 2.0
    latency: int = 0
    p_false_contact: float = 0.0
    p_missed_contact: float = 0.0
    compensate_latency: bool = True

    def __post_init__(self) -> None:
        from ergoprobe.validate import check_instance

        check_instance(self, "sensing.")  # types, finite numbers of bounded size
        if self.preset not in PRESET_NAMES:
            raise ConfigError(f"unknown preset; known: {', '.join(PRESET_NAMES)}", key="sensing.preset")
        for name in ("jitter", "offset", "drift"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (np.isfinite(v) and v >= 0):
                raise ConfigError(f"must be a number >= 0, got {v!r}", key=f"sensing.{name}")
        tau = self.drift_tau
        if isinstance(tau, bool) or not isinstance(tau, int | float) or not (np.isfinite(tau) and tau > 0):
            raise ConfigError(f"must be a positive number of seconds, got {tau!r}", key="sensing.drift_tau")
        if isinstance(self.latency, bool) or not isinstance(self.latency, int) or self.latency < 0:
            raise ConfigError(f"must be a whole number of ticks >= 0, got {self.latency!r}", key="sensing.latency")
        for name in ("p_false_contact", "p_missed_contact"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 <= v < 0.5:
                raise ConfigError(f"must be in [0, 0.5), got {v!r}", key=f"sensing.{name}")
        if not isinstance(self.compensate_latency, bool):
            v = self.compensate_latency
            raise ConfigError(f"must be true or false, got {v!r}", key="sensing.compensate_latency")

    @classmethod
    def named(cls, name: str, **changes: Any) -> SensingConfig:
        """The preset ``name`` with ``changes`` laid over it."""
        if name not in PRESET_NAMES:
            raise ConfigError(f"unknown preset {name!r}; known: {', '.join(PRESET_NAMES)}", key="sensing")
        return cls(preset=name, **{**PRESETS.get(name, {}), **changes})

    @classmethod
    def from_mapping(cls, data: object) -> Mapping[str, Any]:
        """Expand a configuration entry: a preset name, or a table whose ``preset`` key fills
        in the keys it does not give."""
        if isinstance(data, str):
            data = {"preset": data}
        if not isinstance(data, Mapping) or "preset" not in data:
            return data  # type: ignore[return-value]
        name = data["preset"]
        if name not in PRESET_NAMES:
            raise ConfigError(f"unknown preset {name!r}; known: {', '.join(PRESET_NAMES)}", key="sensing.preset")
        return {**PRESETS.get(name, {}), **data}

    @property
    def active(self) -> bool:
        """Whether any error of this table is switched on."""
        return any((self.jitter, self.offset, self.drift, self.latency, self.p_false_contact, self.p_missed_contact))

    def known_jitter(self, position_noise: float) -> float:
        """Standard deviation of the independent part of the position error the algorithm
        may be told: ``position_noise`` and this table's ``jitter``, the same kind of error."""
        return float(np.hypot(position_noise, self.jitter))

    def known_sd(self, position_noise: float) -> float:
        """Standard deviation of the position error between readings taken a few seconds
        apart (jitter and drift; the offset is shared by every reading), which the
        algorithm may be told, as it is told ``position_noise``."""
        if not (self.jitter or self.drift):
            return float(position_noise)
        return float(np.sqrt(position_noise**2 + self.jitter**2 + self.drift**2))


#: Named sensing models. ``robot``: a Baxter-class arm probing a table in the paper's unit
#: workspace (1 unit = 0.5 m: the noisy sweep's 0.02 is about 1 cm); sources and reasoning
#: in docs/estimation.md#sensing-errors.
PRESETS: dict[str, dict[str, Any]] = {
    "none": {},
    "robot": {
        "jitter": 0.002,  # 1 mm joint-encoder noise at the end effector
        "offset": 0.01,  # 5 mm: the arm's published +-5 mm precision, as a per-run calibration offset
        "drift": 0.01,  # 5 mm series-elastic deflection varying with the pose
        "drift_tau": 2.0,  # seconds: the arm's pose changes over a stroke of about a second
        "latency": 3,  # 30 ms: a torque-change detector on 100 Hz joint states
        "p_false_contact": 0.01,  # torque transients during fast free motion
        "p_missed_contact": 0.05,  # grazing touches below the torque threshold
    },
}
PRESET_NAMES = tuple(PRESETS)


class PoseError:
    """The position error of successive readings: offset + drift + jitter, seeded.

    Parameters
    ----------
    config
        The sensing errors.
    position_noise
        The run's top-level independent position noise (adds to ``config.jitter``).
    dim
        Position dimensions.
    dt
        Seconds between readings.
    rng
        The generator of the jitter (the run's: one draw per reading, as without this table).
    bias_rng
        The generator of the offset and the drift (apart, so that switching them on leaves
        the jitter and the sensor faults of a seed as they were).
    """

    def __init__(
        self,
        config: SensingConfig,
        position_noise: float,
        dim: int,
        dt: float,
        rng: np.random.Generator,
        bias_rng: np.random.Generator,
    ):
        self.jitter = float(np.hypot(position_noise, config.jitter))
        self.drift = float(config.drift)
        self.a = float(np.exp(-dt / config.drift_tau))
        self.rng, self.bias_rng = rng, bias_rng
        self.dim = dim
        self.offset = bias_rng.normal(0.0, config.offset, dim) if config.offset > 0 else np.zeros(dim)
        self.bias = bias_rng.normal(0.0, self.drift, dim) if self.drift > 0 else np.zeros(dim)

    def sample(self) -> Vector:
        """``(dim,)`` error of the next reading; the drift advances one tick."""
        err = self.offset + self.bias
        if self.jitter > 0:
            err = err + self.rng.normal(0.0, self.jitter, self.dim)
        if self.drift > 0:
            # b_{k+1} = a b_k + sqrt(1 - a^2) drift w_k: stationary standard deviation `drift`
            w = self.bias_rng.normal(0.0, self.drift, self.dim)
            self.bias = self.a * self.bias + np.sqrt(1.0 - self.a**2) * w
        return err


class Delay:
    """A first-in first-out line of ``ticks`` entries: what goes in comes out ``ticks`` calls later.

    Parameters
    ----------
    ticks
        The delay (0: every entry comes straight out).
    fill
        What comes out before the first entry has travelled through.
    """

    def __init__(self, ticks: int, fill: Any):
        self.ticks = int(ticks)
        self._line: deque[Any] = deque([fill] * self.ticks)

    def push(self, item: Any) -> Any:
        """Put ``item`` in; the entry of ``ticks`` calls ago comes out."""
        if self.ticks == 0:
            return item
        self._line.append(item)
        return self._line.popleft()


def flip_rates(noise: float, config: SensingConfig) -> tuple[float, float]:
    """False-positive and false-negative rates of a reading: the top-level symmetric ``noise``
    or the table's own fault, either of them (independent)."""
    fp = 1.0 - (1.0 - noise) * (1.0 - config.p_false_contact)
    fn = 1.0 - (1.0 - noise) * (1.0 - config.p_missed_contact)
    return fp, fn
