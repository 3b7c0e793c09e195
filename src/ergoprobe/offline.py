"""Offline estimation from recorded data: a :class:`~ergoprobe.logs.ContactLog` replayed
into the estimator (a :class:`~ergoprobe.worlds.replay.ReplayWorld`, no controller), scored
against a scene when one is given. This is how a lab with its own robot uses ergoprobe.

Depends on :mod:`ergoprobe.explorer`, :mod:`ergoprobe.recorder` and :mod:`ergoprobe.worlds`.
"""

from __future__ import annotations

import time

from threadpoolctl import threadpool_limits

from ergoprobe._types import Array
from ergoprobe.config import RunConfig
from ergoprobe.errors import ConfigError
from ergoprobe.explorer import Explorer
from ergoprobe.logs import ContactLog
from ergoprobe.record import RunResult
from ergoprobe.recorder import Recorder
from ergoprobe.sim import eval_grid_for
from ergoprobe.world.scene import Scene
from ergoprobe.worlds.replay import ReplayWorld


def estimate_log(
    log: ContactLog,
    config: RunConfig | None = None,
    *,
    bounds: Array | None = None,
    scene: Scene | None = None,
    margin: float = 0.05,
) -> RunResult:
    """Replay ``log`` into the estimator and return the run's result.

    Parameters
    ----------
    log
        The recorded readings.
    config
        Estimator, level, target and grid settings (the controller's are unused); defaults if ``None``.
    bounds
        ``(n, 2)`` workspace box; ``None``: the scene's, else the data's box grown by ``margin``.
    scene
        Ground truth to score against (IoU, area error, ...); ``None``: no truth metrics.
    margin
        Growth of the data's box when neither ``bounds`` nor ``scene`` is given.

    Returns
    -------
    RunResult
        Arrays (trajectory, snapshots, final estimate), configuration and metrics.
    """
    config = config or RunConfig()
    if scene is not None and scene.dim != log.dim:
        raise ConfigError(f"the scene is {scene.dim}D but the log is {log.dim}D", source=log.source, key="--scene")
    if bounds is None and scene is not None:
        bounds = scene.bounds
    world = ReplayWorld(log, bounds, margin)
    explorer = Explorer(world.bounds, config, dynamics=world.dynamics, dt=world.dt, controlled=False)
    steps = len(world)
    snap = max(1, int(round(config.snapshot_every / world.dt)))
    recorder = Recorder(steps, explorer, eval_grid_for(world.bounds, config), scene, snap)
    t0 = time.perf_counter()
    with threadpool_limits(limits=config.threads, user_api="blas"):
        reading = world.reset()
        for k in range(steps):
            explorer.observe(reading)
            if k == steps - 1:
                explorer.update(reading.t)  # the last readings count too
            recorder.observe(k, reading)
            if k + 1 < steps:
                reading = world.step()
    run_cfg = {
        "seed": None,
        "log": log.source,
        "bounds": world.bounds.tolist(),
        "scene": scene.to_dict() if scene is not None else None,
        "run": config.to_dict(),
    }
    return recorder.finish(run_cfg, time.perf_counter() - t0)
