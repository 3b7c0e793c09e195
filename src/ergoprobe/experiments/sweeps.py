"""The run families the experiments share: one figure run per scene (the paper's start, seed
0, fine snapshots) and seed sweeps with the start drawn from the seed, with or without
sensor and position noise. Experiments that ask for the same family share its runs.
Depends on :mod:`ergoprobe.experiments.runs`.
"""

from __future__ import annotations

from typing import Any

from ergoprobe.experiments.config import ExperimentConfig
from ergoprobe.experiments.runs import RunSpec, execute, load_result
from ergoprobe.record import PAPER_TIMES, RunResult, times_text  # noqa: F401  (the figures' times)
from ergoprobe.world.scene import load_scene, random_start
from ergoprobe.world.sensing import SensingConfig

#: Sensor flip probability of the noisy sweeps (3 % false positives and negatives).
NOISE = 0.03
#: Odometry error of the noisy sweeps, workspace units (about 1 cm on the paper's table).
POSITION_NOISE = 0.02
#: Snapshot period of the figure runs, seconds (the paper's first panel is at 0.1 s).
FIGURE_SNAPSHOT = 0.1


def figure_run(config: ExperimentConfig, scene: str, seed: int = 0) -> RunSpec:
    """The run a figure is drawn from: built-in ``scene`` with its own start."""
    cfg = config.base.replace(duration=config.run_duration, snapshot_every=FIGURE_SNAPSHOT)
    return RunSpec(f"{scene}-fig", load_scene(scene), cfg, seed)


def figure_result(config: ExperimentConfig, scene: str) -> RunResult:
    """Simulate (or reuse) the figure run of ``scene`` and load it."""
    spec = figure_run(config, scene)
    execute([spec], config.runs_dir, config.executor, config.verbose)
    return load_result(spec, config.runs_dir)


def sweep(config: ExperimentConfig, scene: str, noisy: bool | str = False) -> list[RunSpec]:
    """``config.n_seeds`` runs of ``scene``, each starting at a free position drawn from its seed.

    ``noisy`` adds the sensor noise ``NOISE`` and the position noise ``POSITION_NOISE``; a
    string names a sensing preset instead (``"robot"``:
    :data:`ergoprobe.world.sensing.PRESETS`).
    """
    changes: dict[str, Any] = {"duration": config.run_duration}
    if isinstance(noisy, str):
        changes["sensing"] = SensingConfig.named(noisy)
    elif noisy:
        changes |= {"noise": NOISE, "position_noise": POSITION_NOISE}
    cfg = config.base.replace(**changes)
    sc = load_scene(scene)
    name = f"{scene}-{noisy if isinstance(noisy, str) else 'noisy' if noisy else 'rs'}"
    return [RunSpec(name, random_start(sc, s), cfg, s) for s in range(config.n_seeds)]
