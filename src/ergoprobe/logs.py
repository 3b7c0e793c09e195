"""Recorded contact logs: read and write the probe positions and binary contact readings of a real run.

A log is a CSV file (header ``t,x,y[,z],contact[,blocked]``) or an ``.npz`` with arrays of those names;
every malformed input is a :class:`~ergoprobe.errors.ConfigError` naming the file, the line and the column.
"""

from __future__ import annotations

import csv
import io
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ergoprobe._types import Array, Points
from ergoprobe.errors import ConfigError
from ergoprobe.record import atomic_write_bytes

#: Every column a log may hold, in the order :func:`save_log` writes them.
COLUMNS = ("t", "x", "y", "z", "contact", "blocked")
#: The columns a log must hold (``z`` makes it 3D, ``blocked`` is optional).
REQUIRED = ("t", "x", "y", "contact")
#: File suffixes :func:`load_log` and :func:`save_log` accept.
SUFFIXES = (".csv", ".npz")
#: Narrowest box side :meth:`ContactLog.bounds` returns, so a log along a line still has an area.
MIN_WIDTH = 1e-3

_ALLOWED = f"allowed columns: {', '.join(COLUMNS)} (t, x, y, contact required)"


@dataclass(frozen=True, eq=False)
class ContactLog:
    """Probe positions and binary contact readings, as a robot recorded them.

    Parameters
    ----------
    t
        ``(m,)`` float64 sample times in seconds, strictly increasing.
    points
        ``(m, n)`` float64 measured probe positions, ``n`` = 2 or 3.
    contact
        ``(m,)`` int8 contact readings in {0, 1}.
    blocked
        ``(m,)`` bool, whether the probe was held at the surface, or ``None`` when the log has
        no blocked column (then every contact reading counts as a surface contact).
    source
        Where the log came from (the file name as given to :func:`load_log`).

    Raises
    ------
    ConfigError
        If the arrays have the wrong shapes or values.
    """

    t: Array
    points: Points
    contact: NDArray[np.int8]
    blocked: NDArray[np.bool_] | None
    source: str = "log"

    def __post_init__(self) -> None:
        src = self.source
        t = np.ascontiguousarray(self.t, dtype=np.float64)
        p = np.ascontiguousarray(self.points, dtype=np.float64)
        if t.ndim != 1 or t.size == 0:
            raise ConfigError(f"t must be a non-empty 1-D array, got shape {t.shape}", source=src, key="t")
        m = t.size
        if p.ndim != 2 or p.shape[0] != m or p.shape[1] not in (2, 3):
            raise ConfigError(f"points must have shape ({m}, 2) or ({m}, 3), got {p.shape}", source=src, key="points")
        c_raw = np.asarray(self.contact)
        if c_raw.shape != (m,) or not np.all((c_raw == 0) | (c_raw == 1)):
            raise ConfigError(f"contact must be {m} values in {{0, 1}}", source=src, key="contact")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise ConfigError("t and points must be finite", source=src)
        if m > 1 and np.any(np.diff(t) <= 0):
            i = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
            raise ConfigError(
                f"must be strictly increasing, t[{i}] = {float(t[i])!r} after {float(t[i - 1])!r}",
                source=src,
                key="t",
            )
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "contact", c_raw.astype(np.int8))
        if self.blocked is not None:
            b_raw = np.asarray(self.blocked)
            if b_raw.shape != (m,) or not np.all((b_raw == 0) | (b_raw == 1)):
                raise ConfigError(f"blocked must be {m} values in {{0, 1}} or None", source=src, key="blocked")
            object.__setattr__(self, "blocked", b_raw.astype(bool))

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def dim(self) -> int:
        """Workspace dimension ``n`` (2 or 3)."""
        return int(self.points.shape[1])

    def bounds(self, margin: float = 0.05) -> Array:
        """The box around the recorded points, grown on each side.

        Parameters
        ----------
        margin
            Growth on each side as a fraction of the box's size along that axis (``>= 0``).

        Returns
        -------
        numpy.ndarray
            ``(n, 2)`` rows ``[low, high]``; every axis is at least ``MIN_WIDTH`` (1e-3) wide,
            centred on the data where it had to be widened.
        """
        if not (np.isfinite(margin) and margin >= 0):
            raise ValueError(f"margin must be a finite number >= 0, got {margin!r}")
        lo = self.points.min(axis=0)
        hi = self.points.max(axis=0)
        size = hi - lo
        lo = lo - margin * size
        hi = hi + margin * size
        mid = 0.5 * (lo + hi)
        narrow = hi - lo < MIN_WIDTH
        lo = np.where(narrow, np.minimum(lo, mid - 0.5 * MIN_WIDTH), lo)
        hi = np.where(narrow, np.maximum(hi, mid + 0.5 * MIN_WIDTH), hi)
        return np.stack([lo, hi], axis=1)


# -- loading -------------------------------------------------------------------------------------
def load_log(path: str | Path) -> ContactLog:
    """Read a contact log from a ``.csv`` or ``.npz`` file.

    Parameters
    ----------
    path
        A CSV file with a header line naming the columns ``t, x, y[, z], contact[, blocked]`` in
        any order (blank lines and lines starting with ``#`` are skipped), or an ``.npz`` holding
        1-D arrays of those names, all of the same length ``m``.

    Returns
    -------
    ContactLog
        ``m`` readings; ``points`` is ``(m, 3)`` when there is a ``z`` column, else ``(m, 2)``;
        ``blocked`` is ``None`` when there is no blocked column.

    Raises
    ------
    ConfigError
        On any malformed input, with a one-line message naming the file, the line (CSV, 1-based,
        the header being line 1 of a file that starts with it) or the array index (npz), the column
        and what is allowed.
    """
    p = Path(path)
    src = str(p)
    suffix = p.suffix.lower()
    _check_suffix(p)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read the file ({exc.strerror or exc})", source=src) from None
    columns = _read_npz(data, src) if suffix == ".npz" else _read_csv(data, src)
    return _assemble(columns, src)


def _check_suffix(p: Path) -> None:
    if p.suffix.lower() not in SUFFIXES:
        got = repr(p.suffix) if p.suffix else "no suffix"
        raise ConfigError(f"contact logs must end in {' or '.join(SUFFIXES)}, got {got}", source=str(p))


def _read_csv(data: bytes, src: str) -> dict[str, Array]:
    """Parse CSV bytes into float columns, checking every cell; errors name the physical line."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(
            f"not UTF-8 text (byte 0x{data[exc.start]:02x}); contact logs must be UTF-8 CSV",
            source=f"{src}, line {line}",
        ) from None
    # split on line feeds only (str.splitlines also splits on form feeds and the like, which editors don't)
    lines_all = (s.removesuffix("\r") for s in text.split("\n"))
    numbered = [(k, s) for k, s in enumerate(lines_all, start=1) if s.strip() and not s.lstrip().startswith("#")]
    if not numbered:
        raise ConfigError(f"empty log: needs a header line ({', '.join(REQUIRED)}, ...) and readings", source=src)
    reader = csv.reader([s for _, s in numbered], strict=True)
    rows: list[list[str]] = []
    try:
        for row in reader:
            if reader.line_num != len(rows) + 1:  # a quoted cell held a line break
                raise ConfigError(
                    "does not parse as CSV: a quoted cell spans lines", source=f"{src}, line {numbered[len(rows)][0]}"
                )
            rows.append(row)
    except csv.Error as exc:
        raise ConfigError(f"does not parse as CSV: {exc}", source=f"{src}, line {numbered[len(rows)][0]}") from None
    head_line = numbered[0][0]
    names = [c.strip() for c in rows[0]]
    _check_names(names, f"{src}, line {head_line}")
    if len(rows) == 1:
        raise ConfigError("no readings after the header line", source=f"{src}, line {head_line}")
    lines = [k for k, _ in numbered[1:]]
    body = rows[1:]
    ncol = len(names)
    for k, row in zip(lines, body, strict=True):
        if len(row) != ncol:
            raise ConfigError(f"expected {ncol} cells ({','.join(names)}), got {len(row)}", source=f"{src}, line {k}")
    problems: list[tuple[int, int, str, str]] = []  # (row index, column order, column, message)
    columns: dict[str, Array] = {}
    for j, (name, cells) in enumerate(zip(names, zip(*body, strict=True), strict=True)):
        values, bad = _parse_column(name, cells)
        if bad is not None:
            problems.append((bad[0], j, name, bad[1]))
        else:
            columns[name] = values
    if problems:
        i, _, name, msg = min(problems)
        raise ConfigError(msg, source=f"{src}, line {lines[i]}", key=name)
    i = _first_not_increasing(columns["t"])
    if i is not None:
        t = columns["t"]
        raise ConfigError(
            f"must be strictly increasing, got {float(t[i])!r} after {float(t[i - 1])!r} (line {lines[i - 1]})",
            source=f"{src}, line {lines[i]}",
            key="t",
        )
    return columns


def _parse_column(name: str, cells: Sequence[str]) -> tuple[Array, tuple[int, str] | None]:
    """Convert one CSV column; returns the values, or the first bad row index and what is wrong."""
    if name == "blocked":
        words = {"true": "1", "false": "0"}
        cells = [words.get(c.strip().lower(), c) for c in cells]
    try:
        values = np.array(cells, dtype=np.float64)  # parses like float(), surrounding spaces allowed
    except ValueError:
        for i, c in enumerate(cells):
            try:
                float(c)
            except ValueError:
                allowed = "0, 1, true or false" if name == "blocked" else "0 or 1" if name == "contact" else "a number"
                return np.empty(0), (i, f"not a number: {c.strip()!r}; allowed: {allowed}")
        values = np.array([float(c) for c in cells])
    bad = _first_bad_value(name, values)
    if bad is not None:
        i, msg = bad
        return values, (i, f"{msg}, got {cells[i].strip()!r}")
    return values, None


def _first_bad_value(name: str, values: NDArray[np.generic]) -> tuple[int, str] | None:
    """The first index of a value not allowed in column ``name``, with what is allowed."""
    if name in ("contact", "blocked"):
        ok = (values == 0) | (values == 1)
        what = "must be 0 or 1" + (" (or true/false)" if name == "blocked" else "")
    else:
        ok = np.isfinite(values)
        what = "must be a finite number (no NaN or infinity)"
    if np.all(ok):
        return None
    return int(np.flatnonzero(~ok)[0]), what


def _first_not_increasing(t: Array) -> int | None:
    """The first index ``i`` with ``t[i] <= t[i - 1]``, or ``None``."""
    bad = np.flatnonzero(np.diff(t) <= 0)
    return int(bad[0]) + 1 if bad.size else None


def _check_names(names: Sequence[str], where: str) -> None:
    """Reject unknown, duplicate and missing column names."""
    seen: set[str] = set()
    for name in names:
        if name not in COLUMNS:
            unknown = [n for n in names if n not in COLUMNS]
            listed = ", ".join(repr(n) for n in dict.fromkeys(unknown))
            raise ConfigError(
                f"unknown column{'s' if len(unknown) > 1 else ''} {listed}; {_ALLOWED}", source=where, key=name
            )
        if name in seen:
            raise ConfigError(f"duplicate column; each of {', '.join(COLUMNS)} may appear once", source=where, key=name)
        seen.add(name)
    for name in REQUIRED:
        if name not in seen:
            raise ConfigError(f"missing required column; {_ALLOWED}", source=where, key=name)


def _read_npz(data: bytes, src: str) -> dict[str, Array]:
    """Read the arrays of an ``.npz``, checking names, shapes, dtypes and values; errors name the index."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            names = list(npz.files)
            _check_names(names, src)
            raw = {name: npz[name] for name in names}
    except ConfigError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"cannot read the file as .npz ({exc})", source=src) from None
    length: tuple[str, int] | None = None
    columns: dict[str, Array] = {}
    for name in COLUMNS:
        if name not in raw:
            continue
        a = raw[name]
        if not isinstance(a, np.ndarray):  # np.load hands back the raw bytes of a member that is not .npy
            raise ConfigError("cannot read the file as .npz (the member is not a .npy array)", source=src, key=name)
        if a.ndim != 1:
            raise ConfigError(f"must be a 1-D array, got shape {a.shape}", source=src, key=name)
        kinds = "biuf" if name in ("contact", "blocked") else "iuf"
        if a.dtype.kind not in kinds:
            allowed = "bool or numbers" if name in ("contact", "blocked") else "numbers"
            raise ConfigError(f"must hold {allowed}, got dtype {a.dtype}", source=src, key=name)
        if length is None:
            length = (name, a.size)
        elif a.size != length[1]:
            raise ConfigError(
                f"has {a.size} values but '{length[0]}' has {length[1]}; all arrays must be the same length",
                source=src,
                key=name,
            )
        values = a.astype(np.float64)
        bad = _first_bad_value(name, values)
        if bad is not None:
            i, msg = bad
            raise ConfigError(f"{msg}, got {a[i].item()!r}", source=src, key=f"{name}[{i}]")
        columns[name] = values
    if length is None or length[1] == 0:
        raise ConfigError("empty log: the arrays hold no readings", source=src)
    i = _first_not_increasing(columns["t"])
    if i is not None:
        t = columns["t"]
        raise ConfigError(
            f"must be strictly increasing, got {float(t[i])!r} after {float(t[i - 1])!r}", source=src, key=f"t[{i}]"
        )
    return columns


def _assemble(columns: dict[str, Array], src: str) -> ContactLog:
    axes = ("x", "y", "z") if "z" in columns else ("x", "y")
    points = np.stack([columns[a] for a in axes], axis=1)
    blocked = columns["blocked"].astype(bool) if "blocked" in columns else None
    return ContactLog(columns["t"], points, columns["contact"].astype(np.int8), blocked, source=src)


# -- saving --------------------------------------------------------------------------------------
def save_log(log: ContactLog, path: str | Path) -> None:
    """Write a contact log that :func:`load_log` reads back exactly, atomically.

    Parameters
    ----------
    log
        The log; its ``dim`` picks the columns ``t,x,y[,z],contact[,blocked]``.
    path
        ``.csv`` (floats written with ``repr``, so they round-trip bit for bit) or ``.npz``. The
        file is written to a temporary file in the same folder and renamed into place.

    Raises
    ------
    ConfigError
        If the suffix is neither ``.csv`` nor ``.npz``.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    _check_suffix(p)
    axes = ("x", "y", "z")[: log.dim]
    names = ["t", *axes, "contact"] + (["blocked"] if log.blocked is not None else [])
    if suffix == ".npz":
        arrays: dict[str, NDArray[np.generic]] = {"t": log.t}
        arrays.update({a: np.ascontiguousarray(log.points[:, j]) for j, a in enumerate(axes)})
        arrays["contact"] = log.contact.astype(np.int8)
        if log.blocked is not None:
            arrays["blocked"] = log.blocked.astype(bool)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        atomic_write_bytes(p, buf.getvalue())
        return
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(names)
    cols = [list(map(repr, log.t.tolist()))]  # repr of a Python float: the shortest text that reads back exactly
    cols += [list(map(repr, log.points[:, j].tolist())) for j in range(log.dim)]
    cols.append(list(map(str, log.contact.astype(int).tolist())))
    if log.blocked is not None:
        cols.append(list(map(str, log.blocked.astype(int).tolist())))
    writer.writerows(zip(*cols, strict=True))
    atomic_write_bytes(p, out.getvalue().encode("utf-8"))
