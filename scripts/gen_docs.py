"""Regenerate the numbers in the docs that a command prints, instead of typing them.

A block in a Markdown page between

    <!-- generated: COMMAND -->
    ...
    <!-- end generated -->

is replaced by the Markdown table lines (those starting with ``|``) that ``COMMAND`` prints,
run from the repository root with ``.venv/bin`` first on the PATH. ``--list`` shows the blocks
and their commands without running them; ``--only TEXT`` runs the blocks whose command
contains ``TEXT``. Pages are rewritten atomically.

    python scripts/gen_docs.py docs/experiments.md            # every block (minutes)
    python scripts/gen_docs.py docs/experiments.md --list
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BLOCK = re.compile(r"(<!-- generated: (?P<cmd>.+?) -->\n)(?P<body>.*?)(<!-- end generated -->)", re.S)


def table_lines(output: str) -> str:
    """The Markdown table lines of a command's output, newline-terminated."""
    rows = [ln.rstrip() for ln in output.splitlines() if ln.lstrip().startswith("|")]
    if not rows:
        raise ValueError("the command printed no Markdown table")
    return "\n".join(rows) + "\n"


def run(cmd: str) -> str:
    """Run ``cmd`` in a shell at the repository root; its standard output."""
    env = {**os.environ, "PATH": f"{ROOT / '.venv' / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}"}
    done = subprocess.run(cmd, shell=True, cwd=ROOT, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{cmd!r} exited {done.returncode}: {done.stderr.strip()[-500:]}")
    return done.stdout


def regenerate(text: str, runner: Callable[[str], str] = run, only: str | None = None) -> tuple[str, list[str]]:
    """``text`` with every block's body replaced by its command's table; the commands run."""
    ran: list[str] = []

    def sub(m: re.Match) -> str:
        cmd = m.group("cmd").strip()
        if only is not None and only not in cmd:
            return m.group(0)
        ran.append(cmd)
        return m.group(1) + table_lines(runner(cmd)) + m.group(4)

    return BLOCK.sub(sub, text), ran


def main(argv: list[str] | None = None) -> int:
    """Command line: regenerate (or list) the blocks of the given pages."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("pages", nargs="+", type=Path)
    p.add_argument("--list", action="store_true", help="show the blocks' commands, run nothing")
    p.add_argument("--only", default=None, help="run only the blocks whose command contains this text")
    args = p.parse_args(argv)
    for page in args.pages:
        text = page.read_text()
        if args.list:
            for m in BLOCK.finditer(text):
                print(f"{page}: {m.group('cmd').strip()}")
            continue
        new, ran = regenerate(text, only=args.only)
        tmp = page.with_name(f".{page.name}.tmp")
        tmp.write_text(new)
        tmp.replace(page)
        for cmd in ran:
            print(f"{page}: regenerated from {cmd}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
