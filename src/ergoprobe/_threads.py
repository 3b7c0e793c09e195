"""Threads of a run: one BLAS thread around small linear algebra (at the loop's sizes
threads only add synchronisation, and on a loaded machine their waits can cost far more
than the work; docs/tuning.md has the measurements), and long calls made beside the main
thread so that Ctrl-C acts at once (:func:`call_beside`)."""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable
from contextlib import AbstractContextManager
from functools import cache
from typing import Any, TypeVar

T = TypeVar("T")


@cache
def _controller() -> Any:
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()  # inspecting the loaded libraries once: a few ms


def one_blas_thread() -> AbstractContextManager:
    """Context manager limiting BLAS to one thread (cheap to enter, so it can wrap every update)."""
    return _controller().limit(limits=1, user_api="blas")


#: Name of the thread that runs calls for the main thread (:func:`call_beside`).
BESIDE = "ergoprobe-call"
#: Seconds between the main thread's checks for Ctrl-C while it waits on that thread.
POLL_S = 0.05


class _Worker(threading.Thread):
    """A daemon thread that runs the main thread's calls one at a time (a thread started per
    call costs about 0.5 ms on a loaded machine; handing a call to this one, 20 us)."""

    def __init__(self) -> None:
        super().__init__(name=BESIDE, daemon=True)
        self.calls: queue.SimpleQueue = queue.SimpleQueue()
        self.results: queue.SimpleQueue = queue.SimpleQueue()
        self.busy = False  # a call handed over and not finished (set by the caller)
        #: set when the main thread stopped waiting (Ctrl-C): a long call may end early
        #: (:func:`stop_requested`)
        self.cancel = threading.Event()
        self.start()

    def run(self) -> None:
        while True:
            fn, args = self.calls.get()
            try:
                out = (True, fn(*args))
            except BaseException as exc:  # re-raised in the main thread
                out = (False, exc)
            self.busy = False
            self.results.put(out)


@cache
def _worker(pid: int) -> _Worker:
    """This process's worker (a forked child starts its own: threads do not survive a fork)."""
    return _Worker()


def call_beside(fn: Callable[..., T], *args: Any) -> T:
    """``fn(*args)``, from the main thread on a daemon thread it waits for.

    Python runs signal handlers only in the main thread, between bytecodes: a long numpy or
    BLAS call made there holds off Ctrl-C until it returns. Waiting on another thread's call
    instead, the main thread takes the signal within :data:`POLL_S` (the call itself then
    runs on, :func:`calls_running` says so, and a later call gets a fresh thread). The call
    computes exactly what it would have computed in the main thread. From any other thread
    ``fn`` is called directly.
    """
    if threading.current_thread() is not threading.main_thread():
        return fn(*args)
    worker = _worker(os.getpid())
    worker.busy = True
    worker.calls.put((fn, args))
    out = None
    try:
        while out is None:
            out = _result(worker)
    except BaseException:
        worker.cancel.set()  # a call that checks stop_requested() ends at its next check
        _worker.cache_clear()  # interrupted: this worker's result is no one's now
        raise
    ok, value = out
    if not ok:
        raise value
    return value


def _result(worker: _Worker) -> tuple[bool, Any] | None:
    """The worker's ``(ok, value)`` if it came within :data:`POLL_S`. (A helper, not a
    ``continue`` in an ``except``: CPython 3.11 does not catch an interrupt raised at that
    ``continue`` in the enclosing ``try``.)"""
    try:
        return worker.results.get(timeout=POLL_S)
    except queue.Empty:
        return None


def stop_requested() -> bool:
    """Whether the main thread stopped waiting for the call this thread runs for it (Ctrl-C):
    a long call (a whole run's loop) checks this between its steps and ends."""
    t = threading.current_thread()
    return isinstance(t, _Worker) and t.cancel.is_set()


def calls_running() -> bool:
    """Whether a call of :func:`call_beside` (or an estimator update beside the loop) is still running."""
    return any(
        (isinstance(t, _Worker) and t.busy) or (t.name == "ergoprobe-update" and t.is_alive())
        for t in threading.enumerate()
    )
