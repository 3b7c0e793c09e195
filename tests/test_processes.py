"""Real command-line processes under signals: Ctrl-C acts within a second even inside a long
estimator update, and no worker of a sweep outlives its parent killed with SIGKILL
(local processes and a Dask LocalCluster). Linux only: the helpers read ``/proc``."""

from __future__ import annotations

import contextlib
import json
import signal
import sys
import time

import pytest

from procs import alive, children, cli, cmdline, python, wait_until

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")

#: The run of the Ctrl-C test: its third estimator update is one long BLAS call (a 4000 x
#: 4000 matrix product, seconds on one thread), made where the update is made.
SLOW_RUN = """
import sys
import numpy as np
from ergoprobe.cli import main
from ergoprobe.estimate import FastSVM

fit, calls = FastSVM.partial_fit, []

def slow_partial_fit(self, X, y):
    calls.append(1)
    if len(calls) == 3:
        a = np.ones((4000, 4000))
        print("long update", flush=True)
        a @ a
        print("long update done", flush=True)
    return fit(self, X, y)

FastSVM.partial_fit = slow_partial_fit
sys.exit(main(sys.argv[1:]))
"""


def test_ctrl_c_inside_a_long_update_exits_130_within_a_second(tmp_path):
    script = tmp_path / "slow_run.py"
    script.write_text(SLOW_RUN)
    proc = python([str(script), "run", "square", "--duration", "5", "--out", str(tmp_path / "o"), "--quiet"])
    try:
        assert proc.stdout.readline().decode().strip() == "long update", proc.stderr.read()
        time.sleep(0.3)  # well inside the product
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        out, err = proc.communicate(timeout=30)
        waited = time.monotonic() - t0
    finally:
        proc.kill()
    assert proc.returncode == 130, err.decode()
    assert waited < 1.5, f"exited {waited:.1f} s after Ctrl-C"
    assert b"long update done" not in out  # it did not wait for the product
    assert err.decode().strip().splitlines()[-1] == "ergoprobe: interrupted"


def _sweep(tmp_path, executor: list[str]):
    """A sweep of 8 runs of 20 s (minutes in all) started with ``executor``'s flags."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(json.dumps({"scenes": ["circle", "square"], "seeds": 2, "duration": 20.0, "grid": {"K": [6, 8]}}))
    return cli(["sweep", str(spec), "--out", str(tmp_path / "out"), "--quiet", *executor])


def _workers(pid: int) -> list[int]:
    """The worker processes under ``pid`` (spawned by multiprocessing: the local pool's and
    the Dask workers; not the resource tracker)."""
    return [p for p in children(pid) if "spawn_main" in cmdline(p)]


@pytest.mark.parametrize(
    ("executor", "n_workers"),
    [(["--jobs", "2"], 2), (["--scheduler", "local:2"], 2)],  # Dask: the nannies run in the parent
    ids=["jobs", "dask"],
)
def test_no_worker_outlives_a_killed_sweep(tmp_path, executor, n_workers):
    if executor[0] == "--scheduler":
        pytest.importorskip("distributed")
    proc = _sweep(tmp_path, executor)
    workers: list[int] = []
    try:
        assert wait_until(lambda: len(_workers(proc.pid)) >= n_workers or proc.poll() is not None, 120)
        assert proc.poll() is None, proc.communicate()
        time.sleep(1.0)  # the workers are inside their first runs
        workers = children(proc.pid)  # the resource tracker too: it must go as well
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        gone = wait_until(lambda: not alive(workers), 10)
        left = [f"{p}: {cmdline(p)}" for p in alive(workers)]
    finally:
        for p in alive(workers or children(proc.pid)):
            signal_kill(p)
        proc.kill()
    assert gone, left


def signal_kill(pid: int) -> None:
    """SIGKILL ``pid`` if it still exists (what a failed test leaves is not left running)."""
    import os

    with contextlib.suppress(ProcessLookupError):  # gone already: nothing to kill
        os.kill(pid, signal.SIGKILL)
