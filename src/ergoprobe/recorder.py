"""The evaluator: the only part of a run that reads ``Reading.info`` and the scene. It
keeps the trajectory, the estimate snapshots and the ground-truth metrics, and assembles
the :class:`~ergoprobe.record.RunResult`.

Depends on :mod:`ergoprobe.metrics` and :mod:`ergoprobe.explorer` (read only).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ergoprobe import __version__
from ergoprobe._threads import call_beside
from ergoprobe.budget import MAX_SNAPSHOTS
from ergoprobe.explorer import Explorer
from ergoprobe.grid import Grid
from ergoprobe.metrics import area_error, coverage, fraction_outside, iou, per_object_metrics, shape_metrics
from ergoprobe.metrics3d import metrics_3d
from ergoprobe.record import RunResult
from ergoprobe.world.scene import Scene
from ergoprobe.worlds.base import Reading


def snapshot_scores(mask: np.ndarray, true_mask: np.ndarray, grid: Grid) -> tuple[float, float]:
    """The paper's ``Gamma = int (1_est - 1_true)^2 dx`` and the IoU of two masks on ``grid``."""
    inter = np.count_nonzero(mask & true_mask)
    union = np.count_nonzero(mask | true_mask)
    return float(np.count_nonzero(mask != true_mask)) * grid.cell_volume, inter / union if union else 1.0


class Recorder:
    """Records one run of ``steps`` ticks.

    Parameters
    ----------
    steps
        Number of ticks.
    explorer
        The algorithm whose estimates are recorded (read only).
    eval_grid
        The grid of the final estimate and metrics.
    scene
        The ground truth, or ``None`` (a replayed log without a scene: no truth metrics).
    snapshot_every
        Ticks between estimate snapshots (the last tick is always one). Past
        :data:`ergoprobe.budget.MAX_SNAPSHOTS` snapshots every other one is dropped and the
        period doubles, so a long run keeps a bounded number.
    n_x, n_u
        Sizes of the true state and of a control.
    """

    def __init__(
        self,
        steps: int,
        explorer: Explorer,
        eval_grid: Grid,
        scene: Scene | None = None,
        snapshot_every: int = 50,
        n_x: int | None = None,
        n_u: int | None = None,
    ):
        n = explorer.dim
        n_x = n_x if n_x is not None else 2 * n
        n_u = n_u if n_u is not None else n
        self.steps, self.explorer, self.eval_grid, self.scene = steps, explorer, eval_grid, scene
        self.snap_every = max(1, int(snapshot_every))
        self.max_snapshots = MAX_SNAPSHOTS
        # per tick (what grows with the run's length): wall times in float32, and the
        # sensed positions a view of the true ones until a reading differs (noise, an array)
        self.a: dict[str, np.ndarray] = {
            "t": np.empty(steps),
            "x": np.empty((steps, n_x)),
            "u": np.zeros((steps, n_u)),
            "y": np.empty(steps, dtype=np.int8),
            "contact": np.zeros(steps, dtype=bool),
            "object_hit": np.full(steps, -1, dtype=np.int8),
            "ctrl_ms": np.zeros(steps, dtype=np.float32),
            "step_ms": np.zeros(steps, dtype=np.float32),
        }
        self.a["sample_pos"] = self.a["x"][:, :n] if n_x >= n else np.empty((steps, n))
        self._pos_is_x = n_x >= n
        self.snaps: dict[str, list] = {k: [] for k in ("t", "P", "mask", "gamma", "iou", "level", "erg")}
        self.detection: list[float | None] = [None] * (len(scene.objects) if scene is not None else 0)
        tg = explorer.grid
        self._true_tg = (scene.sdf(tg.points) <= 0).reshape(tg.shape) if scene is not None else None

    def observe(self, k: int, reading: Reading) -> None:
        """Tick ``k``: the reading (truth from its ``info``) and, when due, a snapshot."""
        a, info = self.a, reading.info
        a["t"][k] = reading.t
        a["x"][k] = info.get("x", reading.x)
        self._sample_pos(k, reading.points[0])
        a["y"][k] = reading.labels[0]
        if reading.k > 1:  # every sensing point of an array or a team, beside the first one's track
            self._all_points(reading)[k] = reading.points
            a["labels_all"][k] = reading.labels
        if "contact" in info:
            touching, obj = bool(info["contact"]), int(info.get("object", -1))
        else:  # a world without truth (a replayed log): a contact reading touched the nearest object
            hit = np.flatnonzero(reading.labels == 1)
            touching = hit.size > 0 and self.scene is not None
            obj = int(self.scene.object_index(reading.points[hit[:1]])[0]) if touching else -1
        if touching:
            a["contact"][k] = True
            a["object_hit"][k] = obj
            if 0 <= obj < len(self.detection) and self.detection[obj] is None:
                self.detection[obj] = reading.t
        if k % self.snap_every == 0 or k == self.steps - 1:
            self._snapshot(reading.t)

    def _sample_pos(self, k: int, p: np.ndarray) -> None:
        """Tick ``k``'s first sensed position ``p`` ``(n,)``: in its own array from the
        first tick where it is not the true position."""
        a = self.a
        if self._pos_is_x:
            if a["sample_pos"][k].tobytes() == np.asarray(p, dtype=float).tobytes():
                return  # bit for bit
            a["sample_pos"], self._pos_is_x = a["sample_pos"].copy(), False
        a["sample_pos"][k] = p

    def _all_points(self, reading: Reading) -> np.ndarray:
        """``(steps, k, n)`` positions of every sensing point (made at the first such reading)."""
        if "points_all" not in self.a:
            self.a["points_all"] = np.full((self.steps, reading.k, reading.points.shape[1]), np.nan)
            self.a["labels_all"] = np.full((self.steps, reading.k), -1, dtype=np.int8)
        return self.a["points_all"]

    def control(self, k: int, u: np.ndarray, ctrl_ms: float, step_ms: float) -> None:
        """Tick ``k``'s control and its wall times."""
        self.a["u"][k] = u
        self.a["ctrl_ms"][k] = ctrl_ms
        self.a["step_ms"][k] = step_ms

    def stop(self, n: int) -> None:
        """End the run after ``n`` ticks (``1 <= n <= steps``, a run stopped early): the
        arrays keep those ticks and the last of them gets a snapshot."""
        if not 1 <= n <= self.steps:
            raise ValueError(f"Recorder.stop: n must be in [1, {self.steps}], got {n}")
        if n < self.steps:
            last_k = n - 1
            self.a = {key: v[:n] for key, v in self.a.items()}
            self.steps = n
            if last_k % self.snap_every != 0:
                self._snapshot(float(self.a["t"][last_k]))

    def _snapshot(self, t: float) -> None:
        est = self.explorer.estimate()  # changes only at updates; the reported one needs evidence
        s = self.snaps
        if self._true_tg is not None:
            g, i = snapshot_scores(est.mask, self._true_tg, est.grid)
        else:
            g, i = np.nan, np.nan
        for key, v in (("t", t), ("P", est.P.astype(np.float32)), ("mask", est.mask), ("gamma", g), ("iou", i)):
            s[key].append(v)
        s["level"].append(est.level)
        s["erg"].append(self.explorer.ergodic_metric())
        if len(s["t"]) > self.max_snapshots:
            self._thin()

    def _thin(self) -> None:
        """Keep every other snapshot (and the latest) and snapshot half as often from now
        on: a run keeps at most ``max_snapshots``, so its memory is flat in its length."""
        n = len(self.snaps["t"])
        keep = list(range(0, n, 2)) + ([n - 1] if (n - 1) % 2 else [])
        for key, v in self.snaps.items():
            self.snaps[key] = [v[i] for i in keep]
        self.snap_every *= 2

    def finish(self, config: dict[str, Any], wall_s: float) -> RunResult:
        """The run's arrays, configuration (``config`` plus grids and version) and metrics."""
        ex, eg, s = self.explorer, self.eval_grid, self.snaps
        ex.settle()  # an estimator update still running beside the loop
        a = dict(self.a)
        a.update({f"snap_{k}": np.array(s[k]) for k in ("t", "P", "mask", "gamma", "iou", "level")})
        a["ergodic"] = np.array(s["erg"])
        a["est_ms"] = np.array(ex.update_ms)
        a["est_t"] = np.array(ex.update_t)
        a["train_X"], a["train_y"] = ex.training_set()
        a["surface_X"] = ex.surface_points
        est = call_beside(ex.estimate, eg)  # the evaluation grid: Ctrl-C acts during it
        a["est_P"] = est.P.astype(np.float32)
        a["est_level"] = np.array(est.level)
        a["est_mask"] = est.mask
        cfg = {
            "version": __version__,
            **config,
            "target_grid": list(ex.grid.shape),
            "eval_grid": list(eg.shape),
        }
        result = RunResult(a, cfg)
        if self.scene is not None:
            result.metrics = compute_metrics(result, self.scene, eg, self.detection, ex.ergodic_metric(), wall_s)
        else:
            result.metrics = estimate_metrics(result, eg, wall_s)
        result.metrics["n_gated_contacts"] = ex.n_gated
        result.metrics["estimate_level"] = est.level
        if self.scene is not None and ex.estimator.fitted_:
            result.metrics["estimates"] = self._rules(eg)
        return result

    def _rules(self, eg: Grid) -> dict[str, dict[str, float]]:
        """IoU and area error of the final estimate under each level rule of
        :data:`RULES`, from this run's samples (the loop itself ran under its own rule)."""
        true = (self.scene.sdf(eg.points) <= 0).reshape(eg.shape)
        out = {}
        for name, mode in RULES.items():
            mask = call_beside(self.explorer.estimate, eg, mode).mask
            out[name] = {"iou": iou(mask, true), "area_error": area_error(mask, true)}
        return out


#: The level rules every run is also scored under (``metrics["estimates"]``): the paper's
#: ``{P >= 0.5}``, the level through the contacts and that estimate moved onto them.
RULES: dict[str, str | float] = {"paper": 0.5, "contacts": "contacts", "surface": "surface"}


def _duration(t: np.ndarray) -> float:
    """Seconds covered by ticks at times ``t`` ``(T,)``: ``T dt`` at a regular period ``dt``,
    else the span plus the median period (an irregular log)."""
    if len(t) < 2:
        return 0.0
    dt = np.diff(t)
    med = float(np.median(dt))
    return float(len(t) * med) if np.allclose(dt, med, rtol=1e-9, atol=0.0) else float(t[-1] - t[0] + med)


def _common_metrics(a: dict[str, np.ndarray], wall_s: float) -> dict[str, Any]:
    """The metrics that need no ground truth."""
    t, labels = a["t"], a.get("labels_all", a["y"])  # readings of every sensing point
    sim_s = _duration(t)
    return {
        "n_samples": int(np.count_nonzero(labels >= 0)),
        "n_contacts": int(np.count_nonzero(labels == 1)),
        "sim_time_s": sim_s,
        "wall_time_s": wall_s,
        "real_time_factor": sim_s / wall_s if wall_s > 0 else None,
        "estimator_update_ms_median": float(np.median(a["est_ms"])) if len(a["est_ms"]) else 0.0,
    }


def estimate_metrics(result: RunResult, eval_grid: Grid, wall_s: float) -> dict[str, Any]:
    """Metrics of a run without ground truth: sample counts and the estimated area (volume)."""
    a = result.arrays
    m = _common_metrics(a, wall_s)
    m["estimated_area"] = float(np.count_nonzero(a["est_mask"])) * eval_grid.cell_volume
    m["n_training_samples"] = len(a["train_y"])
    m["n_surface_contacts"] = len(a["surface_X"])
    return m


def compute_metrics(
    result: RunResult,
    scene: Scene,
    eval_grid: Grid,
    detection: list[float | None],
    ergodic_final: float,
    wall_s: float,
) -> dict[str, Any]:
    """The metrics of ``metrics.json`` against the scene (see docs/experiments.md for each key)."""
    a = result.arrays
    est = a["est_mask"]
    sdf_each = scene.sdf_each(eval_grid.points)
    true = (sdf_each.min(axis=0) <= 0).reshape(eval_grid.shape)
    m: dict[str, Any] = shape_metrics(est, true, eval_grid)
    if scene.dim == 3:
        m.update(metrics_3d(scene.objects, est, true, a["est_P"], eval_grid, m))
    m["per_object"] = per_object_metrics(est, sdf_each, eval_grid)
    m["detection_times"] = detection
    m["all_detected"] = all(d is not None for d in detection)
    m["time_all_detected"] = max(detection) if m["all_detected"] else None  # type: ignore[type-var]
    m["n_objects"] = len(scene.objects)
    m["n_detected"] = sum(d is not None for d in detection)
    m["fraction_outside_domain"] = fraction_outside(a["x"][:, : scene.dim], scene.bounds)
    m["coverage"] = coverage(a["x"][:, : scene.dim], scene.bounds)
    m.update(_common_metrics(a, wall_s))
    m["ergodic_metric_final"] = ergodic_final
    m["control_step_ms_median"] = float(np.median(a["ctrl_ms"]))
    first = [d for d in detection if d is not None]
    m["first_contact_s"] = min(first) if first else None
    return m
