"""Numbers read off a saved run: how Gamma changes while the probe touches nothing.

The paper's claim that non-contact motion alone reshapes the estimate (Figs. sine and
diffShapes) is measured on the snapshots: between two consecutive snapshots the estimate
changed only from free-space samples when the probe was in contact at none of the steps
in between. Depends on numpy and :mod:`ergoprobe.record`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ergoprobe.record import RunResult


def snapshot_steps(result: RunResult) -> np.ndarray:
    """``(S,)`` control step of each snapshot."""
    a = result.arrays
    dt = float(result.config["run"]["dt"])
    return np.clip(np.round(a["snap_t"] / dt).astype(int), 0, len(a["t"]) - 1)


def contact_between_snapshots(result: RunResult) -> np.ndarray:
    """``(S-1,)`` whether the probe was in contact at any step from snapshot ``i`` to ``i+1`` (both included).

    Both ends are included because a step stopped by an object feeds a blocked-motion
    sample to the estimator at the next update.
    """
    c = np.asarray(result.arrays["contact"], dtype=bool)
    k = snapshot_steps(result)
    csum = np.concatenate([[0], np.cumsum(c)])
    return (csum[k[1:] + 1] - csum[k[:-1]]) > 0


@dataclass(frozen=True)
class Interval:
    """A contact-free stretch of a run between two snapshots.

    Attributes
    ----------
    t0, t1
        Start and end, seconds.
    gamma0, gamma1
        Gamma at both ends (on the target grid).
    """

    t0: float
    t1: float
    gamma0: float
    gamma1: float

    @property
    def length(self) -> float:
        """Seconds."""
        return self.t1 - self.t0

    @property
    def change(self) -> float:
        """``Gamma(t1) - Gamma(t0)``; negative when the estimate improved."""
        return self.gamma1 - self.gamma0

    @property
    def relative_change(self) -> float:
        """``change / Gamma(t0)``."""
        return self.change / self.gamma0 if self.gamma0 > 0 else 0.0


def contact_free_intervals(result: RunResult, min_length: float = 0.0) -> list[Interval]:
    """Maximal contact-free stretches after the first contact, at least ``min_length`` seconds.

    Before the first contact nothing is estimated (one class only), so those stretches
    are left out.
    """
    a = result.arrays
    first = result.metrics.get("first_contact_s")
    if first is None:
        return []
    touched = contact_between_snapshots(result)
    st, g = a["snap_t"], a["snap_gamma"]
    out: list[Interval] = []
    i = 0
    n = len(touched)
    while i < n:
        if touched[i] or st[i] < first:
            i += 1
            continue
        j = i
        while j < n and not touched[j]:
            j += 1
        if st[j] - st[i] >= min_length - 1e-9:
            out.append(Interval(float(st[i]), float(st[j]), float(g[i]), float(g[j])))
        i = j
    return out


def gamma_change_split(result: RunResult, until: float | None = None) -> dict[str, float]:
    """Gamma's net change after the first contact, split into contact-free and contact stretches.

    Parameters
    ----------
    result
        The run.
    until
        Count only the snapshot intervals that end by this time, seconds (``None``: the whole run).

    Returns
    -------
    dict
        ``free`` and ``contact``: summed ``Gamma(t_{i+1}) - Gamma(t_i)`` over the snapshot
        intervals without and with contact (negative: improvement); ``free_time`` and
        ``contact_time``: their seconds.
    """
    a = result.arrays
    first = result.metrics.get("first_contact_s")
    nan = float("nan")
    if first is None:
        return {"free": nan, "contact": nan, "free_time": 0.0, "contact_time": 0.0}
    touched = contact_between_snapshots(result)
    st, g = a["snap_t"], a["snap_gamma"]
    dg, dt = np.diff(g), np.diff(st)
    # the interval that holds the first contact is a contact interval (its steps include it)
    after = st[1:] >= first - 1e-9
    if until is not None:
        after &= st[1:] <= until + 1e-9
    free, cont = after & ~touched, after & touched
    return {
        "free": float(dg[free].sum()),
        "contact": float(dg[cont].sum()),
        "free_time": float(dt[free].sum()),
        "contact_time": float(dt[cont].sum()),
    }


def gamma_at(result: RunResult, t: float) -> float:
    """Gamma at the last snapshot at or before ``t``."""
    a = result.arrays
    i = int(max(0, np.searchsorted(a["snap_t"], t + 1e-9) - 1))
    return float(a["snap_gamma"][i])
