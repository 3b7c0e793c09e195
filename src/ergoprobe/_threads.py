"""Threads of a run: one BLAS thread around small linear algebra (at the loop's sizes
threads only add synchronisation, and on a loaded machine their waits can cost far more
than the work; docs/tuning.md has the measurements), and long calls made beside the main
thread so that Ctrl-C acts at once (:func:`call_beside`)."""

from __future__ import annotations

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


#: Name of the threads that run a call for the main thread (:func:`call_beside`).
BESIDE = "ergoprobe-call"
#: Seconds between the main thread's checks for Ctrl-C while it waits on such a thread.
POLL_S = 0.05


def call_beside(fn: Callable[..., T], *args: Any) -> T:
    """``fn(*args)``, from the main thread on a daemon thread it waits for.

    Python runs signal handlers only in the main thread, between bytecodes: a long numpy or
    BLAS call made there holds off Ctrl-C until it returns. Waiting on another thread's call
    instead, the main thread takes the signal within :data:`POLL_S` (the call itself then
    runs on; :func:`calls_running` says so). The call computes exactly what it would have
    computed in the main thread. From any other thread ``fn`` is called directly.
    """
    if threading.current_thread() is not threading.main_thread():
        return fn(*args)
    box: dict[str, Any] = {}
    done = threading.Event()

    def work() -> None:
        try:
            box["value"] = fn(*args)
        except BaseException as exc:  # re-raised in the main thread
            box["error"] = exc
        finally:
            done.set()

    threading.Thread(target=work, name=BESIDE, daemon=True).start()
    while not done.wait(POLL_S):
        pass
    if "error" in box:
        raise box["error"]
    return box["value"]


def calls_running() -> bool:
    """Whether a call of :func:`call_beside` (or an estimator update beside the loop) is still running."""
    return any(t.is_alive() and t.name in (BESIDE, "ergoprobe-update") for t in threading.enumerate())
