"""scripts/gen_docs.py: the docs' generated tables are replaced by what their command prints,
and every generated block in the docs names a command that exists."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("gen_docs", ROOT / "scripts" / "gen_docs.py")
gen_docs = importlib.util.module_from_spec(spec)
spec.loader.exec_module(gen_docs)


def test_a_block_is_replaced_by_the_table_its_command_prints():
    text = "intro\n<!-- generated: fake --flag -->\n| old | 1 |\n<!-- end generated -->\nafter\n"
    out, ran = gen_docs.regenerate(text, runner=lambda cmd: f"noise\n| a | b |\n|---|---|\n| {cmd} | 2 |\nbye\n")
    assert ran == ["fake --flag"]
    table = "| a | b |\n|---|---|\n| fake --flag | 2 |\n"
    assert out == f"intro\n<!-- generated: fake --flag -->\n{table}<!-- end generated -->\nafter\n"
    same, ran = gen_docs.regenerate(text, runner=lambda cmd: "", only="other")
    assert same == text and ran == []
    with pytest.raises(ValueError, match="no Markdown table"):
        gen_docs.regenerate(text, runner=lambda cmd: "no table here\n")


def test_every_generated_block_in_the_docs_runs_an_ergoprobe_command():
    from ergoprobe.cli import _parser

    blocks = [m for page in (ROOT / "docs").glob("*.md") for m in gen_docs.BLOCK.finditer(page.read_text())]
    assert blocks, "the docs have generated tables"
    for m in blocks:
        words = m.group("cmd").split()
        assert words[0] == "ergoprobe", m.group("cmd")
        _parser().parse_args(words[1:])  # the command line parses (exit 2 would raise SystemExit)
        assert m.group("body").strip().startswith("|")
