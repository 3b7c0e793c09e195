"""An estimator update that runs beside the control loop (``RunConfig.estimator_lag``): the
reported estimates are those of the paper's synchronous loop, the controller steers by each
update ``lag`` ticks later, and the run is the same whatever the thread's timing."""

from __future__ import annotations

import numpy as np
import pytest

from ergoprobe import simulate
from ergoprobe.config import RunConfig
from ergoprobe.errors import ConfigError
from ergoprobe.sim import build
from ergoprobe.world.scene import load_scene


def _pair(lag_s: float):
    """A synchronous and a lagged Explorer over the same components."""
    comp = build(load_scene("circle"), RunConfig(duration=3.0))
    sync = comp.explorer(0)
    lagged = build(load_scene("circle"), RunConfig(duration=3.0, estimator_lag=lag_s)).explorer(0)
    return comp.world, sync, lagged


def test_a_lagged_update_reports_the_same_estimates_and_steers_later() -> None:
    world, sync, lagged = _pair(0.05)
    assert (sync.lag, lagged.lag) == (0, 5)
    reading = world.reset(0)
    phis = []
    for k in range(300):
        sync.observe(reading.without_info())
        lagged.observe(reading.without_info())
        phis.append(sync.phi_k.copy())
        if k >= lagged.lag:  # the lagged controller steers by what the synchronous one had lag ticks ago
            np.testing.assert_array_equal(lagged.phi_k, phis[k - lagged.lag])
        if k % 10 == 3:
            a, b = sync.estimate(), lagged.estimate()
            np.testing.assert_array_equal(a.mask, b.mask)
            assert a.level == b.level
        u = sync.act()
        lagged.commanded(u)
        reading = world.step(u)
    assert sync.estimator.fitted_ and len(lagged.update_ms) == len(sync.update_ms)
    assert any(not np.array_equal(p, phis[0]) for p in phis)  # the target did change


def test_a_lagged_run_is_the_same_run_twice() -> None:
    cfg = RunConfig(duration=4.05, estimator_lag=0.09)  # the last update still runs when the loop ends
    a, b = (simulate(load_scene("triangle"), cfg, seed=3) for _ in range(2))
    for key in ("x", "u", "y", "est_t", "est_mask"):
        np.testing.assert_array_equal(a.arrays[key], b.arrays[key])
    assert a.metrics["iou"] == b.metrics["iou"]
    assert len(a.arrays["est_t"]) == 41  # every update, the last one included


def test_the_lag_is_the_papers_loop_by_default() -> None:
    assert build(load_scene("square"), RunConfig()).explorer(0).lag == 0
    assert build(load_scene("square"), RunConfig(estimator_lag=0.05)).explorer(0).lag == 5


@pytest.mark.parametrize("lag", [0.1, -0.01, "x", True, None])
def test_a_lag_outside_the_update_period_is_a_config_error(lag: object) -> None:
    with pytest.raises(ConfigError, match="estimator_lag"):
        RunConfig(estimator_lag=lag)
