"""``sweep.png`` of a sweep directory: each metric against each swept setting, one line per
scene, the median over seeds (and over the other swept settings) with its range shaded.
Reads ``sweep.json`` and ``results.csv`` that :mod:`ergoprobe.sweep` wrote; never simulates.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ergoprobe.errors import ConfigError
from ergoprobe.plot.common import plt
from ergoprobe.record import atomic_write_bytes
from ergoprobe.sweep import FIGURE, SPEC_FILE, read_results

COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:gray")


def _number(text: str) -> float:
    if text in ("true", "false"):
        return float(text == "true")
    try:
        return float(text)
    except ValueError:
        return math.nan


def _numeric(values: Sequence[str]) -> bool:
    return all(v not in ("true", "false", "") and math.isfinite(_number(v)) for v in values)


def _series(rows: list[dict[str, str]], param: str, metric: str) -> tuple[list[str], np.ndarray]:
    """Distinct values of ``param`` and, per value, ``(median, low, high)`` of ``metric`` (nan: none)."""
    vals = sorted({r[param] for r in rows}, key=lambda v: (_number(v), v) if _numeric([v]) else (math.inf, v))
    stats = []
    for v in vals:
        y = np.array([_number(r[metric]) for r in rows if r[param] == v])
        y = y[np.isfinite(y)]
        stats.append((np.median(y), y.min(), y.max()) if y.size else (math.nan,) * 3)
    return vals, np.array(stats).reshape(-1, 3)


def _panel(ax: Any, rows: list[dict[str, str]], scenes: Sequence[str], param: str, metric: str, log: bool) -> None:
    values = sorted({r[param] for r in rows})
    numeric = _numeric(values)
    ticks = {v: i for i, v in enumerate(sorted(values, key=_number) if numeric else values)}
    for k, scene in enumerate(scenes):
        mine = [r for r in rows if r["scene"] == scene]
        if not mine:
            continue
        vals, st = _series(mine, param, metric)
        x = np.array([_number(v) if numeric else ticks[v] for v in vals])
        c = COLOURS[k % len(COLOURS)]
        ax.plot(x, st[:, 0], "o-", color=c, ms=4, lw=1.5, label=Path(scene).stem)
        ax.fill_between(x, st[:, 1], st[:, 2], color=c, alpha=0.18, lw=0)
    if not numeric:
        ax.set_xticks(list(ticks.values()), list(ticks))
    elif log:
        ax.set_xscale("log")
    ax.set_xlabel(param)
    ax.set_ylabel(metric)
    ax.grid(alpha=0.3)


def plot_sweep(out: str | Path, path: str | Path | None = None) -> Path:
    """Draw ``out/sweep.png`` (or ``path``) from the saved results; returns the file.

    Raises
    ------
    ConfigError
        ``out`` is no sweep directory, or the spec names a metric that ``results.csv`` lacks.
    """
    out = Path(out)
    spec_path = out / SPEC_FILE
    if not spec_path.exists():
        raise ConfigError(f"not a sweep directory (no {SPEC_FILE})", source=str(out))
    spec = json.loads(spec_path.read_text())["spec"]
    rows = [r for r in read_results(out) if r["status"] == "ok"]
    random = spec.get("random", {})
    params = [*spec.get("grid", {}), *random] or ["seed"]
    cols = set(rows[0]) if rows else set()
    for m in spec["metrics"]:
        if rows and m not in cols:
            known = ", ".join(c for c in rows[0] if c not in ("run_id", "scene", "seed", "status", "error", *params))
            raise ConfigError(f"unknown metric {m!r}; results.csv has: {known}", source=str(spec_path), key="metrics")
    nm, npar = len(spec["metrics"]), len(params)
    size = (max(5.0, 4.2 * npar), 3.0 * nm + 0.4)
    fig, axes = plt.subplots(nm, npar, figsize=size, squeeze=False, constrained_layout=True)
    for i, metric in enumerate(spec["metrics"]):
        for j, param in enumerate(params):
            _panel(axes[i][j], rows, spec["scenes"], param, metric, bool(random.get(param, {}).get("log")))
    over = "seeds" + (" and the other swept settings" if npar > 1 else "")
    n_fail = len(read_results(out)) - len(rows)
    fig.suptitle(
        f"{len(rows)} runs{f' ({n_fail} failed, not drawn)' if n_fail else ''}\nmedian over {over}, range shaded",
        fontsize=10,
    )
    axes[0][0].legend(fontsize=8)
    path = Path(path) if path is not None else out / FIGURE
    buf = io.BytesIO()
    fig.savefig(buf, dpi=110, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path
