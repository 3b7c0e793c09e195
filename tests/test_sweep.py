"""``ergoprobe sweep`` and the executor: spec checks, the plan, resume, failed rows, Ctrl-C,
a killed local worker, and a Dask cluster with a worker killed mid-sweep giving the local rows."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ergoprobe.cli import main
from ergoprobe.errors import ConfigError
from ergoprobe.executor import ENV_SCHEDULER, NO_HTTP_PORT, ExecutorConfig, run_tasks
from ergoprobe.sweep import (
    is_timing,
    load_spec,
    param_points,
    plan,
    read_results,
    run_sweep,
    spec_from_dict,
    with_settings,
)
from ergoprobe.world.scene import load_scene, random_start
from procs import alive, children, cli, cmdline

#: The "done when" sweep: 2 scenes x 3 values x 2 seeds.
SPEC = {"scenes": ["circle", "square"], "seeds": 2, "duration": 1.0, "grid": {"esac.T": [0.1, 0.2, 0.5]}}


def _write(tmp_path: Path, spec: dict, name: str = "spec.yaml") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(spec))  # JSON is YAML
    return p


def _metric_rows(out: Path) -> list[dict[str, str]]:
    """results.csv without its wall-clock columns."""
    return [{k: v for k, v in r.items() if not is_timing(k)} for r in read_results(out)]


# -- the spec -------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("change", "key", "words"),
    [
        ({"colour": 1}, "colour", "unknown key; allowed: scenes"),
        ({"grid": {"esac.TT": [1]}}, "grid.esac.TT", "esac has: q, R, T"),
        ({"grid": {"esac": [1]}}, "grid.esac", "is a table"),
        ({"grid": {"nope": [1]}}, "grid.nope", "unknown setting; allowed: duration"),
        ({"grid": {"K": []}}, "grid.K", "non-empty list"),
        ({"random": {"svm.C": {"low": 1, "high": 10}}}, "samples", "with random"),
        ({"random": {"svm.C": {"low": 0, "high": 10, "log": True}}, "samples": 2}, "random.svm.C", "low must be > 0"),
        ({"samples": 3}, "samples", "needs random"),
        ({"seeds": [1, 1]}, "seeds", "distinct"),
        ({"scenes": ["nowhere"]}, "scenes", "unknown scene 'nowhere'"),
        ({"base": {"K": 1}}, "K", "must be >= 2"),
    ],
)
def test_bad_specs_are_one_line_errors_naming_the_key(change, key, words):
    with pytest.raises(ConfigError) as e:
        spec_from_dict({**SPEC, **change}, source="s.yaml")
    assert e.value.source.startswith("s.yaml") and f"'{key}'" in str(e.value) and words in str(e.value)


def test_bad_spec_on_the_command_line_exits_2(tmp_path, capsys):
    p = _write(tmp_path, {**SPEC, "grid": {"svm.sigmaa": [0.1]}})
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "'grid.svm.sigmaa': unknown setting" in err
    assert main(["sweep", str(p), "--scheduler", "8786"]) == 2
    assert "'--scheduler': must be tcp://HOST:PORT or local:N" in capsys.readouterr().err


def test_plan_is_the_product_and_random_draws_are_stable_and_in_range():
    spec = spec_from_dict(
        {
            "scenes": ["circle", "triangle"],
            "seeds": [3, 7],
            "grid": {"esac.T": [0.1, 0.2], "estimator": ["svm", "gp"]},
            "random": {"svm.C": {"low": 1, "high": 100, "log": True}, "noise": {"low": 0.0, "high": 0.1}},
            "samples": 5,
        }
    )
    points = param_points(spec)
    assert len(points) == 2 * 2 * 5
    c = np.array([p["svm.C"] for p in points])
    assert np.all((c >= 1) & (c <= 100)) and all(0 <= p["noise"] <= 0.1 for p in points)
    more = param_points(spec_from_dict({**spec.to_dict(), "samples": 8}))
    assert more[:5] == points[:5]  # more samples keep the first draws of the first grid point
    runs = plan(spec)
    assert len(runs) == 2 * 20 * 2 and len({r.run_id for r in runs}) == len(runs)
    r = runs[0]
    assert r.identity["run"]["esac"]["T"] == 0.1 and r.identity["run"]["svm"]["C"] == points[0]["svm.C"]
    # seed s starts where reproduce's seed s starts
    np.testing.assert_array_equal(r.identity["scene"]["start"], random_start(load_scene("circle"), 3).start)


def test_with_settings_sets_dotted_keys_and_keeps_presets():
    base = {"sensing": "robot", "esac": {"q": 2.0}}
    got = with_settings(base, {"esac.T": 0.3, "sensing.jitter": 0.01, "K": 12})
    assert got == {"sensing": {"preset": "robot", "jitter": 0.01}, "esac": {"q": 2.0, "T": 0.3}, "K": 12}
    assert base == {"sensing": "robot", "esac": {"q": 2.0}}


# -- the sweep, locally -------------------------------------------------------------------------------
def test_sweep_rows_resume_growth_failures_and_refusal(tmp_path, capsys):
    p = _write(tmp_path, SPEC)
    out = tmp_path / "o"
    assert main(["sweep", str(p), "--out", str(out), "--jobs", "2", "--quiet"]) == 0
    assert "12 runs on 2 local processes: 12 run now, 0 already done, 0 failed" in capsys.readouterr().out
    rows = read_results(out)
    assert list(rows[0])[:4] == ["run_id", "scene", "seed", "esac.T"] and list(rows[0])[-2:] == ["status", "error"]
    assert [(r["scene"], r["esac.T"], r["seed"]) for r in rows[:4]] == [
        ("circle", "0.1", "0"),
        ("circle", "0.1", "1"),
        ("circle", "0.2", "0"),
        ("circle", "0.2", "1"),
    ]
    assert len({r["run_id"] for r in rows}) == 12 and all(r["status"] == "ok" for r in rows)
    for r in rows:  # each row is its run's metrics.json, exactly
        m = json.loads((out / "runs" / r["run_id"] / "metrics.json").read_text())
        assert float(r["iou"]) == m["iou"] and int(r["n_contacts"]) == m["n_contacts"]
        assert not (out / "runs" / r["run_id"] / "result.npz").exists()
    assert (out / "sweep.png").stat().st_size > 10_000
    # a run in this process is the run in a worker process, bit for bit
    one = tmp_path / "one"
    spec1 = load_spec(_write(tmp_path, {**SPEC, "scenes": ["square"], "grid": {"esac.T": [0.2]}}, "one.yaml"))
    run_sweep(spec1, one, ExecutorConfig(jobs=1), keep_arrays=True, progress=False, figure=False)
    (r1,) = [r for r in _metric_rows(one) if r["seed"] == "0"]
    assert r1 in _metric_rows(out) and (one / "runs" / r1["run_id"] / "result.npz").exists()

    # resume: nothing runs, nothing is rewritten
    marker = out / "runs" / rows[0]["run_id"] / "run.json"
    mtime = marker.stat().st_mtime_ns
    assert main(["sweep", str(p), "--out", str(out), "--quiet"]) == 0
    assert "0 run now, 12 already done" in capsys.readouterr().out and marker.stat().st_mtime_ns == mtime
    # a grown spec runs only its new runs; a value that raises is a failed row, the others go on
    grown = _write(tmp_path, {**SPEC, "grid": {"esac.T": [0.1, 0.2, 0.5, -1.0]}})
    assert main(["sweep", str(grown), "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "16 runs on" in text and "4 run now, 12 already done, 4 failed" in text
    rows2 = read_results(out)
    bad = [r for r in rows2 if r["status"] == "failed"]
    assert len(rows2) == 16 and len(bad) == 4 and {r["esac.T"] for r in bad} == {"-1.0"}
    assert all("'esac.T': must be > 0" in r["error"] and r["iou"] == "" for r in bad)
    assert [r for r in rows2 if r["status"] == "ok"] == rows
    # a different spec is refused in one line
    other = _write(tmp_path, {**SPEC, "duration": 0.7}, "other.yaml")
    assert main(["sweep", str(other), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "sweep.json: holds a sweep of a different spec (duration differs" in err
    # the figure is redrawn from the directory
    (out / "sweep.png").unlink()
    assert main(["sweep", str(out), "--plot"]) == 0 and (out / "sweep.png").exists()


def _cli(args: list[str], env: dict | None = None) -> subprocess.Popen:
    return cli(args, env)


def _wait_for_runs(out: Path, n: int, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while len(list(out.glob("runs/*/run.json"))) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout
        time.sleep(0.05)


def test_ctrl_c_stops_the_workers_and_a_rerun_resumes(tmp_path):
    p = _write(tmp_path, {**SPEC, "seeds": 3, "duration": 2.0})
    out = tmp_path / "o"
    proc = _cli(["sweep", str(p), "--out", str(out), "--jobs", "2", "--quiet"])
    _wait_for_runs(out, 1, proc)
    workers = children(proc.pid)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err.decode()
    t0 = time.monotonic()
    while alive(workers) and time.monotonic() - t0 < 10:  # the resource tracker exits on its own
        time.sleep(0.1)
    assert workers and not alive(workers), [cmdline(p) for p in alive(workers)]
    done = read_results(out)
    assert 1 <= len(done) < 18 and len({r["run_id"] for r in done}) == len(done)
    res = run_sweep(load_spec(p), out, ExecutorConfig(jobs=2), progress=False, figure=False)
    assert res.n_run == 18 - len(done)  # only the runs not finished before Ctrl-C
    assert len(res.rows) == 18 and len({r["run_id"] for r in res.rows}) == 18


def _die_once(marker: str) -> str:
    """A task that kills its own worker process the first time it runs."""
    m = Path(marker)
    if not m.exists():
        m.write_text("died")
        os.kill(os.getpid(), signal.SIGKILL)
    return m.name


def test_a_killed_local_worker_loses_nothing(tmp_path):
    items = [str(tmp_path / f"task-{i}") for i in range(4)]
    got: dict[int, str] = {}
    run_tasks(_die_once, items, ExecutorConfig(jobs=2), lambda i, r: got.__setitem__(i, r), progress=False)
    assert got == {i: f"task-{i}" for i in range(4)}


def test_a_task_that_raises_is_reported_or_raised():
    errors: dict[int, str] = {}
    run_tasks(
        int, ["1", "x", "3"], ExecutorConfig(jobs=1), lambda i, r: None, lambda i, e: errors.__setitem__(i, str(e))
    )
    assert list(errors) == [1] and "invalid literal" in errors[1]
    with pytest.raises(ValueError, match="invalid literal"):
        run_tasks(int, ["1", "x"], ExecutorConfig(jobs=2), lambda i, r: None, progress=False)


def test_the_scheduler_setting(monkeypatch):
    monkeypatch.delenv(ENV_SCHEDULER, raising=False)
    assert ExecutorConfig(jobs=2).describe() == "2 local processes"
    monkeypatch.setenv(ENV_SCHEDULER, "tcp://10.0.0.1:8786")
    assert ExecutorConfig(jobs=2).describe() == "the Dask cluster at tcp://10.0.0.1:8786"
    assert ExecutorConfig(scheduler="local:3").describe() == "a Dask LocalCluster of 3 workers"
    monkeypatch.setenv(ENV_SCHEDULER, "nonsense")
    with pytest.raises(ConfigError, match="ERGOPROBE_SCHEDULER"):
        ExecutorConfig().resolved()
    for bad in ("local:0", "local:x", "host:8786", "tcp://"):
        with pytest.raises(ConfigError):
            ExecutorConfig(scheduler=bad)


# -- Dask ---------------------------------------------------------------------------------------------
def test_dask_cluster_with_a_worker_killed_mid_sweep_gives_the_local_rows(tmp_path):
    """A real scheduler and two worker processes on 127.0.0.1; one worker is killed (SIGKILL)
    while it runs a task; the rows equal the local executor's, bit for bit."""
    distributed = pytest.importorskip("distributed")
    p = _write(tmp_path, SPEC)
    local = tmp_path / "local"
    run_sweep(load_spec(p), local, ExecutorConfig(jobs=2), progress=False, figure=False)

    import logging

    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None, scheduler_kwargs=NO_HTTP_PORT, silence_logs=logging.CRITICAL,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):  # fmt: skip
        out = tmp_path / "dask"
        proc = _cli(["sweep", str(p), "--out", str(out), "--quiet"], env={ENV_SCHEDULER: cluster.scheduler_address})
        _wait_for_runs(out, 1, proc)
        killed = None
        t0 = time.monotonic()
        while killed is None and time.monotonic() - t0 < 60:
            busy = [a for a, keys in client.processing().items() if keys]
            for nanny in cluster.workers.values():
                if nanny.worker_address in busy:
                    killed = client.processing()[nanny.worker_address]
                    os.kill(nanny.process.process.pid, signal.SIGKILL)
                    break
            time.sleep(0.01)
        stdout, err = proc.communicate(timeout=180)
        assert proc.returncode == 0, err.decode()
        _reproduce_and_compare_on(cluster.scheduler_address, tmp_path)
    assert killed, "no worker was running a task"
    assert "12 runs on the Dask cluster at tcp://127.0.0.1" in stdout.decode()
    rows = read_results(out)
    assert len(rows) == 12 and len({r["run_id"] for r in rows}) == 12
    assert _metric_rows(out) == _metric_rows(local)


def test_without_dask_the_scheduler_is_a_one_line_install_hint(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(ConfigError, match=r"pip install 'ergoprobe\[cluster\]'"):
        run_tasks(int, ["1"], ExecutorConfig(scheduler="local:1"), lambda i, r: None, progress=False)


def test_the_documented_study_spec_loads():
    spec = load_spec(Path(__file__).resolve().parents[1] / "docs" / "studies" / "T_sigma.yaml")
    assert spec.params == ("esac.T", "svm.sigma") and len(plan(spec)) == 3 * 9 * 2


def _reproduce_and_compare_on(address: str, tmp_path: Path) -> None:
    """``reproduce``'s runs and ``compare``'s trials on the cluster equal those of local processes."""
    import ergoprobe as ep
    from ergoprobe.experiments.compare import CompareConfig
    from ergoprobe.experiments.compare import run as run_compare
    from ergoprobe.experiments.runs import RunSpec, execute
    from ergoprobe.record import RunResult

    spec = RunSpec("circle-rs", random_start(ep.load_scene("circle"), 1), ep.RunConfig(duration=0.5), 1)
    assert execute([spec], tmp_path / "rd", ExecutorConfig(scheduler=address), verbose=False)["simulated"] == 1
    execute([spec], tmp_path / "rl", 1, verbose=False)
    a, b = (RunResult.load(tmp_path / d / spec.key) for d in ("rd", "rl"))
    np.testing.assert_array_equal(a.arrays["x"], b.arrays["x"])
    base = {"scene": "multi", "trials": 1, "duration": 0.5, "controllers": ("esac", "random"), "progress": False}
    run_compare(CompareConfig(**base, scheduler=address, out=tmp_path / "cd"), figure=False)
    run_compare(CompareConfig(**base, jobs=1, out=tmp_path / "cl"), figure=False)
    assert (tmp_path / "cd" / "trials.csv").read_text() == (tmp_path / "cl" / "trials.csv").read_text()
