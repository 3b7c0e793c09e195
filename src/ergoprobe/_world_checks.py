"""Conformance checks of worlds and controllers (after Gymnasium's ``check_env``), exported
by :mod:`ergoprobe.testing`: a new World or Controller gets shape, dtype, seeding, limit and
truth-separation checks for free. Each failure is an :class:`AssertionError` naming the
component and the broken rule.

Depends on :mod:`ergoprobe.explorer` and :mod:`ergoprobe.worlds`.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import numpy as np

from ergoprobe.control.base import Controller
from ergoprobe.worlds.base import Reading, World


def _fail(kind: str, name: str, message: str) -> None:
    raise AssertionError(f"check_{kind}({name}): {message}")


def _controls(world: World, steps: int, scale: float, seed: int = 12345) -> np.ndarray:
    """A fixed pseudo-random control sequence ``(steps, n_u)`` in ``[-scale, scale]``."""
    return np.random.default_rng(seed).uniform(-scale, scale, (steps, world.n_u))


def _check_attributes(world: World, name: str) -> None:
    b = np.asarray(getattr(world, "bounds", None), dtype=float)
    dim = getattr(world, "dim", None)
    if dim not in (2, 3) or b.shape != (dim, 2) or not np.all(np.isfinite(b)) or np.any(b[:, 1] <= b[:, 0]):
        _fail("world", name, f"needs dim in (2, 3) and finite (dim, 2) bounds with low < high, got {dim}, {b}")
    dt = getattr(world, "dt", None)
    if not (isinstance(dt, float | int) and np.isfinite(dt) and dt > 0):
        _fail("world", name, f"dt must be a positive number, got {dt!r}")
    dyn = getattr(world, "dynamics", None)
    if dyn is None or getattr(dyn, "n_u", None) != world.n_u:
        _fail("world", name, "needs a dynamics model whose n_u equals the world's n_u")


def _check_reading(r: Any, world: World, name: str, where: str, k: int | None = None) -> None:
    if not isinstance(r, Reading):
        _fail("world", name, f"{where} returned {type(r).__name__}, not a Reading")
    n = world.dim
    if r.points.ndim != 2 or r.points.shape[1] != n or (k is not None and r.points.shape[0] != k):
        _fail("world", name, f"{where}: points has shape {r.points.shape}, expected ({k or 'k'}, {n})")
    if r.x.shape != (world.dynamics.n_x,):
        _fail("world", name, f"{where}: x has shape {r.x.shape}, expected ({world.dynamics.n_x},)")
    if not isinstance(r.info, Mapping):
        _fail("world", name, f"{where}: info must be a mapping")


def _same(a: Reading, b: Reading) -> bool:
    def eq(u: Any, v: Any) -> bool:
        return (u is None and v is None) or (u is not None and v is not None and np.array_equal(u, v))

    return a.t == b.t and all(eq(getattr(a, f), getattr(b, f)) for f in ("x", "points", "labels", "blocked", "normal"))


def _episode(world: World, seed: int, controls: np.ndarray) -> list[Reading]:
    out = [world.reset(seed)]
    for u in controls:
        out.append(world.step(u))
    return out


def check_world(world: World, seed: int = 0, steps: int = 200, scale: float = 1.0) -> None:
    """Check that ``world`` keeps the :class:`~ergoprobe.worlds.base.World` contract.

    Rules: attributes (``bounds`` ``(dim, 2)``, ``dim``, ``n_u``, ``dt``, ``dynamics``);
    every reading a :class:`Reading` (which validates its own arrays) with ``(k, dim)``
    points and the ``(n_x,)`` state, ``k`` constant; time increasing, by ``dt`` (median); measured points inside
    the bounds (within 0.1 of the box, for odometry noise); the same seed and controls give
    the same readings; a non-finite or wrongly shaped control is a :class:`ValueError`; and an
    :class:`~ergoprobe.explorer.Explorer` acts the same whether or not it is handed ``info``.

    Parameters
    ----------
    world
        The world under test (it is reset several times).
    seed
        Seed of the episodes.
    steps
        Controls per episode (fewer if the world ends sooner, as a replayed log does).
    scale
        Controls are uniform in ``[-scale, scale]``.
    """
    name = type(world).__name__
    _check_attributes(world, name)
    steps = min(steps, len(world) - 1) if hasattr(world, "__len__") else steps
    U = _controls(world, steps, scale)
    first = _episode(world, seed, U)
    k = first[0].k
    lo, hi = world.bounds[:, 0] - 0.1, world.bounds[:, 1] + 0.1
    for i, r in enumerate(first):
        _check_reading(r, world, name, "reset" if i == 0 else f"step {i}", k)
        if np.any(r.points < lo) or np.any(r.points > hi):
            _fail("world", name, f"step {i}: a measured point {r.points.tolist()} lies far outside the bounds")
        if i and not r.t > first[i - 1].t:
            _fail("world", name, f"step {i}: time did not advance ({first[i - 1].t} -> {r.t})")
    dts = np.diff([r.t for r in first])
    if len(dts) and not np.isclose(np.median(dts), world.dt, rtol=1e-2):
        _fail("world", name, f"readings come every {np.median(dts):.6g} s (median), not every dt = {world.dt}")
    again = _episode(world, seed, U)
    for i, (a, b) in enumerate(zip(first, again, strict=True)):
        if not _same(a, b):
            _fail("world", name, f"the same seed and controls gave a different reading at step {i}")
    world.reset(seed)
    for bad in (np.full(world.n_u, np.nan), np.full(world.n_u, np.inf), np.zeros(world.n_u + 1)):
        try:
            world.step(bad)
        except ValueError:
            continue
        _fail("world", name, f"step({bad}) did not raise ValueError")
    _check_truth_separation(world, seed, min(steps, 150), name)


def _check_truth_separation(world: World, seed: int, steps: int, name: str) -> None:
    """An Explorer driven by the readings with and without ``info`` acts identically."""
    from ergoprobe.explorer import Explorer

    runs = []
    for strip in (False, True):
        ex = Explorer(world.bounds, dynamics=world.dynamics, dt=world.dt, seed=seed)
        r, us = world.reset(seed), []
        for _ in range(steps):
            ex.observe(r.without_info() if strip else r)
            us.append(ex.act())
            r = world.step(np.zeros(world.n_u) if hasattr(world, "__len__") else us[-1])
        runs.append(np.array(us))
    if not np.array_equal(*runs):
        _fail("world", name, "the Explorer acted differently when info was removed: it must never need the truth")


def _limit(controller: Controller) -> tuple[float | None, str]:
    cfg = getattr(controller, "config", None)
    u_max = getattr(controller, "u_max", None) or getattr(cfg, "u_max", None)
    saturation = getattr(controller, "saturation", None) or getattr(cfg, "saturation", "norm")
    return u_max, saturation


def check_controller(
    controller: Controller,
    world: World,
    seed: int = 0,
    steps: int = 300,
    u_max: float | None = None,
    saturation: str | None = None,
) -> None:
    """Check that ``controller`` keeps the :class:`~ergoprobe.control.base.Controller` contract
    in closed loop with ``world`` (through an :class:`~ergoprobe.explorer.Explorer`).

    Rules: ``reset(rng)`` then ``act(obs)`` gives a finite ``(n_u,)`` control; the actuator
    limit ``u_max`` holds (``|u| <= u_max`` for ``"norm"`` saturation, each component for
    ``"box"``; read from the controller or its ``config`` when not given); the same seed gives
    the same controls; the observation (memory, ``phi_k``, target) is left unchanged.

    Parameters
    ----------
    controller
        The controller under test (copied, never changed).
    world
        A world to run it in (reset with ``seed``).
    seed, steps
        The episode.
    u_max, saturation
        The actuator limits to check; from the controller when ``None``.
    """
    from ergoprobe.explorer import Explorer

    name = type(controller).__name__
    own_max, own_sat = _limit(controller)
    u_max, saturation = u_max or own_max, saturation or own_sat
    runs = []
    for _ in range(2):
        ctrl = copy.deepcopy(controller)
        ex = Explorer(world.bounds, dynamics=world.dynamics, controller=ctrl, dt=world.dt, seed=seed)
        r, us = world.reset(seed), []
        for i in range(steps):
            ex.observe(r)
            u = np.asarray(ctrl.act(ex.observation()), dtype=float)
            if u.shape != (world.n_u,) or not np.all(np.isfinite(u)):
                _fail("controller", name, f"step {i}: act returned {u}, expected a finite ({world.n_u},) control")
            size = float(np.linalg.norm(u)) if saturation == "norm" else float(np.max(np.abs(u)))
            if u_max is not None and size > u_max * (1 + 1e-9):
                _fail("controller", name, f"step {i}: |u| = {size:.6g} exceeds u_max = {u_max} ({saturation})")
            us.append(u)
            r = world.step(u)
        runs.append(np.array(us))
    if not np.array_equal(*runs):
        _fail("controller", name, "the same seed gave different controls")
    obs = ex.observation()
    S, t, phi_k, target = obs.memory.S.copy(), obs.memory.t, obs.phi_k.copy(), obs.target.copy()
    ctrl.act(obs)
    if not (np.array_equal(S, obs.memory.S) and t == obs.memory.t and np.array_equal(phi_k, obs.phi_k)):
        _fail("controller", name, "act changed the observation's memory or phi_k (they are read only)")
    if not np.array_equal(target, obs.target):
        _fail("controller", name, "act changed the observation's target (it is read only)")
