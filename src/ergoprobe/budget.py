"""Memory and time budgets of a run, checked before anything is allocated.

Each large structure of a run (the per-tick arrays, the estimate snapshots, the target and
evaluation grids, the eSAC horizon, the SVM's training grid, the GP's inducing points) has a
size that follows from the scene and the configuration; :func:`check_run` estimates each
in bytes and refuses a run whose structure would need more than :data:`MEMORY_BUDGET`, with
the number and the setting to change in the message. Objects smaller than two evaluation
cells (the metrics could not see them) and more objects than :data:`MAX_OBJECTS` (each tick
evaluates every object's distance) are refused too. Depends on :mod:`ergoprobe.grid` and
:mod:`ergoprobe.config`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ergoprobe.errors import ConfigError

if TYPE_CHECKING:
    from ergoprobe.config import RunConfig
    from ergoprobe.world.scene import Scene

#: Most bytes one structure of a run may need (the run as a whole stays within twice this).
MEMORY_BUDGET = 2 * 2**30
#: Most objects in a scene: every tick evaluates each object's distance function.
MAX_OBJECTS = 256
#: Most cells along one axis of the SVM's training grid (its setup solves an eigenproblem of
#: that size per axis: about 2 s at 2000).
MAX_AXIS_CELLS = 2000
#: Most cells of the SVM's training grid in all (each update works on every cell: 18,000 in
#: 2D and 125,000 in 3D at the defaults).
MAX_SVM_CELLS = 1_000_000
#: Most estimate snapshots a run keeps (:class:`ergoprobe.recorder.Recorder` thins older
#: ones to stay within it), so a run's memory is flat in its length.
MAX_SNAPSHOTS = 256
#: Most horizon points x Fourier coefficients one eSAC step may evaluate (time budget: about
#: 10 ms a step; the defaults are 8,000 in 2D and 41,000 in 3D).
MAX_STEP_WORK = 2e6
#: Objects must span this many evaluation cells on their narrowest side.
MIN_OBJECT_CELLS = 2.0


def _gib(n: float) -> str:
    return f"{n / 2**30:.3g} GiB" if n >= 2**27 else f"{n / 2**20:.3g} MiB"


def regular_shape(bounds: np.ndarray, cells: int) -> tuple[int, ...]:
    """The shape :meth:`ergoprobe.grid.Grid.regular` gives, without building the grid."""
    L = bounds[:, 1] - bounds[:, 0]
    return tuple(max(2, int(round(cells * Li / L.max()))) for Li in L)


def svm_axis_cells(bounds: np.ndarray, cell: float) -> tuple[int, ...]:
    """Cells per axis of the SVM's training grid of side ``cell`` over ``bounds`` ``(n, 2)``."""
    L = bounds[:, 1] - bounds[:, 0]
    with np.errstate(over="ignore", invalid="ignore"):
        m = np.ceil(L / cell - 1e-9)
    return tuple(int(min(max(1.0, v), 1e15)) for v in m)


def check_svm_grid(bounds: np.ndarray, cell: float, key: str = "svm.cell") -> None:
    """Refuse an SVM training grid too fine for the workspace (memory or setup time)."""
    m = svm_axis_cells(bounds, cell)
    need = 8.0 * (3 * sum(float(v) ** 2 for v in m) + 12 * float(np.prod(np.array(m, dtype=float))))
    size = " x ".join(f"{float(v):.3g}" for v in (bounds[:, 1] - bounds[:, 0]))
    if max(m) > MAX_AXIS_CELLS:
        raise ConfigError(
            f"{cell:g} makes a training grid of {' x '.join(map(str, m))} cells over the {size} workspace;"
            f" at most {MAX_AXIS_CELLS} per axis (setup time); raise it to at least {_min_cell(bounds):.3g}",
            key=key,
        )
    total = float(np.prod(np.array(m, dtype=float)))
    if need > MEMORY_BUDGET or total > MAX_SVM_CELLS:
        raise ConfigError(
            f"{cell:g} makes a training grid of {' x '.join(map(str, m))} = {total:.3g} cells over the {size}"
            f" workspace (about {_gib(need)}); at most {MAX_SVM_CELLS:g} cells (time budget of an update)"
            f" and {_gib(MEMORY_BUDGET)}: raise it to at least {_min_cell(bounds):.3g}",
            key=key,
        )


def _min_cell(bounds: np.ndarray) -> float:
    """The smallest training-grid cell within both SVM grid budgets."""
    L = bounds[:, 1] - bounds[:, 0]
    return float(max(np.max(L) / MAX_AXIS_CELLS, (np.prod(L) / MAX_SVM_CELLS) ** (1.0 / len(L))))


def estimates(scene: Scene, config: RunConfig) -> dict[str, tuple[float, str]]:
    """Bytes each large structure of the run would need, with the settings that size it."""
    n = scene.dim
    three = n == 3
    steps = float(config.duration) / float(config.dt)
    K = config.K_3d if three else config.K
    tg = float(np.prod(regular_shape(scene.bounds, config.target_cells_3d if three else config.target_cells)))
    eg = float(np.prod(regular_shape(scene.bounds, config.eval_cells_3d if three else config.eval_cells)))
    horizon = float(config.esac.T) / float(config.dt) + 1
    per_tick = 8 * (2 * n + 2 * n + n + 6) + 3 + 2 * (8 * n + 1)  # trajectory, controls, samples
    out = {
        "run arrays": (steps * per_tick, "duration / dt"),
        "snapshots": (MAX_SNAPSHOTS * tg * 5.0, "target_cells" + ("_3d" if three else "")),
        "target grid": (tg * 8.0 * 16, "target_cells" + ("_3d" if three else "")),
        "evaluation grid": (eg * 8.0 * (16 + len(scene.objects)), "eval_cells" + ("_3d" if three else "")),
        "eSAC horizon": (horizon * float(K) ** n * (n + 2) * 8.0, "esac.T / dt and K" + ("_3d" if three else "")),
    }
    if config.estimator == "gp":
        inducing = float(config.gp.inducing_3d if three else config.gp.inducing) ** n
        out["GP inducing points"] = (inducing**2 * 8.0 * 6, "gp.inducing" + ("_3d" if three else ""))
    return out


def check_run(scene: Scene, config: RunConfig) -> None:
    """Refuse a run that would exceed the memory budget, has too many objects, or objects
    smaller than the evaluation grid can see; one line naming the setting and the numbers.

    Raises
    ------
    ConfigError
        Before anything of the run is allocated.
    """
    if len(scene.objects) > MAX_OBJECTS:
        raise ConfigError(
            f"{len(scene.objects)} objects; at most {MAX_OBJECTS} (each tick evaluates every object)",
            source=scene.source,
            key="objects",
        )
    R = config.esac.R
    if isinstance(R, tuple) and len(R) != scene.dim:
        raise ConfigError(f"must be one number or {scene.dim} (one per control), got {len(R)}", key="esac.R")
    K = config.K_3d if scene.dim == 3 else config.K
    horizon = float(config.esac.T) / float(config.dt) + 1
    work = horizon * float(K) ** scene.dim
    if work > MAX_STEP_WORK:
        raise ConfigError(
            f"each eSAC step would evaluate {horizon:.3g} horizon points x {float(K) ** scene.dim:.3g} coefficients"
            f" = {work:.3g}; at most {MAX_STEP_WORK:g} (time budget, about 10 ms a step): raise dt or lower esac.T",
            key="dt",
        )
    total = 0.0
    for what, (need, setting) in estimates(scene, config).items():
        total += need
        if need > MEMORY_BUDGET:
            raise ConfigError(
                f"the {what} would need about {_gib(need)}; the budget is {_gib(MEMORY_BUDGET)} per structure:"
                f" lower it",
                key=setting,
            )
    if total > 2 * MEMORY_BUDGET:
        raise ConfigError(f"the run would need about {_gib(total)}; the budget is {_gib(2 * MEMORY_BUDGET)}")
    if config.estimator in ("svm",):
        check_svm_grid(scene.bounds, config.svm.cell_for(scene.dim), "svm.cell" + ("_3d" if scene.dim == 3 else ""))
    check_object_sizes(scene, config)


def check_object_sizes(scene: Scene, config: RunConfig) -> None:
    """Every object spans at least :data:`MIN_OBJECT_CELLS` evaluation cells on its
    narrowest side (else its true area on the evaluation grid may be empty)."""
    cells = config.eval_cells_3d if scene.dim == 3 else config.eval_cells
    shape = regular_shape(scene.bounds, cells)
    cell = float(np.max((scene.bounds[:, 1] - scene.bounds[:, 0]) / np.asarray(shape)))
    for j, obj in enumerate(scene.objects):
        bb = obj.bbox()
        width = float(np.min(bb[:, 1] - bb[:, 0]))
        if width < MIN_OBJECT_CELLS * cell:
            raise ConfigError(
                f"the {obj.type_name} is {width:.3g} across at its narrowest, smaller than "
                f"{MIN_OBJECT_CELLS:g} evaluation cells ({MIN_OBJECT_CELLS * cell:.3g}): the metrics could not see it;"
                f" make it larger or raise eval_cells{'_3d' if scene.dim == 3 else ''}",
                source=scene.source,
                key=f"objects[{j}]",
            )
