"""Processes as Linux's ``/proc`` shows them, for the tests that start, signal and kill real
command-line processes: a process's descendants, which of a set still live (a zombie does
not), their command lines, and starting ``python -m ergoprobe`` on this checkout."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _stat(pid: int) -> tuple[str, int] | None:
    """``(state, parent pid)`` of ``pid``, or ``None`` when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()  # the name, in parentheses, may hold spaces
    return fields[0], int(fields[1])


def children(pid: int) -> list[int]:
    """Every live descendant of ``pid`` (children, their children, ...)."""
    parent_of = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (st := _stat(int(entry))) is not None and st[0] != "Z":
            parent_of[int(entry)] = st[1]
    out, frontier = [], {pid}
    while frontier:
        frontier = {p for p, pp in parent_of.items() if pp in frontier}
        out.extend(sorted(frontier))
    return out


def alive(pids: list[int]) -> list[int]:
    """Those of ``pids`` that still run (not gone, not a zombie)."""
    return [p for p in pids if (st := _stat(p)) is not None and st[0] != "Z"]


def cmdline(pid: int) -> str:
    """The command line of ``pid`` ("" when it is gone)."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode().strip()
    except OSError:
        return ""


def wait_until(condition: Callable[[], bool], timeout: float, poll: float = 0.05) -> bool:
    """Whether ``condition()`` became true within ``timeout`` seconds."""
    t0 = time.monotonic()
    while not condition():
        if time.monotonic() - t0 > timeout:
            return False
        time.sleep(poll)
    return True


def _ctrl_c_default() -> None:
    """In the child before it starts: Ctrl-C with its default action. A suite started in the
    background by a non-interactive shell (``nohup ... &``) inherits SIGINT ignored, and a
    Python started with it ignored never raises KeyboardInterrupt, which the tests send."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def python(args: list[str], env: dict | None = None, **kw) -> subprocess.Popen:
    """``python ARGS`` on this checkout's sources, its output piped."""
    e = {**os.environ, "PYTHONPATH": SRC, **(env or {})}
    if os.name == "posix":
        kw.setdefault("preexec_fn", _ctrl_c_default)
    return subprocess.Popen([sys.executable, *args], env=e, stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


def cli(args: list[str], env: dict | None = None) -> subprocess.Popen:
    """``ergoprobe ARGS`` in a new process, its output piped."""
    return python(["-m", "ergoprobe", *args], env)
