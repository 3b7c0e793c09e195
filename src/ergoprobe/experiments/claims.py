"""Claims of the paper checked by numbers, and the summary statistics of seed sweeps.

A :class:`Claim` holds the value measured, the comparison and the threshold; ``holds`` is
computed from them, never written by hand. Depends on numpy.
"""

from __future__ import annotations

import operator
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

_OPS = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge}


@dataclass(frozen=True)
class Claim:
    """One row of the report's table "claim / paper / ours / holds?".

    Attributes
    ----------
    claim
        The paper's statement, briefly.
    paper
        What the paper reports.
    ours
        What we measured, in words and numbers.
    value
        The number the test is applied to.
    op, threshold
        The test ``value op threshold`` (``op`` one of ``<, <=, >, >=``).
    test
        The test in words, e.g. ``"median IoU >= 0.9"``.
    why
        Why the claim fails when it does: ``"loop differs: ..."`` where our loop behaves
        unlike the paper's (with what the paper's settings give), ``"test: ..."`` where the
        test cannot see what the paper shows; empty where no diagnosis was made. The report
        prints it for the claims that fail.
    holds
        ``value op threshold`` (computed; ``False`` when ``value`` is not finite).
    """

    claim: str
    paper: str
    ours: str
    value: float
    op: str
    threshold: float
    test: str
    why: str = ""
    holds: bool = field(init=False)

    def __post_init__(self) -> None:
        if self.op not in _OPS:
            raise ValueError(f"op must be one of {list(_OPS)}, got {self.op!r}")
        v = float(self.value)
        object.__setattr__(self, "value", v)
        object.__setattr__(self, "holds", bool(np.isfinite(v) and _OPS[self.op](v, float(self.threshold))))

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping (JSON-ready)."""
        return asdict(self)


def evaluate(value: float, op: str, threshold: float) -> bool:
    """``value op threshold`` as the report computes ``holds`` (not finite: ``False``)."""
    return bool(np.isfinite(value) and _OPS[op](float(value), float(threshold)))


def spread(values: Sequence[float]) -> dict[str, float]:
    """Median, minimum and maximum of a seed sweep (NaN for an empty sweep).

    Returns
    -------
    dict
        ``{"median", "min", "max", "n"}``.
    """
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if v.size == 0:
        return {"median": float("nan"), "min": float("nan"), "max": float("nan"), "n": 0}
    return {"median": float(np.median(v)), "min": float(v.min()), "max": float(v.max()), "n": int(v.size)}


def fmt_spread(s: dict[str, float], scale: float = 1.0, digits: int = 3, unit: str = "") -> str:
    """``"median [min, max]"`` of :func:`spread`, values times ``scale``."""
    if not s["n"]:
        return "n/a"
    f = f"{{:.{digits}f}}"
    return f"{f.format(scale * s['median'])}{unit} [{f.format(scale * s['min'])}, {f.format(scale * s['max'])}]"
