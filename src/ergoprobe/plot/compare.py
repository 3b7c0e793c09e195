"""The paper's gEER-vs-eSAC figure (Fig. e_greedy_esac) from a comparison directory.

One row per controller: (A) the final posterior and estimate of two sample trials, (B) the
probe's path over the whole run of the first; below, (C) the number of objects detected over
time across all trials (median and range). Reads what :mod:`ergoprobe.experiments.compare`
saved; never simulates.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ergoprobe.grid import Grid
from ergoprobe.plot.common import (
    TRAJ,
    draw_estimate,
    draw_posterior,
    draw_true,
    plt,
    save_png,
    style_axes,
)
from ergoprobe.world.scene import Scene, scene_from_dict

COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:brown")


def _trials(out: Path, controller: str, trials: int) -> list[tuple[dict, dict]]:
    got = []
    for i in range(trials):
        p = out / "trials" / controller / f"trial-{i:03d}.json"
        if p.exists() and p.with_suffix(".npz").exists():
            with np.load(p.with_suffix(".npz")) as z:
                arrays = {k: z[k] for k in z.files}
            got.append((json.loads(p.read_text()), arrays))
    return got


def detected_over_time(detection_times: Sequence[Sequence[float | None]], t: np.ndarray) -> np.ndarray:
    """``(n_trials, len(t))`` number of objects first touched at or before each time."""
    out = np.zeros((len(detection_times), len(t)), dtype=int)
    for i, det in enumerate(detection_times):
        for d in det:
            if d is not None:
                out[i] += t >= d - 1e-9
    return out


def plot_compare(
    out: str | Path, path: str | Path | None = None, controllers: Sequence[str] | None = None, trials=None
):
    """Draw the comparison figure of the directory ``out``.

    Parameters
    ----------
    out
        A directory written by :func:`ergoprobe.experiments.compare.run`.
    path
        Where to write the PNG; the figure is returned either way.
    controllers, trials
        What to draw (default: what ``compare.json`` names).
    """
    out = Path(out)
    meta = json.loads((out / "compare.json").read_text())
    scene = scene_from_dict(meta["scene"], source=str(out / "compare.json"))
    controllers = list(controllers or meta["controllers"])
    trials = int(trials or meta["trials"])
    duration = float(meta["duration"])
    data = {c: _trials(out, c, trials) for c in controllers}

    nrow = len(controllers)
    fig = plt.figure(figsize=(10.5, 3.2 * nrow + 3.0), constrained_layout=True)
    gs = fig.add_gridspec(nrow + 1, 3, height_ratios=[1.0] * nrow + [0.9])
    im = None
    for r, name in enumerate(controllers):
        samples = data[name][:2]
        for c in range(2):
            ax = fig.add_subplot(gs[r, c])
            im = _draw_sample(ax, scene, name, samples[c] if c < len(samples) else None, r == 0 and c == 0, im)
        _draw_path(fig.add_subplot(gs[r, 2]), scene, name, samples, r == 0)
    if im is not None:
        fig.colorbar(im, ax=fig.axes[: 3 * nrow], shrink=0.6, pad=0.01, label="P(contact | x)")
    _draw_detections(fig.add_subplot(gs[nrow, :]), scene, controllers, data, duration)
    fig.suptitle(f"{scene.name}: {', '.join(controllers)}, {trials} random starts, {duration:g} s", fontsize=10)
    if path is not None:
        save_png(fig, path, dpi=110)
        plt.close(fig)
    return fig


def _draw_sample(ax: plt.Axes, scene: Scene, name: str, sample: tuple[dict, dict] | None, first: bool, im: Any) -> Any:
    """Panel (A) of one trial ``sample``: final posterior, estimate, true shapes and start; ``first``
    labels it (A). Returns the posterior's image, or ``im`` when there is no trial to draw."""
    if sample is not None:
        rec, arr = sample
        tg = Grid(scene.bounds, tuple(int(s) for s in arr["target_grid"]))
        im = draw_posterior(ax, arr["P"], tg)
        draw_true(ax, scene)
        draw_estimate(ax, arr["mask"], tg)
        ax.plot(*arr["pos"][0], "s", color=TRAJ, ms=6, mec="k", mew=0.5)
        row = rec["row"]
        found = f"{row['n_detected']}/{len(scene.objects)} found"
        title = f"{name}, trial {row['trial']}: {found}, IoU {row['iou']:.2f}"
    else:
        title = f"{name}: no trial"
    style_axes(ax, scene, ("(A) " if first else "") + title)
    return im


def _draw_path(ax: plt.Axes, scene: Scene, name: str, samples: list[tuple[dict, dict]], first: bool) -> None:
    """Panel (B): the probe's path and contacts over the first of ``samples``; ``first`` labels it (B)."""
    if samples:
        rec, arr = samples[0]
        draw_true(ax, scene)
        ax.plot(arr["pos"][:, 0], arr["pos"][:, 1], color=TRAJ, lw=0.5, alpha=0.8)
        if len(arr["contacts"]):
            ax.plot(arr["contacts"][:, 0], arr["contacts"][:, 1], ".", color="k", ms=1.5)
        cov = rec["row"]["coverage"]
        style_axes(ax, scene, ("(B) " if first else "") + f"{name}, trial {rec['row']['trial']}: coverage {cov:.2f}")
    else:
        style_axes(ax, scene, f"{name}: no trial")


def _draw_detections(
    ax: plt.Axes,
    scene: Scene,
    controllers: Sequence[str],
    data: dict[str, list[tuple[dict, dict]]],
    duration: float,
) -> None:
    """Panel (C): objects detected over time per controller across its trials, median and range."""
    t = np.linspace(0.0, duration, 801)
    for k, name in enumerate(controllers):
        dets = [rec["metrics"]["detection_times"] for rec, _ in data[name]]
        if not dets:
            continue
        counts = detected_over_time(dets, t)
        col = COLOURS[k % len(COLOURS)]
        ax.fill_between(t, counts.min(0), counts.max(0), step="post", color=col, alpha=0.2, lw=0)
        ax.step(
            t, np.median(counts, 0), where="post", color=col, lw=2, label=f"{name} (median, range; {len(dets)} trials)"
        )
    ax.axvline(40.0, color="k", ls="--", lw=1)
    ax.set_xlim(0, duration)
    ax.set_ylim(-0.1, len(scene.objects) + 0.3)
    ax.set_yticks(range(len(scene.objects) + 1))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("objects detected")
    ax.set_title("(C) objects detected over time across trials", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
