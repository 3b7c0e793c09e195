"""One BLAS thread around small linear algebra: at the loop's sizes threads only add
synchronisation, and on a loaded machine their waits can cost far more than the work
(docs/tuning.md has the measurements)."""

from __future__ import annotations

from contextlib import AbstractContextManager
from functools import cache
from typing import Any


@cache
def _controller() -> Any:
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()  # inspecting the loaded libraries once: a few ms


def one_blas_thread() -> AbstractContextManager:
    """Context manager limiting BLAS to one thread (cheap to enter, so it can wrap every update)."""
    return _controller().limit(limits=1, user_api="blas")
