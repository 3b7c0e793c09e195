"""The line of each key of a JSON or TOML document, which neither standard parser reports,
so that a message about ``esac.T`` names its line as it does for YAML. Both scanners run
on text that has already parsed; a key they cannot place is left out (the message then
names the nearest enclosing key's line, or none). Depends on the standard library only.
"""

from __future__ import annotations

import bisect
import contextlib
import json
import re
from json.decoder import scanstring

#: The key paths recorded go this many levels deep (the keys a message names are shallow).
MAX_KEY_DEPTH = 4
#: Items of a list whose paths are recorded (``objects[0]`` ... ``objects[1999]``).
MAX_ITEMS = 2000

_WS = re.compile(r"[ \t\n\r]*")


def json_key_lines(text: str) -> dict[str, int]:
    """Dotted key path (``"esac.T"``, ``"objects[0].radius"``) -> 1-based line of the key
    (of the item, for a list's items) in the JSON document ``text``."""
    starts = [0] + [m.end() for m in re.finditer("\n", text)]
    scan = json.JSONDecoder().scan_once
    lines: dict[str, int] = {}

    def skip(pos: int) -> int:
        return _WS.match(text, pos).end()  # type: ignore[union-attr]

    def value(pos: int, path: str, depth: int) -> int:
        """Record the keys of the value at ``pos``; the position after it."""
        pos = skip(pos)
        c = text[pos]
        if depth >= MAX_KEY_DEPTH or c not in "{[":
            return scan(text, pos)[1]
        closing = "}" if c == "{" else "]"
        pos = skip(pos + 1)
        i = 0
        while text[pos] != closing:
            if c == "{":
                key, end = scanstring(text, pos + 1)
                sub = f"{path}.{key}" if path else key
                lines.setdefault(sub, bisect.bisect_right(starts, pos))
                pos = skip(end) + 1  # past the colon
                pos = skip(value(pos, sub, depth + 1))
            else:
                sub = f"{path}[{i}]"
                if i < MAX_ITEMS:
                    lines.setdefault(sub, bisect.bisect_right(starts, skip(pos)))
                pos = skip(value(pos, sub, depth + 1 if i < MAX_ITEMS else MAX_KEY_DEPTH))
                i += 1
            if text[pos] == ",":
                pos = skip(pos + 1)
        return pos + 1

    # the text parsed already: a scan that stops early keeps the lines found so far
    with contextlib.suppress(IndexError, ValueError, StopIteration):
        value(0, "", 0)
    return lines


# -- TOML -------------------------------------------------------------------------------------------
_KEY = r"""(?:[A-Za-z0-9_-]+|"(?:[^"\\]|\\.)*"|'[^']*')"""
_DOTTED = rf"{_KEY}(?:[ \t]*\.[ \t]*{_KEY})*"
_TABLE = re.compile(rf"[ \t]*(\[\[?)[ \t]*({_DOTTED})[ \t]*\]")
_PAIR = re.compile(rf"[ \t]*({_DOTTED})[ \t]*=")
_INLINE_PAIR = re.compile(rf"[{{,][ \t]*({_DOTTED})[ \t]*=")
_STRING = re.compile(r"""\"(?:[^"\\]|\\.)*"|'[^']*'""")


def _parts(dotted: str) -> list[str]:
    """The keys of a dotted TOML key, unquoted."""
    out = []
    for k in re.findall(_KEY, dotted):
        if k.startswith('"'):
            k = json.loads(k) if "\\" in k else k[1:-1]
        elif k.startswith("'"):
            k = k[1:-1]
        out.append(k)
    return out


def _path(parts: list[str], arrays: dict[str, int]) -> str:
    """The key path of ``parts``, each array of tables among its prefixes at its latest item."""
    path = ""
    for j, k in enumerate(parts):
        path = f"{path}.{k}" if path else k
        name = ".".join(parts[: j + 1])
        if name in arrays:
            path = f"{path}[{arrays[name] - 1}]"
    return path


def toml_key_lines(text: str) -> dict[str, int]:
    """Dotted key path -> 1-based line of the key (of its table header, for a table; of
    ``[[name]]``, for an item ``name[i]`` of an array of tables) in the TOML document
    ``text``. Keys of an inline table get the line of the table's key."""
    lines: dict[str, int] = {}
    arrays: dict[str, int] = {}  # array of tables -> items so far
    table = ""
    in_string: str | None = None
    brackets = 0
    for no, line in enumerate(text.splitlines(), 1):
        if in_string is not None:  # inside a multi-line string
            if in_string in line:
                in_string = None
            continue
        if brackets > 0:  # inside a multi-line array
            brackets += _balance(line)
            continue
        m = _TABLE.match(line)
        if m is not None:
            parts = _parts(m.group(2))
            if m.group(1) == "[[":
                name = ".".join(parts)
                arrays[name] = arrays.get(name, 0) + 1
            table = _path(parts, arrays)
            lines.setdefault(table, no)
            continue
        m = _PAIR.match(line)
        if m is None:
            continue
        key = _path(parts, {}) if (parts := _parts(m.group(1))) else ""
        path = f"{table}.{key}" if table else key
        lines.setdefault(path, no)
        rest = line[m.end() :]
        for quote in ('"""', "'''"):
            if rest.count(quote) % 2 == 1:
                in_string = quote
        if in_string is None:
            bare = _STRING.sub('""', rest).split("#", 1)[0]
            brackets = _balance(bare)
            for inner in _INLINE_PAIR.finditer(bare):
                lines.setdefault(f"{path}.{'.'.join(_parts(inner.group(1)))}", no)
    return lines


def _balance(text: str) -> int:
    """Opened minus closed brackets of a line (strings and the comment left out)."""
    bare = _STRING.sub('""', text).split("#", 1)[0]
    return bare.count("[") + bare.count("{") - bare.count("]") - bare.count("}")
