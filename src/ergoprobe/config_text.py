"""``ergoprobe config``: every setting of :class:`~ergoprobe.RunConfig` with its default and a
one-line comment (TOML, YAML or JSON that :func:`~ergoprobe.load_config` reads back to the
defaults), and the check of a configuration or scene file.

The comments come from the ``Attributes`` sections of the settings dataclasses' docstrings,
so a setting is documented in one place. Depends on :mod:`ergoprobe.config`.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import re
from pathlib import Path
from typing import Any

from ergoprobe.config import RunConfig, _tables, config_from_document
from ergoprobe.errors import ConfigError
from ergoprobe.validate import read_document

FORMATS = ("toml", "yaml", "json")
_WIDTH = 100


def attribute_docs(cls: type) -> dict[str, str]:
    """Name -> first sentence of its entry in the numpy-style ``Attributes`` section of ``cls``.

    An entry may name several attributes (``sigma_3d, cell_3d``); each gets its text.
    """
    doc = inspect.cleandoc(cls.__doc__ or "") + "\n"
    m = re.search(r"^Attributes\n-+\n(.*?)(?:^[A-Z][a-z]+\n-+\n|\Z)", doc, re.S | re.M)
    if m is None:
        return {}
    out: dict[str, str] = {}
    entries = re.findall(r"^(\w[\w, ]*?)(?: : [^\n]*)?\n((?: {4}[^\n]*\n?|[ \t]*\n)+)", m.group(1), re.M)
    for names, body in entries:
        text = re.sub(r":\w+:`", "`", " ".join(body.split()).replace("``", "`"))
        # the first sentence (an "eq. 6", "e.g. x" or "i.e. y" does not end one)
        first = re.split(r"(?<!\beq)(?<!e\.g)(?<!i\.e)(?<=[a-z0-9)`\]])\. ", text, maxsplit=1)[0].rstrip(".")
        for name in names.split(","):
            out.setdefault(name.strip(), _short(first))
    return out


def _short(text: str) -> str:
    if len(text) <= _WIDTH:
        return text
    return text[: text.rfind(" ", 0, _WIDTH - 3)] + " ..."


#: the comment of a setting whose class's docstring has no entry for it
UNDOCUMENTED = "(not documented in its settings class)"


def _comment(docs: dict[str, str], name: str) -> str:
    """The entry of ``name``, else of its 2D twin (``K_3d`` -> ``K``, 'in 3D')."""
    if name in docs:
        return docs[name]
    if name.endswith("_3d") and name[:-3] in docs:
        return f"{docs[name[:-3]]} (in 3D)"
    return UNDOCUMENTED  # a component registered outside ergoprobe may document less


def settings_rows(cls: type, obj: Any) -> list[tuple[str, Any, str]]:
    """``(name, default, comment)`` of every scalar field of the settings ``obj`` of class ``cls``."""
    docs = attribute_docs(cls)
    return [
        (f.name, getattr(obj, f.name), _comment(docs, f.name))
        for f in dataclasses.fields(cls)
        if f.name != "extra" and not dataclasses.is_dataclass(getattr(obj, f.name))
    ]


def default_tables() -> list[tuple[str | None, list[tuple[str, Any, str]]]]:
    """The top-level rows, then one ``(table, rows)`` per settings table (registered ones too)."""
    cfg = RunConfig()
    out: list[tuple[str | None, list[tuple[str, Any, str]]]] = [(None, settings_rows(RunConfig, cfg))]
    for name, cls in sorted(_tables().items()):
        out.append((name, settings_rows(cls, cfg.settings(name))))
    return out


def _value(v: Any) -> str:
    """A value as TOML / YAML flow text (lists for tuples; floats that read back exactly)."""
    if isinstance(v, tuple | list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, float):
        text = repr(v)  # the shortest text that reads back to the same float
        # YAML 1.1 (PyYAML) reads "1e-06" as a string: a float needs a dot
        mant, e, exp = text.partition("e")
        return f"{mant}.0e{exp}" if e and "." not in mant else text
    return json.dumps(v)


def defaults_text(fmt: str = "toml") -> str:
    """Every setting with its default and a one-line comment, as a configuration file.

    TOML has no null: a setting whose default is ``None`` is written commented out (left
    out, it keeps its default). JSON has no comments: it holds the values only.
    """
    if fmt not in FORMATS:
        raise ConfigError(f"unknown format {fmt!r}; allowed: {', '.join(FORMATS)}", source="argument", key="--format")
    tables = default_tables()
    if fmt == "json":
        data: dict[str, Any] = {}
        for table, rows in tables:
            target = data if table is None else data.setdefault(table, {})
            target.update({name: list(v) if isinstance(v, tuple) else v for name, v, _ in rows})
        return json.dumps(data, indent=2) + "\n"
    lines = ["# ergoprobe run configuration: every setting at its default (ergoprobe config --defaults)"]
    for table, rows in tables:
        if table is not None:
            lines += ["", f"[{table}]" if fmt == "toml" else f"{table}:"]
        indent = "  " if table is not None and fmt == "yaml" else ""
        for name, v, comment in rows:
            sep = " = " if fmt == "toml" else ": "
            if v is None:
                entry = f"# {name}{sep}(none)" if fmt == "toml" else f"{name}{sep}null"
            else:
                entry = f"{name}{sep}{_value(v)}"
            lines.append(f"{indent}{entry}  # {comment}")
    return "\n".join(lines) + "\n"


def check_file(path: str | Path) -> str:
    """``"ok"`` when ``path`` is a valid configuration file or scene file (a mapping with
    ``objects``); else the :class:`ConfigError` naming the file and the key."""
    doc = read_document(path)
    if isinstance(doc.data, dict) and "objects" in doc.data:
        from ergoprobe.world.scene import scene_from_document

        scene_from_document(doc)
    else:
        config_from_document(doc)
    return "ok"
