"""``fig_team.png``: the median time until the estimate reaches the goal IoU against the
number of sensing points, one marker per team variant and scene (the experiment's numbers,
no simulation). Depends on matplotlib."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ergoprobe.plot.common import plt, save_png


def plot_team(numbers: Mapping[str, Mapping[str, Any]], goal: float, path: str | Path) -> Path:
    """Median time to IoU ``goal`` (left; runs that never reach it at the top edge) and the
    median final IoU (right), against sensing points; ``numbers`` as
    :func:`ergoprobe.experiments.team.run` holds them (``"<scene>-team-<variant>"`` keys)."""
    fig, (ax_t, ax_i) = plt.subplots(1, 2, figsize=(9.0, 3.6), constrained_layout=True)
    finite = [r["time_to_goal_median"] for r in numbers.values() if np.isfinite(r["time_to_goal_median"])]
    top = 1.1 * max(finite, default=1.0)
    for key, row in numbers.items():
        scene, variant = key.split("-team-")
        k = row["sensing_points"]
        t = row["time_to_goal_median"]
        marker = "o" if scene == "clover" else "^"
        colour = "tab:red" if "decentral" in variant else ("tab:green" if not variant.startswith("x") else "tab:blue")
        ax_t.plot(k, t if np.isfinite(t) else top, marker, color=colour, mfc=colour if np.isfinite(t) else "none")
        ax_t.annotate(
            f"{scene} {variant}",
            (k, t if np.isfinite(t) else top),
            fontsize=6,
            xytext=(3, 3),
            textcoords="offset points",
        )
        ax_i.plot(k, row["iou"]["median"], marker, color=colour)
    ax_t.set_xscale("log", base=2)
    ax_i.set_xscale("log", base=2)
    ax_t.set_xlabel("sensing points")
    ax_i.set_xlabel("sensing points")
    ax_t.set_ylabel(f"median time to IoU {goal:g} [s]")
    ax_i.set_ylabel("median final IoU")
    ax_t.set_title("blue: centralized team, red: decentralized, green: array", fontsize=8)
    for ax in (ax_t, ax_i):
        ax.grid(alpha=0.3)
    return save_png(fig, path)
