"""The one validation layer for scene files, configuration files and flags.

Reading a document (:func:`read_document`): size, UTF-8, YAML / JSON / TOML parse errors
with their line, the line of each key (for the messages about its value), duplicate keys,
YAML 1.1's ``1e-3`` read as a number, nesting depth and alias expansion limits, all as
one-line :class:`~ergoprobe.errors.ConfigError`. Checking a value (:func:`check_fields`):
each settings field's type comes from its annotation and its range from the :func:`rule`
in its ``metadata``, declared once on the field; numbers are finite and of bounded
magnitude. :func:`short` shows a given value without echoing a large one. Depends on
:mod:`ergoprobe.errors` (and PyYAML for YAML files).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import reprlib
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ergoprobe._key_lines import json_key_lines, toml_key_lines
from ergoprobe.errors import ConfigError

#: Largest document read, bytes.
MAX_FILE_BYTES = 16 * 2**20
#: Deepest nesting of lists and mappings in a document.
MAX_DEPTH = 32
#: Most values in a document with every YAML alias expanded (an alias bomb is refused).
MAX_NODES = 500_000
#: Largest magnitude of a number in a settings field (a huge integer literal is refused).
MAX_MAGNITUDE = 1e12
#: Smallest magnitude of a nonzero number in a settings field (1e-300 would overflow ``1 / x**2``).
MIN_MAGNITUDE = 1e-12
#: Longest string value of a settings field.
MAX_STRING = 200
#: Longest list of numbers in a settings field.
MAX_LIST = 64

_REPR = reprlib.Repr()
for _name, _v in (("maxlevel", 2), ("maxdict", 4), ("maxlist", 6), ("maxtuple", 6), ("maxset", 6)):
    setattr(_REPR, _name, _v)
for _name in ("maxstring", "maxother", "maxlong"):
    setattr(_REPR, _name, 40)


def short(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to at most ``limit`` characters; never walks a large value whole."""
    text = _REPR.repr(value)
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def key_name(key: Any) -> str:
    """A mapping key as a message names it: a string as it is (cut), anything else shortened."""
    return key[:60] if isinstance(key, str) else short(key, 40)


# -- reading documents ----------------------------------------------------------------------------
@dataclass
class Document:
    """A parsed file: its data and, where the parser knows them, the line of each key.

    Attributes
    ----------
    data
        The parsed value (a mapping for every file ergoprobe reads).
    lines
        Dotted key path (``"esac.T"``, ``"objects[0].radius"``) -> 1-based line.
    source
        The file name, for messages.
    """

    data: Any
    lines: dict[str, int]
    source: str

    def located(self, exc: ConfigError) -> ConfigError:
        """``exc`` with this file as its source and the line of its key where known."""
        line = exc.line if exc.line is not None else _line_of(self.lines, exc.key)
        return ConfigError(exc.message, source=exc.source or self.source, key=exc.key, line=line)


def _line_of(lines: dict[str, int], key: str | None) -> int | None:
    """The line of ``key`` or of the nearest enclosing key."""
    while key:
        if key in lines:
            return lines[key]
        cut = max(key.rfind("."), key.rfind("["))
        key = key[:cut] if cut > 0 else ""
    return None


def read_text(path: Path) -> str:
    """The file's text: readable, at most :data:`MAX_FILE_BYTES`, UTF-8."""
    src = str(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"cannot read the file ({exc.strerror or exc})", source=src) from None
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError(f"file is larger than {MAX_FILE_BYTES // 2**20} MiB", source=src)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        msg = f"is not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})"
        raise ConfigError(msg, source=src, line=line) from None


def read_document(path: str | Path, suffixes: tuple[str, ...] = (".toml", ".yaml", ".yml", ".json")) -> Document:
    """Parse a TOML, YAML or JSON file into a :class:`Document`.

    Raises
    ------
    ConfigError
        A wrong suffix, an unreadable, oversized or non-UTF-8 file, a parse error (with its
        line), a duplicate key, nesting deeper than :data:`MAX_DEPTH` or more than
        :data:`MAX_NODES` values.
    """
    p = Path(path)
    src = str(p)
    suffix = p.suffix.lower()
    if suffix not in suffixes:
        raise ConfigError(f"the file must end in {', '.join(suffixes)}", source=src)
    text = read_text(p)
    if suffix in (".yaml", ".yml"):
        return _read_yaml(text, src)
    try:
        if suffix == ".json":
            data = json.loads(text, object_pairs_hook=_no_duplicates)
        else:
            data = tomllib.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"not valid JSON: {exc.msg}", source=src, line=exc.lineno) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {_one_line(str(exc))}", source=src) from None
    except _Duplicate as exc:
        raise ConfigError("duplicate key", source=src, key=exc.key) from None
    except RecursionError:
        raise ConfigError(f"nested deeper than {MAX_DEPTH} levels", source=src) from None
    _check_shape(data, src)
    return Document(data, json_key_lines(text) if suffix == ".json" else toml_key_lines(text), src)


class _Duplicate(Exception):
    def __init__(self, key: str):
        self.key = key


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise _Duplicate(short(k, 40).strip("'"))
        out[k] = v
    return out


def _check_shape(data: Any, src: str) -> None:
    """Depth and size limits of a parsed (alias-free) value."""
    count = 0
    stack = [(data, 1)]
    while stack:
        v, depth = stack.pop()
        count += 1
        if depth > MAX_DEPTH:
            raise ConfigError(f"nested deeper than {MAX_DEPTH} levels", source=src)
        if count > MAX_NODES:
            raise ConfigError(f"holds more than {MAX_NODES} values", source=src)
        if isinstance(v, dict):
            stack.extend((x, depth + 1) for x in v.values())
        elif isinstance(v, list):
            stack.extend((x, depth + 1) for x in v)


def _one_line(text: str, limit: int = 160) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


# YAML 1.1 reads 1e-3 as a string (its float needs a dot): read it as YAML 1.2 does.
_FLOAT_12 = re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$")


def _loader_class() -> type:
    import yaml

    class Loader(yaml.SafeLoader):
        """SafeLoader that refuses duplicate keys and reads ``1e-3`` as a float."""

        def construct_mapping(self, node: Any, deep: bool = False) -> dict[Any, Any]:
            seen: set[Any] = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    dup = key in seen
                    seen.add(key)
                except TypeError:  # an unhashable key: the loader's own error says so
                    break
                if dup:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {short(key, 40)}", key_node.start_mark
                    )
            return super().construct_mapping(node, deep=deep)

    Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789"))
    return Loader


def _read_yaml(text: str, src: str) -> Document:
    import yaml

    loader = None
    try:
        loader = _loader_class()(text)  # its reader refuses control characters here already
        node = loader.get_single_node()
        if node is None:
            return Document({}, {}, src)
        lines: dict[str, int] = {}
        _walk_nodes(node, src, lines)
        data = loader.construct_document(node)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        at = f" (column {mark.column + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or getattr(exc, "reason", None) or str(exc)
        if isinstance(exc, yaml.reader.ReaderError):
            line = text[: exc.position].count("\n") + 1
            problem = f"character #x{exc.character:04x} is not allowed" if isinstance(exc.character, int) else problem
        raise ConfigError(f"not valid YAML{at}: {_one_line(problem)}", source=src, line=line) from None
    except RecursionError:
        raise ConfigError(f"nested deeper than {MAX_DEPTH} levels", source=src) from None
    finally:
        if loader is not None:
            loader.dispose()
    return Document(data, lines, src)


def _walk_nodes(root: Any, src: str, lines: dict[str, int]) -> None:
    """Depth and expanded-size limits of a composed YAML graph (aliases share nodes, so the
    expanded size is counted with a memo: an alias bomb is refused without expanding it),
    and the line of each key path."""
    import yaml

    sizes: dict[int, int] = {}

    def size(node: Any, depth: int) -> int:
        if depth > MAX_DEPTH:
            raise ConfigError(f"nested deeper than {MAX_DEPTH} levels", source=src, line=node.start_mark.line + 1)
        if id(node) in sizes:
            return sizes[id(node)]
        n = 1
        if isinstance(node, yaml.MappingNode):
            n += sum(size(k, depth + 1) + size(v, depth + 1) for k, v in node.value)
        elif isinstance(node, yaml.SequenceNode):
            n += sum(size(v, depth + 1) for v in node.value)
        sizes[id(node)] = n
        if n > MAX_NODES:
            raise ConfigError(
                f"holds more than {MAX_NODES} values (with aliases expanded)", source=src, line=node.start_mark.line + 1
            )
        return n

    size(root, 1)
    _key_lines(root, "", lines)


def _key_lines(node: Any, prefix: str, lines: dict[str, int], depth: int = 0) -> None:
    import yaml

    if depth > 3 or len(lines) > 10_000:  # the keys a message names are shallow
        return
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            if isinstance(k, yaml.ScalarNode):
                path = f"{prefix}.{k.value}" if prefix else str(k.value)
                lines.setdefault(path, k.start_mark.line + 1)
                _key_lines(v, path, lines, depth + 1)
    elif isinstance(node, yaml.SequenceNode):
        for i, v in enumerate(node.value[:2000]):
            path = f"{prefix}[{i}]"
            lines.setdefault(path, v.start_mark.line + 1)
            _key_lines(v, path, lines, depth + 1)


# -- checking values --------------------------------------------------------------------------
@dataclass(frozen=True)
class Rule:
    """The range of a numeric settings field (its type comes from the annotation).

    Attributes
    ----------
    gt, ge, lt, le
        Bounds: greater than, at least, less than, at most (``None``: none).
    why
        Why the bound is there (said in the message), e.g. a memory budget.
    """

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    why: str = ""

    def allowed(self) -> str:
        """The range as text, e.g. ``"> 0 and <= 86400"``."""
        pairs = ((">", self.gt), (">=", self.ge), ("<", self.lt), ("<=", self.le))
        return " and ".join(f"{op} {v:g}" for op, v in pairs if v is not None)

    def holds(self, v: float) -> bool:
        """Whether ``v`` is in range."""
        return (
            (self.gt is None or v > self.gt)
            and (self.ge is None or v >= self.ge)
            and (self.lt is None or v < self.lt)
            and (self.le is None or v <= self.le)
        )


def rule(**bounds: Any) -> dict[str, Rule]:
    """``metadata`` of a dataclass field: ``field(default=1.0, metadata=rule(gt=0, le=10))``."""
    return {"rule": Rule(**bounds)}


def _kinds(annotation: str) -> set[str]:
    """The parts of a field's annotation: ``"float | None"`` -> ``{"float", "None"}``."""
    return {p.strip() for p in re.split(r"\|(?![^\[]*\])", annotation)}


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _number(v: Any, integer: bool, key: str) -> float | int:
    """``v`` checked as a finite number of bounded magnitude (an integer if ``integer``)."""
    if integer and not (isinstance(v, int) and not isinstance(v, bool)):
        raise ConfigError(f"must be a whole number, got {short(v)}", key=key)
    if not _is_number(v):
        raise ConfigError(f"must be a number, got {short(v)}", key=key)
    if isinstance(v, int) and abs(v) > MAX_MAGNITUDE:
        raise ConfigError(f"must be at most {MAX_MAGNITUDE:g} in magnitude, got {short(v, 30)}", key=key)
    if not math.isfinite(v):
        raise ConfigError(f"must be a finite number, got {v!r}", key=key)
    if abs(v) > MAX_MAGNITUDE:
        raise ConfigError(f"must be at most {MAX_MAGNITUDE:g} in magnitude, got {v:g}", key=key)
    if v != 0 and abs(v) < MIN_MAGNITUDE:
        raise ConfigError(f"must be 0 or at least {MIN_MAGNITUDE:g} in magnitude, got {v:g}", key=key)
    return v


def _numbers(v: Any, length: int | None, key: str) -> None:
    if not isinstance(v, list | tuple) or not v or len(v) > MAX_LIST:
        raise ConfigError(f"must be a number or a list of up to {MAX_LIST} numbers, got {short(v)}", key=key)
    if length is not None and len(v) != length:
        raise ConfigError(f"must be a list of {length} numbers, got {short(v)}", key=key)
    for x in v:
        _number(x, False, key)


def check_numbers(value: Any, length: int | None, key: str) -> Any:
    """``value`` as a float array when it is a list of ``length`` (any, if ``None``) finite
    numbers of bounded size (no strings, no booleans); else a :class:`ConfigError`."""
    import numpy as np

    if not isinstance(value, list | tuple) or not value:
        what = f"a list of {length} numbers" if length else "a list of numbers"
        raise ConfigError(f"must be {what}, got {short(value)}", key=key)
    if length is not None and len(value) != length:
        raise ConfigError(f"must be a list of {length} numbers, got {short(value)}", key=key)
    for x in value:
        _number(x, False, key)
    return np.array([float(x) for x in value])


def check_value(value: Any, annotation: str, key: str, r: Rule | None = None) -> None:
    """Check ``value`` against a field's annotation (``float``, ``int``, ``bool``, ``str``,
    ``float | None``, ``tuple[float, ...]``, ...) and its :class:`Rule`.

    Raises
    ------
    ConfigError
        Naming ``key``, the given value (shortened) and what is allowed.
    """
    kinds = _kinds(annotation)
    if value is None:
        if "None" not in kinds:
            raise ConfigError(f"must be given (null is not allowed here, {_describe(kinds)})", key=key)
        return
    if isinstance(value, bool):
        if "bool" not in kinds:
            raise ConfigError(f"must be {_describe(kinds)}, got {value!r}", key=key)
        return
    if isinstance(value, str):
        if "str" not in kinds:
            raise ConfigError(f"must be {_describe(kinds)}, got {short(value)}", key=key)
        if len(value) > MAX_STRING:
            raise ConfigError(f"must be a string of at most {MAX_STRING} characters, got {short(value)}", key=key)
        return
    tuples = [k for k in kinds if k.startswith("tuple[")]
    if isinstance(value, list | tuple) and tuples:
        body = tuples[0][len("tuple[") : -1]
        if body.startswith("tuple["):  # a list of lists of numbers (e.g. offsets, starts)
            if not value or len(value) > MAX_LIST:
                raise ConfigError(f"must be a non-empty list of at most {MAX_LIST} lists, got {short(value)}", key=key)
            for row in value:
                check_value(row, body[: body.rindex("]") + 1], key, r)
            return
        inner = body.split(",")
        _numbers(value, None if inner[-1].strip() == "..." else len(inner), key)
        return
    if "float" in kinds or "int" in kinds:
        v = _number(value, "float" not in kinds, key)
        if r is not None and not r.holds(v):
            why = f" ({r.why})" if r.why else ""
            raise ConfigError(f"must be {r.allowed()}{why}, got {v:g}", key=key)
        return
    if kinds & {"float", "int", "bool", "str", "None"} or tuples:
        raise ConfigError(f"must be {_describe(kinds)}, got {short(value)}", key=key)


def _describe(kinds: set[str]) -> str:
    words = {
        "float": "a number",
        "int": "a whole number",
        "bool": "true or false",
        "str": "a string",
        "None": "null",
    }
    out = [words[k] for k in ("float", "int", "bool", "str", "None") if k in kinds]
    out += ["a list of numbers" for k in kinds if k.startswith("tuple[")]
    return " or ".join(out) or "a " + " or ".join(sorted(kinds)) + " table"


def check_fields(cls: type, values: Mapping[str, Any], prefix: str = "") -> None:
    """Check each ``values[name]`` against the field ``name`` of the dataclass ``cls``.

    Only scalar and list fields are checked (a nested settings table is checked by its own
    class); an unknown name is left to the caller.
    """
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for name, value in values.items():
        f = fields.get(name)
        if f is None or dataclasses.is_dataclass(value):  # a settings table checks itself
            continue
        ann = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
        check_value(value, ann, prefix + name, f.metadata.get("rule"))


def check_instance(obj: Any, prefix: str = "") -> None:
    """:func:`check_fields` on every field of the dataclass instance ``obj``."""
    check_fields(type(obj), {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}, prefix)
