"""Throughput of ``ergoprobe sweep`` on local processes and on Dask workers, in one run.

A 40-run sweep of 5 s runs (2 scenes x 5 values of ``esac.T`` x 4 seeds) runs with
``--jobs 2`` (two local worker processes) and on a Dask cluster of two one-thread worker
processes on this machine, each into a fresh directory; runs per minute are counted from the
start of the sweep to its last row. The Dask cluster is started before its timed sweep, as a
running cluster would be (its start is reported apart), and ``local:2``, which starts and
stops its own cluster inside the sweep, is timed too. With ``--repeats R`` the modes
alternate R times; the table gives the median. Writes a table and JSON.

On a shared machine the load of other programs moves a sweep's wall time by tens of per cent
between two sweeps, so the table also gives each mode's efficiency: the time the runs spent
in their closed loops (the sum of ``wall_time_s``) over the workers' wall time (sweep wall x
workers). Other load slows the loops and the sweep alike, so the ratio of two modes'
efficiencies measures the executor's own overhead.

    python benchmarks/sweep.py                       # about 3 minutes on an idle 2-core machine
    python benchmarks/sweep.py --repeats 2 --json sweep_bench.json
"""

from __future__ import annotations

import argparse
import logging
import statistics
import sys
import tempfile
import time
from pathlib import Path

from ergoprobe.executor import NO_HTTP_PORT, ExecutorConfig
from ergoprobe.record import atomic_write_json
from ergoprobe.sweep import SweepSpec, is_timing, read_results, run_sweep, spec_from_dict

SPEC = {"scenes": ["circle", "square"], "seeds": 4, "duration": 5.0, "grid": {"esac.T": [0.1, 0.15, 0.2, 0.3, 0.4]}}


def timed(spec: SweepSpec, out: Path, ex: ExecutorConfig) -> tuple[float, float]:
    """Wall seconds of one sweep into ``out`` (no figure) and the sum of its runs' loop times."""
    t0 = time.perf_counter()
    res = run_sweep(spec, out, ex, progress=False, figure=False)
    wall = time.perf_counter() - t0
    if res.n_run != len(res.rows) or res.n_failed:
        raise RuntimeError(f"{out}: {res.n_run} of {len(res.rows)} runs simulated, {res.n_failed} failed")
    return wall, sum(r["metrics"]["wall_time_s"] for r in res.rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path, default=Path("sweep_bench.json"))
    ap.add_argument("--modes", default="local,dask,dask_local_n", help="comma-separated subset of the three modes")
    a = ap.parse_args(argv)
    if "local" not in a.modes.split(","):
        ap.error("--modes must include local (the reference)")
    import distributed

    spec = spec_from_dict(SPEC, source="benchmarks/sweep.py")
    n = len(SPEC["scenes"]) * SPEC["seeds"] * len(SPEC["grid"]["esac.T"])
    walls: dict[str, list[float]] = {k: [] for k in ("local", "dask", "dask_local_n") if k in a.modes.split(",")}
    loops: dict[str, list[float]] = {k: [] for k in walls}
    t_start = time.perf_counter()
    cluster = distributed.LocalCluster(
        n_workers=a.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address=None, scheduler_kwargs=NO_HTTP_PORT, silence_logs=logging.ERROR,
    )  # fmt: skip
    cluster_start_s = time.perf_counter() - t_start
    with tempfile.TemporaryDirectory() as tmp, cluster:
        for r in range(a.repeats):
            modes = {
                "local": ExecutorConfig(jobs=a.workers),
                "dask": ExecutorConfig(scheduler=cluster.scheduler_address),
                "dask_local_n": ExecutorConfig(scheduler=f"local:{a.workers}"),
            }
            for name, ex in [(k, v) for k, v in modes.items() if k in a.modes.split(",")]:
                wall, loop = timed(spec, Path(tmp) / f"{name}-{r}", ex)
                walls[name].append(wall)
                loops[name].append(loop)
                print(f"  {name} #{r}: {wall:.1f} s, efficiency {loop / (wall * a.workers):.3f}", file=sys.stderr)
                part = {"partial": True, "wall_s": walls, "loop_s": loops, "dask_cluster_start_s": cluster_start_s}
                atomic_write_json(a.json, part)
        same = all(
            [{k: v for k, v in row.items() if not is_timing(k)} for row in read_results(Path(tmp) / f"{m}-0")]
            == [{k: v for k, v in row.items() if not is_timing(k)} for row in read_results(Path(tmp) / "local-0")]
            for m in walls
        )
    med = {k: statistics.median(v) for k, v in walls.items()}
    rpm = {k: 60.0 * n / v for k, v in med.items()}
    others = [k for k in walls if k != "local"]  # "local" is always measured: the reference
    overhead = {k: 1.0 - rpm[k] / rpm["local"] for k in others}
    eff = {k: statistics.median(lp / (w * a.workers) for lp, w in zip(loops[k], walls[k], strict=True)) for k in walls}
    eff_overhead = {k: 1.0 - eff[k] / eff["local"] for k in others}
    res = {
        "runs": n,
        "run_duration_s": SPEC["duration"],
        "workers": a.workers,
        "repeats": a.repeats,
        "wall_s": walls,
        "runs_per_minute": rpm,
        "dask_overhead": overhead,
        "loop_s": loops,
        "efficiency": eff,
        "dask_overhead_by_efficiency": eff_overhead,
        "dask_cluster_start_s": cluster_start_s,
        "rows_equal": same,
        "command": " ".join(["python benchmarks/sweep.py", *(argv if argv is not None else sys.argv[1:])]),
    }
    atomic_write_json(a.json, res)
    print(
        f"| executor ({a.workers} workers) | median wall, s | runs / minute | throughput loss vs local | "
        "efficiency | overhead by efficiency |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    labels = {"local": "local processes (--jobs)", "dask": "Dask, running cluster", "dask_local_n": "Dask local:N"}
    for k, label in [(k, v) for k, v in labels.items() if k in walls]:
        ov = "-" if k == "local" else f"{100 * overhead[k]:+.1f} %"
        oe = "-" if k == "local" else f"{100 * eff_overhead[k]:+.1f} %"
        print(f"| {label} | {med[k]:.1f} | {rpm[k]:.1f} | {ov} | {eff[k]:.3f} | {oe} |")
    print(f"\n{n} runs of {SPEC['duration']:g} s; Dask cluster start {cluster_start_s:.1f} s; rows equal: {same}")
    print(f"wrote {a.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
