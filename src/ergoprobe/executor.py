"""The one executor behind every batch of runs (``sweep``, ``reproduce``, ``compare``,
``benchmarks/quality.py``): local worker processes by default, or a Dask distributed cluster
(``--scheduler tcp://HOST:PORT``, ``local:N``, or the environment variable ``ERGOPROBE_SCHEDULER``).

A task is a picklable top-level function and its argument; the task returns data and the
caller writes files in this process, so workers need no shared file system and a worker that
dies loses only its running task, which is run again. Dask (the ``cluster`` extra) is
imported only when a scheduler is named.
"""

from __future__ import annotations

import os
import signal
import sys
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from functools import cache
from multiprocessing import get_context
from typing import Any, TypeVar

from ergoprobe.errors import ConfigError

T = TypeVar("T")
R = TypeVar("R")

#: Environment variable naming the scheduler when ``--scheduler`` is not given.
ENV_SCHEDULER = "ERGOPROBE_SCHEDULER"
#: Times in a row the local pool may lose a worker without a task finishing before giving up.
MAX_POOL_BREAKS = 3
INSTALL_HINT = "pip install 'ergoprobe[cluster]'"
#: A LocalCluster's scheduler serves HTTP even without its dashboard: on a free port, not 8787.
NO_HTTP_PORT = {"dashboard_address": ":0"}


def available_cores() -> int:
    """CPU cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class ExecutorConfig:
    """Where the tasks run.

    Attributes
    ----------
    jobs
        Local worker processes (``None``: every core; 1 runs the tasks in this process).
        Ignored when a scheduler is named.
    scheduler
        ``"tcp://HOST:PORT"`` (or any Dask address with ``://``): a running Dask scheduler;
        ``"local:N"``: a ``distributed.LocalCluster`` of ``N`` one-thread worker processes,
        started and stopped here; ``None``: local processes, unless ``ERGOPROBE_SCHEDULER``
        is set when the tasks start.
    """

    jobs: int | None = None
    scheduler: str | None = None

    def __post_init__(self) -> None:
        j = self.jobs
        if j is not None and (isinstance(j, bool) or not isinstance(j, int) or j < 1):
            raise ConfigError(f"must be a whole number >= 1, got {j!r}", key="jobs")
        if self.scheduler is not None:
            check_scheduler(self.scheduler)

    @property
    def n_jobs(self) -> int:
        """Local worker processes."""
        return self.jobs if self.jobs is not None else available_cores()

    def resolved(self) -> ExecutorConfig:
        """This configuration with the scheduler of ``ERGOPROBE_SCHEDULER`` filled in."""
        if self.scheduler is not None:
            return self
        env = os.environ.get(ENV_SCHEDULER, "").strip()
        if not env:
            return self
        try:
            return ExecutorConfig(self.jobs, env)
        except ConfigError as exc:
            raise ConfigError(exc.message, source="environment", key=ENV_SCHEDULER) from None

    def describe(self) -> str:
        """One phrase: where the tasks run."""
        s = self.resolved().scheduler
        if s is None:
            n = self.n_jobs
            return "this process" if n == 1 else f"{n} local processes"
        if s.startswith("local:"):
            return f"a Dask LocalCluster of {s.split(':', 1)[1]} workers"
        return f"the Dask cluster at {s}"


def check_scheduler(text: str) -> str:
    """``text`` if it is ``local:N`` (N >= 1) or an address with ``://``; else a :class:`ConfigError`."""
    if text.startswith("local:"):
        n = text.split(":", 1)[1]
        if n.isdigit() and int(n) >= 1:
            return text
    elif "://" in text and text.split("://", 1)[1]:
        return text
    raise ConfigError(f"must be tcp://HOST:PORT or local:N (N >= 1), got {text!r}", key="scheduler")


def run_tasks(
    fn: Callable[[T], R],
    items: Sequence[T],
    config: ExecutorConfig,
    on_done: Callable[[int, R], None],
    on_error: Callable[[int, BaseException], None] | None = None,
    desc: str = "runs",
    unit: str = "run",
    progress: bool = True,
) -> None:
    """Call ``fn(item)`` for every item where ``config`` says, handing each result to ``on_done``.

    Parameters
    ----------
    fn
        Top-level (picklable) function of one item; it runs with one BLAS thread.
    items
        The tasks' arguments, picklable.
    config
        Local processes or a Dask scheduler.
    on_done
        ``on_done(index, result)``, called in this process as each task finishes (in any
        order): the place to write files.
    on_error
        ``on_error(index, exc)`` for a task that raised or whose workers kept dying; without
        it the first such error stops everything and is raised.
    desc, unit, progress
        The progress bar over finished tasks (``progress=False``: none).

    Raises
    ------
    KeyboardInterrupt
        After stopping the workers: finished tasks were handed over, running ones are lost.
    """
    if not items:
        return
    from tqdm import tqdm

    bar = tqdm(total=len(items), unit=unit, desc=desc, leave=False, mininterval=1.0, disable=not progress)

    def done(i: int, r: Any) -> None:
        on_done(i, r)
        bar.update(1)

    def failed(i: int, exc: BaseException) -> None:
        if on_error is None:
            raise exc
        on_error(i, exc)
        bar.update(1)

    cfg = config.resolved()
    try:
        if cfg.scheduler is not None:
            _run_dask(fn, items, cfg.scheduler, done, failed)
        elif cfg.n_jobs == 1 or len(items) == 1:
            _run_inline(fn, items, done, failed)
        else:
            _run_pool(fn, items, min(cfg.n_jobs, len(items)), done, failed)
    finally:
        bar.close()


def write_line(text: str) -> None:
    """Print ``text`` to stderr without breaking a progress bar."""
    from tqdm import tqdm

    tqdm.write(text, file=sys.stderr)


# -- in this process ----------------------------------------------------------------------------
def _run_inline(fn: Callable, items: Sequence, done: Callable, failed: Callable) -> None:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # as in a worker process: the same bits
        for i, item in enumerate(items):
            try:
                r = fn(item)
            except Exception as exc:
                failed(i, exc)
                continue
            done(i, r)


# -- local worker processes ---------------------------------------------------------------------
def _init_worker() -> None:
    """Worker start: one BLAS thread, Ctrl-C left to the parent, and death with the parent."""
    from threadpoolctl import threadpool_limits

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    threadpool_limits(1)


def _die_with_parent() -> None:
    if not sys.platform.startswith("linux"):  # pragma: no cover
        return
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - no prctl
        return
    if os.getppid() == 1:  # the parent died before prctl took effect
        os._exit(1)


def _run_pool(fn: Callable, items: Sequence, jobs: int, done: Callable, failed: Callable) -> None:
    """Spawned worker processes; a pool broken by a dead worker is started again for the
    tasks not finished, up to :data:`MAX_POOL_BREAKS` times in a row without progress."""
    todo = dict(enumerate(items))
    breaks = 0
    while todo:
        pool = ProcessPoolExecutor(
            max_workers=min(jobs, len(todo)), mp_context=get_context("spawn"), initializer=_init_worker
        )
        futures: dict[Future, int] = {pool.submit(fn, item): i for i, item in todo.items()}
        n_before = len(todo)
        try:
            broken = _drain(futures, todo, done, failed)
        except BaseException:
            _terminate(pool)
            raise
        pool.shutdown(wait=True, cancel_futures=True)
        if not broken:
            return
        breaks = 0 if len(todo) < n_before else breaks + 1
        if breaks >= MAX_POOL_BREAKS:
            raise RuntimeError(
                f"worker processes died {breaks} times in a row without finishing a task (out of memory?)"
            )
        write_line(f"executor: a worker process died; running {len(todo)} unfinished tasks again")


def _drain(futures: dict[Future, int], todo: dict, done: Callable, failed: Callable) -> bool:
    """Hand over results as they come; ``True`` when the pool broke (a worker died)."""
    pending = set(futures)
    broken = False
    while pending:
        finished, pending = wait(pending, return_when=FIRST_COMPLETED)
        for f in finished:
            i = futures[f]
            exc = f.exception()
            if isinstance(exc, BrokenProcessPool):
                broken = True
                continue
            del todo[i]
            if exc is not None:
                failed(i, exc)
            else:
                done(i, f.result())
    return broken


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop the pool now: running tasks are abandoned, not waited for."""
    stop = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if stop is not None:  # pragma: no cover
        stop()
        return
    for p in list((getattr(pool, "_processes", None) or {}).values()):
        p.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


# -- Dask distributed ---------------------------------------------------------------------------
def import_distributed() -> Any:
    """The ``distributed`` module, or a one-line :class:`ConfigError` saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise ConfigError(f"needs Dask distributed: {INSTALL_HINT}", key="--scheduler") from None
    return distributed


@cache
def _one_thread_here() -> None:
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)  # the worker process's BLAS, once


def _call(fn: Callable, item: Any) -> Any:
    """A task on a Dask worker: one BLAS thread, as in a local worker process."""
    _one_thread_here()
    return fn(item)


def _run_dask(fn: Callable, items: Sequence, scheduler: str, done: Callable, failed: Callable) -> None:
    """Submit every task to the cluster; Dask runs a task again when its worker dies."""
    distributed = import_distributed()
    cluster = None
    address: Any = scheduler
    if scheduler.startswith("local:"):
        import logging

        n = int(scheduler.split(":", 1)[1])
        cluster = distributed.LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None, scheduler_kwargs=NO_HTTP_PORT, silence_logs=logging.ERROR,
        )  # fmt: skip
        address = cluster
    try:
        client = distributed.Client(address, set_as_default=False, timeout="30s")
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise ConfigError(f"cannot reach the scheduler {scheduler}: {exc}", key="--scheduler") from None
    token = uuid.uuid4().hex[:8]
    futures = []
    try:
        futures = [
            client.submit(_call, fn, item, key=f"ergoprobe-{token}-{i}", pure=False) for i, item in enumerate(items)
        ]
        index = {f.key: i for i, f in enumerate(futures)}
        for f in distributed.as_completed(futures, loop=client.loop):
            i = index[f.key]
            if f.status == "error":
                failed(i, f.exception())
            else:
                done(i, f.result())
            f.release()
    except BaseException:
        client.cancel(futures, force=True)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
