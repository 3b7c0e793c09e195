"""The closed loop: a World, an Explorer and a Recorder composed in one short loop.

Control and sensing run every ``dt`` (100 Hz); the estimator refits at
``estimator_rate`` (10 Hz). The run is deterministic given the seed: the world's generator
(sensor faults, odometry noise) comes from ``reset(seed)``, the controller's from the same
seed on a separate stream. Nothing here imports matplotlib.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import dataclass

from threadpoolctl import threadpool_limits

from ergoprobe._threads import call_beside, stop_requested
from ergoprobe._types import Array
from ergoprobe.basis import FourierBasis
from ergoprobe.budget import check_run
from ergoprobe.config import RunConfig
from ergoprobe.control.base import Controller
from ergoprobe.dynamics import ControlAffine
from ergoprobe.estimate.base import Estimator
from ergoprobe.explorer import Explorer, grids_for, level_mode
from ergoprobe.grid import Grid
from ergoprobe.record import RunResult
from ergoprobe.recorder import Recorder, compute_metrics
from ergoprobe.registry import CONTROLLERS, ESTIMATORS, WORLDS
from ergoprobe.world.scene import Scene
from ergoprobe.worlds.base import Reading, World

#: ``on_tick(k, explorer, recorder) -> bool | None``: called after tick ``k``; ``False`` stops the run.
TickHook = Callable[[int, Explorer, Recorder], "bool | None"]

__all__ = [
    "Components",
    "build",
    "compute_metrics",
    "level_mode",
    "observe_tick",
    "run_loop",
    "simulate",
    "simulate_full",
]


@dataclass
class Components:
    """The pieces of one closed loop, built by :func:`build`; replace any to experiment."""

    scene: Scene
    config: RunConfig
    world: World
    dynamics: ControlAffine
    basis: FourierBasis
    target_grid: Grid
    eval_grid: Grid
    estimator: Estimator
    controller: Controller

    def explorer(self, seed: int) -> Explorer:
        """An Explorer over copies of these pieces (they stay templates: the same components
        give the same run for the same seed), its controller seeded from ``seed``."""
        return Explorer(
            self.world.bounds,
            self.config,
            dynamics=self.dynamics,
            estimator=copy.deepcopy(self.estimator),
            controller=copy.deepcopy(self.controller),
            basis=self.basis,
            grid=self.target_grid,
            dt=self.world.dt,
            seed=seed,
            probe_radius=getattr(self.world, "probe_radius", 0.0),
            exact_positions=getattr(self.world, "exact_positions", True),
        )

    def recorder(self, explorer: Explorer) -> Recorder:
        """The Recorder of one run of these components (``config.steps`` ticks) over ``explorer``."""
        snap = max(1, int(round(self.config.snapshot_every / self.config.dt)))
        return Recorder(
            self.config.steps, explorer, self.eval_grid, self.scene, snap, self.dynamics.n_x, self.world.n_u
        )

    def run_record(self, seed: int) -> dict:
        """The seed, the scene and the configuration, as a RunResult's ``config`` holds them."""
        return {"seed": seed, "scene": self.scene.to_dict(), "run": self.config.to_dict()}


def eval_grid_for(bounds: Array, config: RunConfig) -> Grid:
    """The evaluation grid of a workspace ``bounds`` ``(n, 2)``."""
    return Grid.regular(bounds, config.eval_cells_3d if bounds.shape[0] == 3 else config.eval_cells)


def build(scene: Scene, config: RunConfig | None = None) -> Components:
    """Assemble the components that ``config`` names for ``scene``."""
    config = config or RunConfig()
    check_run(scene, config)  # memory and time budgets, before anything is allocated
    world = WORLDS.get(config.world).factory(scene, config)
    basis, tg = grids_for(world.bounds, config)
    est = ESTIMATORS.get(config.estimator).factory(world.bounds, config)
    # the controller samples at the world's period (a world may run at its own rate)
    ctrl_cfg = config if world.dt == config.dt else config.replace(dt=world.dt)
    ctrl = CONTROLLERS.get(config.controller).factory(world.dynamics, basis, ctrl_cfg)
    return Components(scene, config, world, world.dynamics, basis, tg, eval_grid_for(world.bounds, config), est, ctrl)


def simulate(
    scene: Scene,
    config: RunConfig | None = None,
    seed: int = 0,
    components: Components | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_tick: TickHook | None = None,
) -> RunResult:
    """Run the closed loop once (see :func:`simulate_full` for the parameters).

    Returns
    -------
    RunResult
        Arrays, resolved configuration and metrics; the same seed gives the same arrays.
    """
    return simulate_full(scene, config, seed, components, progress, on_tick)[0]


def simulate_full(
    scene: Scene,
    config: RunConfig | None = None,
    seed: int = 0,
    components: Components | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_tick: TickHook | None = None,
) -> tuple[RunResult, Explorer]:
    """Run the closed loop once; the result and the Explorer in its final state.

    Parameters
    ----------
    scene
        The world's objects, bounds and start (the truth the Recorder scores against).
    config
        Run parameters; ``components.config`` when components are given, else defaults if ``None``.
    seed
        Seed of the run: the same seed gives the same arrays, bit for bit.
    components
        Prebuilt (possibly customised) components; built from ``config`` if ``None``.
    progress
        Called as ``progress(step, steps)`` now and then.
    on_tick
        Called as ``on_tick(k, explorer, recorder)`` after every tick ``k`` (a live view);
        returning ``False`` ends the run there (the result then holds ``k + 1`` ticks).

    Returns
    -------
    RunResult
        Arrays, resolved configuration and metrics.
    Explorer
        The algorithm after the last tick (its estimator fitted on every sample it received).
    """
    if components is not None:
        if config is not None and config is not components.config and config != components.config:
            raise ValueError("simulate: config differs from components.config (pass one of them)")
        if components.scene is not scene:
            raise ValueError("simulate: scene is not components.scene (the world and the scoring would differ)")
        config = components.config
    config = config or RunConfig()
    comp = components or build(scene, config)
    explorer = comp.explorer(seed)
    recorder = comp.recorder(explorer)
    # the loop's matrix products are small: threads only add synchronisation (and, on a
    # loaded machine, oversubscription); config.threads sets BLAS threads for the run
    with threadpool_limits(limits=config.threads, user_api="blas"):
        args = (comp.world, explorer, recorder, seed, config.steps, progress, on_tick)
        # the whole loop beside the main thread, so that Ctrl-C acts at once: one thread for
        # the loop costs nothing, handing each update to another thread costs about a tenth
        # of a 2D run (measured); a hook (a live window) stays in the main thread, and the
        # loop's updates then go beside it one by one
        wall = run_loop(*args) if on_tick is not None else call_beside(run_loop, *args)
    return finish_run(comp, recorder, seed, wall), explorer


def finish_run(comp: Components, recorder: Recorder, seed: int, wall: float) -> RunResult:
    """The run's result: the recorder's, with the world's own truth metrics
    (``evaluation()``) and arrays (``arrays()``) where it has them (the arm's detection
    against MuJoCo's contacts, its joint angles)."""
    result = recorder.finish(comp.run_record(seed), wall)
    for hook, into in (("evaluation", result.metrics), ("arrays", result.arrays)):
        extra = getattr(comp.world, hook, None)
        if callable(extra):
            into.update(extra())
    return result


def observe_tick(explorer: Explorer, recorder: Recorder, k: int, reading: Reading) -> None:
    """Tick ``k``'s reading: to the algorithm without the truth, to the recorder with it."""
    explorer.observe(reading.without_info())  # the algorithm sees what a robot can measure
    recorder.observe(k, reading)


def run_loop(
    world: World,
    explorer: Explorer,
    recorder: Recorder,
    seed: int,
    steps: int,
    progress: Callable[[int, int], None] | None = None,
    on_tick: TickHook | None = None,
) -> float:
    """``steps`` ticks of observe, record, act, step; returns the wall time in seconds
    (``on_tick``: see :func:`simulate_full`)."""
    t0 = time.perf_counter()
    reading = world.reset(seed)
    for k in range(steps):
        if stop_requested():  # Ctrl-C in the main thread while this loop ran beside it
            raise KeyboardInterrupt
        t_step = time.perf_counter()
        observe_tick(explorer, recorder, k, reading)
        t_c = time.perf_counter()
        u = explorer.act()
        ctrl_ms = (time.perf_counter() - t_c) * 1e3
        reading = world.step(u)
        recorder.control(k, u, ctrl_ms, (time.perf_counter() - t_step) * 1e3)
        if progress is not None and (k % 100 == 0 or k == steps - 1):
            progress(k + 1, steps)
        if on_tick is not None and on_tick(k, explorer, recorder) is False:
            recorder.stop(k + 1)
            break
    return time.perf_counter() - t0
