"""Fixed-lag smoothing of the sample positions: exact on a piecewise-linear path with its
knots at the blocked readings, jitter divided by about sqrt(2h + 1), off without jitter."""

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe.explorer import Explorer
from ergoprobe.smoothing import PositionSmoother, jitter_factor, smoothed_at
from ergoprobe.worlds.base import Reading


def _reading(t: float, p: np.ndarray, blocked: bool = False, label: int = 0) -> Reading:
    return Reading(t, np.r_[p, 0.0, 0.0], p[None], np.array([label], np.int8), np.array([blocked]))


def _bounce_path(n: int, kinks: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """``(n, 2)`` positions of a path whose velocity changes only at ``kinks``, and the flags."""
    rng = np.random.default_rng(3)
    v = rng.normal(0.0, 0.01, 2)
    p, out = np.array([0.5, 0.5]), []
    for j in range(n):
        if j in kinks:
            v = rng.normal(0.0, 0.01, 2)
        out.append(p.copy())
        p = p + v
    blocked = np.zeros(n, bool)
    blocked[list(kinks)] = True
    # the velocity changes after the kink's position: the kink is where the motion stopped
    return np.array(out), blocked


@pytest.mark.parametrize("half", [2, 5])
def test_a_piecewise_linear_path_with_knots_at_the_blocked_readings_is_kept(half):
    """No jitter, bounces at blocked readings: every smoothed position is the true one,
    at the start of the run (one-sided windows) as well."""
    P, blocked = _bounce_path(60, (7, 8, 20, 33, 34, 35, 50))
    sm = PositionSmoother(half)
    out = []
    for j in range(len(P)):
        got = sm.push((_reading(0.01 * j, P[j], bool(blocked[j])), None))
        if j < half:
            assert got is None
        else:
            out.append(got[0])
    assert len(out) == len(P) - half
    for j, r in enumerate(out):
        np.testing.assert_allclose(r.points[0], P[j], atol=1e-12)
        assert r.t == pytest.approx(0.01 * j) and bool(r.blocked[0]) == blocked[j]


def test_jitter_is_divided_by_about_the_square_root_of_the_window():
    """A straight path with independent jitter: the smoothed error's standard deviation is
    within 10 % of ``jitter_factor(h)`` times the jitter's."""
    rng = np.random.default_rng(0)
    n, half, sd = 4000, 5, 0.02
    true = np.stack([np.linspace(0.1, 0.9, n), np.linspace(0.2, 0.6, n)], 1)
    P = true + rng.normal(0.0, sd, true.shape)
    flat = np.zeros(2 * half + 1, bool)
    rows = range(half, n - half)
    err = np.array([smoothed_at(P[j - half : j + half + 1, None], flat, half)[0] - true[j] for j in rows])
    assert err.std() == pytest.approx(sd * jitter_factor(half), rel=0.1)
    assert jitter_factor(half) == pytest.approx(1 / np.sqrt(11))


@pytest.mark.parametrize("half", [2, 5])
def test_at_a_blocked_reading_the_jitter_factor_is_the_knots(half):
    """A surface contact is a knot of the fit: its smoothed error is ``jitter_factor(h,
    knot=True)`` of the jitter (within 10 %), larger than a free reading's; three blocked
    readings in a row are not smoothed at all."""
    rng = np.random.default_rng(half)
    w, sd = 2 * half + 1, 0.02
    knot = np.zeros(w, bool)
    knot[half] = True
    tau = np.arange(w) - half
    err = []
    for _ in range(4000):
        v1, v2 = rng.normal(0.0, 0.01, 2)
        true = np.where(tau < 0, v1 * tau, v2 * tau)[:, None, None] + 0.5  # a bounce at the centre
        P = true + rng.normal(0.0, sd, true.shape)
        err.append(smoothed_at(P, knot, half)[0, 0] - 0.5)
    assert np.std(err) == pytest.approx(sd * jitter_factor(half, knot=True), rel=0.1)
    assert jitter_factor(half) < jitter_factor(half, knot=True) < 1.0
    slide = np.zeros(w, bool)
    slide[half - 1 : half + 2] = True
    P = rng.normal(0.0, sd, (w, 1, 1))
    np.testing.assert_allclose(smoothed_at(P, slide, half), P[half], atol=1e-12)


def test_the_explorer_smooths_only_where_the_jitter_dominates():
    """Without jitter, or with a drift larger than it (``--sensing robot``), nothing is
    smoothed (the told error and the blocked depth are as before); with it the samples'
    positions are closer to the path and arrive ``h`` late."""
    from ergoprobe.config import config_from_dict

    clean, noisy = ep.RunConfig(), ep.RunConfig(position_noise=0.02)
    assert clean.smoothing_half == 0 and clean.smoothed_sd == clean.position_sd == 0.0
    robot = config_from_dict({"sensing": "robot"}, source="test")
    assert robot.smoothing_half == 0 and robot.smoothed_sd == robot.position_sd > 0
    late = {"position_noise": 0.02, "sensing": {"latency": 3, "compensate_latency": False}}
    assert config_from_dict(late, source="test").smoothing_half == 0  # the knots would be late
    assert noisy.smoothing_half == 5
    assert noisy.smoothed_sd == pytest.approx(0.02 * jitter_factor(5, knot=True))
    assert noisy.replace(position_smoothing=0).smoothed_sd == 0.02
    n = 400
    true = np.stack([np.linspace(0.1, 0.9, n), np.full(n, 0.3)], 1)
    fed = {}
    for cfg in (noisy, noisy.replace(position_smoothing=0)):
        ex = Explorer(np.array([[0.0, 1.0], [0.0, 1.0]]), cfg, controlled=False)
        noise = np.random.default_rng(1).normal(0.0, 0.02, true.shape)
        for j in range(n):
            ex.observe(_reading(0.01 * j, true[j] + noise[j]))
        ex.update()
        fed[cfg.position_smoothing] = ex.training_set()[0]
    assert len(fed[0]) == n and len(fed[5]) == n - 5
    err = {h: float(np.std(X - true[: len(X)])) for h, X in fed.items()}
    assert err[5] < 0.5 * err[0]
