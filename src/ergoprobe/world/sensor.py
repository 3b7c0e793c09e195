"""The binary contact sensor of eq. 1, ``Upsilon(x) = 1 if phi(x) <= 0 else 0``, with
seeded sensor faults: false positives, false negatives and dropped samples.

Depends on numpy; randomness comes only from the generator passed in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ergoprobe.errors import ConfigError


@dataclass(frozen=True)
class ContactSensor:
    """Binary contact with faults.

    Parameters
    ----------
    p_false_positive
        Probability that a free-space sample reads 1.
    p_false_negative
        Probability that a contact sample reads 0.
    p_drop
        Probability that a sample is lost (no measurement at that tick).
    tolerance
        Contact is ``phi(x) <= tolerance``: a probe resting on the surface reads 1.
    """

    p_false_positive: float = 0.0
    p_false_negative: float = 0.0
    p_drop: float = 0.0
    tolerance: float = 1e-6

    def __post_init__(self) -> None:
        for name in ("p_false_positive", "p_false_negative", "p_drop"):
            v = getattr(self, name)
            if not (0.0 <= v < 0.5 if name != "p_drop" else 0.0 <= v < 1.0):
                raise ConfigError(f"must be in [0, 0.5) (or [0, 1) for p_drop), got {v}", key=f"sensor.{name}")

    @classmethod
    def with_noise(cls, p: float) -> ContactSensor:
        """Symmetric label noise: both flip rates equal ``p``."""
        return cls(p_false_positive=p, p_false_negative=p)

    def measure(self, phi: float, rng: np.random.Generator) -> int | None:
        """One reading.

        Parameters
        ----------
        phi
            Boundary function at the probe, ``phi(x)``.
        rng
            The run's generator.

        Returns
        -------
        int or None
            1 (contact), 0 (free) or ``None`` (dropped).
        """
        # one draw per tick whatever the outcome keeps runs comparable across settings
        r = rng.random(2)
        if r[0] < self.p_drop:
            return None
        y = 1 if phi <= self.tolerance else 0  # eq. 1
        flip = self.p_false_negative if y == 1 else self.p_false_positive
        return 1 - y if r[1] < flip else y
