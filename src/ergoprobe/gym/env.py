"""``ergoprobe/ShapeExplore-v0``: a Gymnasium environment over the World / Explorer boundary.

The environment is the closed loop of :func:`ergoprobe.simulate` with the controller taken
out: the World (the simulated probe) moves under the agent's action, the Explorer keeps the
estimate and the target from what a robot measures, and the Recorder scores the run against
the scene. The ground truth reaches the agent only through ``info``. Depends on gymnasium,
:mod:`ergoprobe.sim` and :mod:`ergoprobe.recorder`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from threadpoolctl import ThreadpoolController

from ergoprobe._types import GridValues
from ergoprobe.config import RunConfig, config_from_dict, load_config
from ergoprobe.errors import ConfigError
from ergoprobe.explorer import Explorer
from ergoprobe.grid import Grid
from ergoprobe.record import RunResult
from ergoprobe.recorder import Recorder, snapshot_scores
from ergoprobe.sim import Components, build, finish_run, observe_tick
from ergoprobe.world.scene import Scene, load_scene, random_start

#: the rewards :class:`ShapeExploreEnv` offers (see its docstring)
REWARDS = ("gamma", "info_gain")


def _run_config(config: RunConfig | Mapping[str, Any] | str | Path | None, overrides: dict[str, Any]) -> RunConfig:
    """A :class:`RunConfig` from an object, a mapping or a file, with top-level ``overrides``."""
    if config is None:
        cfg = RunConfig()
    elif isinstance(config, RunConfig):
        cfg = config
    elif isinstance(config, Mapping):
        cfg = config_from_dict(config, source="config")
    else:
        cfg = load_config(config)
    changes = {k: v for k, v in overrides.items() if v is not None}
    fields = set(RunConfig.__dataclass_fields__)
    for key in changes:
        if key not in fields or key == "extra":
            raise ConfigError("not a RunConfig key (tables go in config=...)", source="ShapeExploreEnv", key=key)
    return cfg.replace(**changes) if changes else cfg


def block_mean(values: GridValues, f: int) -> np.ndarray:
    """``values`` on an ``(N_1, ..., N_n)`` grid averaged over blocks of ``f`` cells per axis
    into ``(N_1 / f, ..., N_n / f)`` (``f`` divides every ``N_i``)."""
    n = values.ndim
    split = [s for N in values.shape for s in (N // f, f)]
    return values.reshape(split).mean(axis=tuple(range(1, 2 * n, 2)))


def entropy_bits(P: GridValues | None, grid: Grid) -> float:
    """``int_X h(P(x)) dx`` with ``h`` the binary entropy in bits; ``P = 1/2`` everywhere if ``None``."""
    if P is None:
        return float(grid.size) * grid.cell_volume
    p = np.clip(P, 1e-12, 1.0 - 1e-12)
    h = -(p * np.log2(p) + (1.0 - p) * np.log2(1.0 - p))
    return float(h.sum()) * grid.cell_volume


class ShapeExploreEnv(gym.Env):
    """Active tactile shape estimation as a Gymnasium environment.

    One step is one control tick (``config.dt``, 10 ms): the action is held, the world
    moves and measures, the Explorer takes the reading (its estimator refits at
    ``config.estimator_rate``). An episode lasts ``config.duration`` seconds
    (``config.steps`` ticks) and ends truncated; it never terminates.

    Parameters
    ----------
    scene
        A built-in scene name, a scene file or a :class:`~ergoprobe.Scene`.
    duration
        Seconds per episode (``config.duration`` if ``None``).
    config
        A :class:`~ergoprobe.RunConfig`, a mapping of its keys or a configuration file; the
        world, the estimator, the grids and eSAC's actuator limit ``esac.u_max`` come from it.
    reward
        ``"gamma"``: the decrease of the paper's error ``Gamma = int_X (1_est - 1_true)^2 dx``
        on the target grid over the tick (the return of an episode is ``Gamma`` at the start,
        the true area, minus ``Gamma`` at the end). ``"info_gain"``: the decrease of the
        posterior's entropy ``int_X h(P(x)) dx`` in bits (no ground truth needed).
    obs_cells
        Cells of the observation's coarse grid along the workspace's longest axis (default
        20 in 2D of the target grid's 100, 16 in 3D of 32): blocks of ``f = N_max / obs_cells``
        target cells per axis, ``f`` a whole number that divides every axis's cells.
    random_start
        Start each episode at :func:`~ergoprobe.world.scene.random_start` of its seed (the
        starts of ``ergoprobe compare`` and ``reproduce``) instead of the scene's start;
        without sensor noise, seeds then differ in more than the controller's generator.
    render_mode
        ``None`` or ``"rgb_array"`` (the live view's panels as an ``(H, W, 3)`` uint8 image).
    **overrides
        Top-level :class:`~ergoprobe.RunConfig` keys (``noise=0.05``, ``estimator="gp"``, ...).

    Notes
    -----
    Action: ``Box(-u_max, u_max, (n_u,), float64)``, the probe's acceleration held for one
    tick; it is clipped to the box. Observation: a ``Dict`` of float32 arrays,

    - ``state`` ``(n_x,)``: the measured state (position, then velocity);
    - ``points`` ``(k, n)``, ``labels`` ``(k,)`` (1 contact, 0 free, -1 no reading) and
      ``blocked`` ``(k,)`` (1 where the motion was stopped): the latest reading;
    - ``posterior`` :attr:`obs_shape` (``(c,) * n`` in a cubic workspace, ``c = obs_cells``):
      ``P(y=1|x)`` block-averaged onto the coarse grid (0 until both classes have been
      seen); ``target`` :attr:`obs_shape`: the target density ``Phi`` likewise (it
      integrates to 1 over the workspace);
    - ``time`` ``(1,)``: seconds since the reset.

    ``info`` holds the truth and the scores: ``gamma``, ``iou`` (target grid), ``entropy``,
    ``true_state``, ``contact``, ``object``, ``seed``; at the last tick also ``metrics`` and
    ``result`` (the :class:`~ergoprobe.RunResult`, as :func:`ergoprobe.simulate` returns it).
    The reading after the last tick is in the final observation but, as in ``simulate``,
    not given to the estimator.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(
        self,
        scene: str | Path | Scene = "square",
        duration: float | None = None,
        config: RunConfig | Mapping[str, Any] | str | Path | None = None,
        *,
        reward: str = "gamma",
        obs_cells: int | None = None,
        random_start: bool = False,
        render_mode: str | None = None,
        **overrides: Any,
    ):
        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        self.config = _run_config(config, {"duration": duration, **overrides})
        if reward not in REWARDS:
            raise ConfigError(f"unknown reward {reward!r}; allowed: {', '.join(REWARDS)}", key="reward")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ConfigError(f"unknown render mode {render_mode!r}; allowed: rgb_array", key="render_mode")
        self.reward_kind, self.render_mode, self.random_start = reward, render_mode, bool(random_start)
        self.components: Components = build(self.scene, self.config)
        self._pool, self.obs_shape = self._coarse_cells(obs_cells)
        self._true_tg = self._truth_on(self.components.target_grid)
        self.action_space, self.observation_space = self._spaces()
        self.explorer: Explorer | None = None
        self.recorder: Recorder | None = None
        self.episode, self.run_seed, self._view = 0, 0, None
        # BLAS threads as in simulate (config.threads); found once, not at every step
        self._pools = ThreadpoolController()

    # -- construction ----------------------------------------------------------------------
    def _coarse_cells(self, obs_cells: int | None) -> tuple[int, tuple[int, ...]]:
        """The pooling factor and the coarse grid's shape (``obs_cells`` along the longest axis)."""
        shape = self.components.target_grid.shape
        c = obs_cells if obs_cells is not None else (16 if self.scene.dim == 3 else 20)
        f = max(shape) // c if isinstance(c, int) and not isinstance(c, bool) and c >= 1 else 0
        if f < 1 or f * c != max(shape) or any(N % f for N in shape):
            raise ConfigError(
                f"must divide the target grid's {max(shape)} cells into blocks that tile {shape}, got {c!r}",
                key="obs_cells",
            )
        return f, tuple(N // f for N in shape)

    def _truth_on(self, grid: Grid) -> np.ndarray:
        return (self.scene.sdf(grid.points) <= 0).reshape(grid.shape)

    def _spaces(self) -> tuple[spaces.Box, spaces.Dict]:
        comp, n, c = self.components, self.scene.dim, self.obs_shape
        k = comp.world.reset(0).k  # the number of sensing points (the episode seeds it again)
        u_max = float(self.config.settings("esac").u_max)
        action = spaces.Box(-u_max, u_max, (comp.world.n_u,), dtype=np.float64)
        lo, hi = comp.world.bounds[:, 0], comp.world.bounds[:, 1]
        span = hi - lo  # measured positions may stray past the box by their noise

        def box(low: Any, high: Any, shape: tuple[int, ...]) -> spaces.Box:
            return spaces.Box(np.broadcast_to(low, shape).astype(np.float32),
                              np.broadcast_to(high, shape).astype(np.float32), dtype=np.float32)

        obs = spaces.Dict({
            "state": box(-np.inf, np.inf, (comp.dynamics.n_x,)),
            "points": box(lo - span, hi + span, (k, n)),
            "labels": box(-1.0, 1.0, (k,)),
            "blocked": box(0.0, 1.0, (k,)),
            "posterior": box(0.0, 1.0, c),
            "target": box(0.0, np.inf, c),
            "time": box(0.0, np.inf, (1,)),
        })
        return action, obs

    # -- the Gymnasium API -----------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        """Start an episode: ``reset(seed=s)`` is the run :func:`ergoprobe.simulate` makes with
        ``seed=s``; without a seed, the episode's seed is drawn from the environment's generator."""
        super().reset(seed=seed)
        self.run_seed = int(seed) if seed is not None else int(self.np_random.integers(0, 2**31 - 1))
        self.episode += 1
        if self.random_start:  # the same objects from another start: only the world changes
            self.components = build(random_start(self.scene, self.run_seed), self.config)
        self.explorer = self.components.explorer(self.run_seed)
        self.recorder = self.components.recorder(self.explorer)
        self._k, self._wall = 0, 0.0
        with self._pools.limit(limits=self.config.threads, user_api="blas"):
            self._reading = self.components.world.reset(self.run_seed)
            observe_tick(self.explorer, self.recorder, 0, self._reading)
        self._scored_at: tuple[int, int] | None = None
        self._scores()
        return self._observation(), self._info(None)

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        """Hold ``action`` for one tick; ``(observation, reward, terminated, truncated, info)``."""
        if self.explorer is None or self.recorder is None or self._k >= self.config.steps:
            raise RuntimeError("ShapeExploreEnv.step before reset() or after the episode was truncated")
        u = np.clip(np.asarray(action, dtype=float), self.action_space.low, self.action_space.high)
        k, t0 = self._k, time.perf_counter()
        with self._pools.limit(limits=self.config.threads, user_api="blas"):
            self.explorer.commanded(u)
            self._reading = self.components.world.step(u)
            self.recorder.control(k, u, 0.0, (time.perf_counter() - t0) * 1e3)
            self._k = k + 1
            truncated = self._k == self.config.steps
            if not truncated:
                observe_tick(self.explorer, self.recorder, self._k, self._reading)
        self._wall += time.perf_counter() - t0
        before = self._reward_score
        self._scores()
        result = self._finish() if truncated else None
        return self._observation(), before - self._reward_score, False, truncated, self._info(result)

    def render(self) -> np.ndarray | None:
        """The live view's panels as an ``(H, W, 3)`` uint8 image (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array" or self.explorer is None or self.recorder is None:
            return None
        if self._view is None:
            from ergoprobe.plot.live import LiveView

            self._view = LiveView(self.scene)
        self._view.draw(self.explorer, self.recorder, max(self._k - 1, 0) if self._k == self.config.steps else self._k)
        return self._view.rgb()

    def close(self) -> None:
        """Free the render figure (closing twice is harmless)."""
        if self._view is not None:
            self._view.close()
            self._view = None

    # -- internals -------------------------------------------------------------------------
    def _scores(self) -> None:
        """Gamma, IoU and entropy of the current estimate. They change only at estimator
        updates and, for the reported solid, which is moved onto the surface contacts read
        since, at each new surface contact."""
        ex = self.explorer
        key = (len(ex.update_t), len(ex.surface_points))
        if key != self._scored_at:
            self._scored_at = key
            est = ex.estimate()
            self._gamma, self._iou = snapshot_scores(est.mask, self._true_tg, est.grid)
            self._entropy = entropy_bits(est.P if est.fitted else None, est.grid)
        self._reward_score = self._gamma if self.reward_kind == "gamma" else self._entropy

    def _observation(self) -> dict[str, np.ndarray]:
        r, ex, c = self._reading, self.explorer, self._pool
        P = ex.proba if ex.proba is not None else np.zeros(ex.grid.shape)
        f32 = np.float32
        return {
            "state": r.x.astype(f32),
            "points": r.points.astype(f32),
            "labels": r.labels.astype(f32),
            "blocked": r.blocked.astype(f32),
            "posterior": np.clip(block_mean(P, c), 0.0, 1.0).astype(f32),
            "target": np.maximum(block_mean(ex.target, c), 0.0).astype(f32),
            "time": np.array([r.t], dtype=f32),
        }

    def _info(self, result: RunResult | None) -> dict[str, Any]:
        info = self._reading.info
        out: dict[str, Any] = {
            "gamma": self._gamma,
            "iou": self._iou,
            "entropy": self._entropy,
            "true_state": np.array(info.get("x", self._reading.x)),
            "contact": bool(info.get("contact", False)),
            "object": int(info.get("object", -1)),
            "seed": self.run_seed,
        }
        if result is not None:
            out["metrics"], out["result"] = result.metrics, result
        return out

    def _finish(self) -> RunResult:
        """The episode's RunResult, as :func:`ergoprobe.simulate` would return it."""
        return finish_run(self.components, self.recorder, self.run_seed, self._wall)
