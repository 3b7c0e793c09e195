"""Tests of the contact-log reader and writer (:mod:`ergoprobe.logs`)."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe.errors import ConfigError
from ergoprobe.logs import COLUMNS, ContactLog, load_log, save_log
from raylogs import ray_log_rows, write_ray_log

SQUARE = ep.load_scene("square")
GOOD = "t,x,y,contact,blocked\n0.0,0.1,0.2,0,0\n0.1,0.2,0.3,1,1\n"


def _random_log(dim: int, blocked: bool, m: int = 200, seed: int = 0) -> ContactLog:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(1e-9, 0.1, m))
    pts = rng.normal(size=(m, dim)) * 10.0 ** rng.integers(-300, 300, size=(m, dim))
    special = [-0.0, 0.1, 1.0 / 3.0, 5e-324]  # 5e-324: the smallest subnormal
    pts[: len(special), 0] = special[:m]
    c = rng.integers(0, 2, m).astype(np.int8)
    b = (c == 1) & (rng.random(m) < 0.7) if blocked else None
    return ContactLog(t, pts, c, b, source="made")


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


# -- round trip ----------------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".csv", ".npz"])
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("blocked", [True, False])
def test_save_load_round_trip_is_exact(tmp_path, suffix, dim, blocked):
    log = _random_log(dim, blocked)
    path = tmp_path / f"run{suffix}"
    save_log(log, path)
    back = load_log(path)
    assert back.dim == dim
    assert back.source == str(path)
    np.testing.assert_array_equal(_bits(back.t), _bits(log.t))  # bit for bit, -0.0 and subnormals included
    np.testing.assert_array_equal(_bits(back.points), _bits(log.points))
    assert back.t.dtype == np.float64 and back.points.dtype == np.float64
    assert back.contact.dtype == np.int8
    np.testing.assert_array_equal(back.contact, log.contact)
    if blocked:
        assert back.blocked is not None and back.blocked.dtype == np.bool_
        np.testing.assert_array_equal(back.blocked, log.blocked)
    else:
        assert back.blocked is None
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary file left behind


def test_save_replaces_an_existing_file_and_writes_the_header(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text("old contents\n")
    save_log(_random_log(3, True, m=3), path)
    assert path.read_text().splitlines()[0] == "t,x,y,z,contact,blocked"
    assert len(load_log(path)) == 3


def test_save_rejects_an_unknown_suffix(tmp_path):
    with pytest.raises(ConfigError, match=r"must end in \.csv or \.npz"):
        save_log(_random_log(2, False, m=3), tmp_path / "log.txt")
    assert list(tmp_path.iterdir()) == []


# -- reading CSV ---------------------------------------------------------------------------------
def test_column_order_is_free_and_blocked_is_optional(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text("contact,y,t,x\n0,2.0,0.0,1.0\n1,4.0,0.5,3.0\n")
    log = load_log(path)
    np.testing.assert_array_equal(log.t, [0.0, 0.5])
    np.testing.assert_array_equal(log.points, [[1.0, 2.0], [3.0, 4.0]])
    np.testing.assert_array_equal(log.contact, [0, 1])
    assert log.blocked is None
    assert log.dim == 2


def test_z_makes_a_3d_log(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text("t,x,y,z,contact\n0,1,2,3,0\n1,4,5,6,1\n")
    log = load_log(path)
    assert log.dim == 3
    np.testing.assert_array_equal(log.points, [[1, 2, 3], [4, 5, 6]])


def test_comments_blank_lines_spaces_crlf_bom_and_words(tmp_path):
    path = tmp_path / "log.csv"
    text = (
        "# lab robot A, 2026-01-01\n\n t , x , y , contact , blocked \n"
        "# moving\n0, 0.1, 0.2, 0, false\n\n1, 0.3, 0.4, 1, TRUE\n"
    )
    path.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode())
    log = load_log(path)
    np.testing.assert_array_equal(log.t, [0.0, 1.0])
    np.testing.assert_array_equal(log.points, [[0.1, 0.2], [0.3, 0.4]])
    np.testing.assert_array_equal(log.blocked, [False, True])


def test_contact_written_as_float_is_accepted(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text("t,x,y,contact\n0,0,0,0.0\n1,0,0,1.0\n")
    np.testing.assert_array_equal(load_log(path).contact, [0, 1])


def _row(t="0.1", x="0.2", y="0.3", c="0", b="0"):
    return f"{t},{x},{y},{c},{b}\n"


HEAD = "t,x,y,contact,blocked\n"
FIRST = _row(t="0.0")

# (id, file text, line, column or None, a piece of the message)
BAD_CSV = [
    ("missing-y", "t,x,contact\n0,0,0\n", 1, "y", "missing required column"),
    ("missing-contact", "t,x,y\n0,0,0\n", 1, "contact", "missing required column"),
    ("missing-t", "x,y,contact\n0,0,0\n", 1, "t", "allowed columns: t, x, y, z, contact, blocked"),
    ("duplicate", "t,x,y,x,contact\n0,0,0,0,0\n", 1, "x", "duplicate column"),
    ("unknown", "t,x,y,contact,force\n0,0,0,0,0\n", 1, "force", "unknown column 'force'; allowed columns: t, x"),
    ("unknown-two", "t,x,y,contact,fx,fy\n0,0,0,0,0,0\n", 1, "fx", "unknown columns 'fx', 'fy'"),
    ("case-sensitive", "T,x,y,contact\n0,0,0,0\n", 1, "T", "unknown column 'T'"),
    ("trailing-comma", "t,x,y,contact,\n0,0,0,0,\n", 1, "", "unknown column ''"),
    ("too-few-cells", HEAD + FIRST + "0.1,0.2,0.3,0\n", 3, None, "expected 5 cells (t,x,y,contact,blocked), got 4"),
    ("too-many-cells", HEAD + FIRST + _row().strip() + ",7\n", 3, None, "expected 5 cells"),
    ("not-a-number", HEAD + FIRST + _row(x="abc"), 3, "x", "not a number: 'abc'; allowed: a number"),
    ("empty-cell", HEAD + FIRST + _row(y=""), 3, "y", "not a number: ''"),
    ("nan", HEAD + FIRST + _row(y="nan"), 3, "y", "must be a finite number"),
    ("inf-t", HEAD + FIRST + _row(t="inf"), 3, "t", "must be a finite number"),
    ("overflow", HEAD + FIRST + _row(x="1e400"), 3, "x", "got '1e400'"),
    ("contact-2", HEAD + FIRST + _row(c="2"), 3, "contact", "must be 0 or 1, got '2'"),
    ("contact-half", HEAD + FIRST + _row(c="0.5"), 3, "contact", "must be 0 or 1"),
    ("contact-word", HEAD + FIRST + _row(c="true"), 3, "contact", "not a number: 'true'; allowed: 0 or 1"),
    ("contact-nan", HEAD + FIRST + _row(c="nan"), 3, "contact", "must be 0 or 1"),
    ("blocked-2", HEAD + FIRST + _row(b="-1"), 3, "blocked", "must be 0 or 1 (or true/false), got '-1'"),
    ("blocked-word", HEAD + FIRST + _row(b="yes"), 3, "blocked", "allowed: 0, 1, true or false"),
    ("t-unsorted", HEAD + FIRST + _row(t="0.2") + _row(t="0.1"), 4, "t", "strictly increasing, got 0.1 after 0.2"),
    ("t-repeated", HEAD + FIRST + _row(t="0.1") + _row(t="0.1"), 4, "t", "(line 3)"),
    ("first-error-wins", HEAD + FIRST + _row(y="oops") + _row(t="zz"), 3, "y", "not a number: 'oops'"),
    ("lines-count-comments", "# robot\n\n" + HEAD + "# go\n" + FIRST + "\n" + _row(x="?"), 7, "x", "'?'"),
    ("header-only", HEAD, 1, None, "no readings after the header"),
    ("header-after-comments", "# nothing yet\n" + HEAD + "# end\n", 2, None, "no readings"),
]


@pytest.mark.parametrize(("text", "line", "col", "piece"), [c[1:] for c in BAD_CSV], ids=[c[0] for c in BAD_CSV])
def test_malformed_csv_names_the_line_and_column(tmp_path, text, line, col, piece):
    path = tmp_path / "log.csv"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_log(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}, line {line}: ")
    assert info.value.source == f"{path}, line {line}"
    assert info.value.key == col
    if col:  # an empty name ('' from a trailing comma) is named in the message only
        assert f": '{col}': " in msg
    assert piece in msg


@pytest.mark.parametrize(
    ("data", "line", "piece"),
    [
        (b"", None, "empty log"),
        (b"# just a comment\n\n   \n", None, "empty log"),
        (b"t,x,y,contact\n0,0,0,0\n0.1,\xff,0,0\n", 3, "not UTF-8 text (byte 0xff)"),
        (b't,x,y,contact\n0,0,0,0\n# note\n1,"0\n,2",0,0\n', 4, "a quoted cell spans lines"),
        (b"t,x,y,contact\n0,0,0,0\n1,0\x00,0,0\n", 3, "not a number: '0\\x00'"),
        (b't,x,y,contact\n0,0,0,0\n1,"0"5,0,0\n', 3, "does not parse as CSV"),
    ],
    ids=["empty", "comments-only", "not-utf8", "quoted-newline", "nul", "bad-quote"],
)
def test_malformed_csv_bytes(tmp_path, data, line, piece):
    path = tmp_path / "log.csv"
    path.write_bytes(data)
    with pytest.raises(ConfigError) as info:
        load_log(path)
    msg = str(info.value)
    assert "\n" not in msg and piece in msg
    assert info.value.source == (str(path) if line is None else f"{path}, line {line}")


def test_missing_file_unreadable_file_and_bad_suffix(tmp_path):
    with pytest.raises(ConfigError, match=r"nope\.csv: cannot read the file \(No such file"):
        load_log(tmp_path / "nope.csv")
    folder = tmp_path / "dir.csv"
    folder.mkdir()
    with pytest.raises(ConfigError, match=r"dir\.csv: cannot read the file"):
        load_log(folder)
    (tmp_path / "log.txt").write_text(GOOD)
    with pytest.raises(ConfigError, match=r"log\.txt: contact logs must end in \.csv or \.npz, got '\.txt'"):
        load_log(tmp_path / "log.txt")
    (tmp_path / "log").write_text(GOOD)
    with pytest.raises(ConfigError, match="got no suffix"):
        load_log(tmp_path / "log")


def test_upper_case_suffix_is_accepted(tmp_path):
    path = tmp_path / "LOG.CSV"
    path.write_text(GOOD)
    assert len(load_log(path)) == 2


# -- reading npz ---------------------------------------------------------------------------------
def _arrays(**change):
    a = {
        "t": np.array([0.0, 0.1, 0.2, 0.3, 0.4]),
        "x": np.array([0.1, 0.2, 0.3, 0.4, 0.5]),
        "y": np.array([0.5, 0.4, 0.3, 0.2, 0.1]),
        "contact": np.array([0, 0, 1, 1, 0], dtype=np.int8),
        "blocked": np.array([False, False, True, False, False]),
    }
    a.update(change)
    return {k: v for k, v in a.items() if v is not None}


def test_npz_reads_bool_and_int_columns(tmp_path):
    path = tmp_path / "log.npz"
    np.savez(path, **_arrays(contact=np.array([False, False, True, True, False]), z=np.arange(5)))
    log = load_log(path)
    assert log.dim == 3
    np.testing.assert_array_equal(log.contact, [0, 0, 1, 1, 0])
    np.testing.assert_array_equal(log.points[:, 2], np.arange(5.0))
    np.testing.assert_array_equal(log.blocked, [False, False, True, False, False])
    np.savez(path, **_arrays(blocked=None))
    assert load_log(path).blocked is None


BAD_NPZ = [
    ("missing", _arrays(contact=None), "contact", "missing required column"),
    ("unknown", _arrays(force=np.zeros(5)), "force", "unknown column 'force'"),
    ("not-1d", _arrays(t=np.zeros((5, 1))), "t", "must be a 1-D array, got shape (5, 1)"),
    ("scalar", _arrays(x=np.float64(1.0)), "x", "must be a 1-D array, got shape ()"),
    ("lengths", _arrays(y=np.zeros(4)), "y", "has 4 values but 't' has 5"),
    ("strings", _arrays(x=np.array(["a", "b", "c", "d", "e"])), "x", "must hold numbers, got dtype <U1"),
    ("bool-t", _arrays(t=np.array([False, True, True, True, True])), "t", "must hold numbers"),
    ("complex", _arrays(contact=np.zeros(5, complex)), "contact", "must hold bool or numbers"),
    (
        "nan",
        _arrays(x=np.array([0.1, 0.2, 0.3, np.nan, 0.5])),
        "x[3]",
        "must be a finite number (no NaN or infinity), got nan",
    ),
    ("inf", _arrays(t=np.array([0.0, 0.1, np.inf, 0.3, 0.4])), "t[2]", "got inf"),
    ("contact-2", _arrays(contact=np.array([0, 2, 0, 0, 0])), "contact[1]", "must be 0 or 1, got 2"),
    ("blocked-half", _arrays(blocked=np.array([0, 0, 0, 0, 0.5])), "blocked[4]", "must be 0 or 1"),
    ("t-repeated", _arrays(t=np.array([0.0, 0.1, 0.1, 0.3, 0.4])), "t[2]", "strictly increasing, got 0.1 after 0.1"),
    ("t-unsorted", _arrays(t=np.array([0.0, 0.1, 0.2, 0.4, 0.3])), "t[4]", "got 0.3 after 0.4"),
]


@pytest.mark.parametrize(("arrays", "key", "piece"), [c[1:] for c in BAD_NPZ], ids=[c[0] for c in BAD_NPZ])
def test_malformed_npz_names_the_array_and_index(tmp_path, arrays, key, piece):
    path = tmp_path / "log.npz"
    np.savez(path, **arrays)
    with pytest.raises(ConfigError) as info:
        load_log(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: '{key}': ")
    assert info.value.key == key
    assert piece in msg


def test_npz_that_is_empty_pickled_or_not_a_zip(tmp_path):
    path = tmp_path / "log.npz"
    np.savez(path, **{k: v[:0] for k, v in _arrays().items()})
    with pytest.raises(ConfigError, match=r"log\.npz: empty log"):
        load_log(path)
    np.savez(path, **_arrays(x=np.array([0.1, 0.2, None, 0.4, 0.5], dtype=object)))
    with pytest.raises(ConfigError, match=r"cannot read the file as \.npz"):
        load_log(path)
    path.write_bytes(b"t,x,y,contact\n0,0,0,0\n")
    with pytest.raises(ConfigError, match=r"cannot read the file as \.npz"):
        load_log(path)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name in ("t", "x", "y", "contact"):
            z.writestr(f"{name}.npy", b"not an array")
    path.write_bytes(buf.getvalue())
    with pytest.raises(ConfigError, match=r"cannot read the file as \.npz"):
        load_log(path)


# -- the ContactLog itself -----------------------------------------------------------------------
def test_contact_log_checks_what_it_is_given():
    t = np.arange(3.0)
    with pytest.raises(ConfigError, match="points must have shape"):
        ContactLog(t, np.zeros((3, 4)), np.zeros(3), None)
    with pytest.raises(ConfigError, match="contact must be 3 values"):
        ContactLog(t, np.zeros((3, 2)), np.array([0, 1, 2]), None)
    with pytest.raises(ConfigError, match="blocked must be 3 values"):
        ContactLog(t, np.zeros((3, 2)), np.zeros(3), np.zeros(2, bool))
    with pytest.raises(ConfigError, match="strictly increasing"):
        ContactLog(t[::-1], np.zeros((3, 2)), np.zeros(3), None)
    with pytest.raises(ConfigError, match="non-empty"):
        ContactLog(np.zeros(0), np.zeros((0, 2)), np.zeros(0), None)
    log = ContactLog([0, 1, 2], [[0, 0], [1, 1], [2, 2]], [0, 1, 1], [0, 1, 0])
    assert log.t.dtype == np.float64 and log.contact.dtype == np.int8 and log.blocked.dtype == np.bool_
    assert len(log) == 3 and log.dim == 2


@pytest.mark.parametrize("dim", [2, 3])
def test_bounds_contain_every_point_with_the_margin(dim):
    log = _random_log(dim, False, m=50, seed=3)
    log = ContactLog(log.t, np.random.default_rng(1).uniform(-2, 5, (50, dim)), log.contact, None)
    lo, hi = log.points.min(axis=0), log.points.max(axis=0)
    np.testing.assert_array_equal(log.bounds(0.0), np.stack([lo, hi], axis=1))
    b = log.bounds()
    assert b.shape == (dim, 2)
    assert np.all(b[:, 0] <= log.points.min(axis=0)) and np.all(b[:, 1] >= log.points.max(axis=0))
    np.testing.assert_allclose(b[:, 0], lo - 0.05 * (hi - lo))
    np.testing.assert_allclose(b[:, 1], hi + 0.05 * (hi - lo))


def test_bounds_of_a_line_or_a_point_are_at_least_1e_3_wide():
    log = ContactLog([0.0, 1.0], [[0.5, 0.2], [0.5, 0.9]], [0, 1], None)
    b = log.bounds()
    np.testing.assert_allclose(b[0], [0.5 - 5e-4, 0.5 + 5e-4])
    np.testing.assert_allclose(b[1], [0.2 - 0.035, 0.9 + 0.035])
    one = ContactLog([0.0], [[1.0, 2.0]], [1], None).bounds()
    np.testing.assert_allclose(one[:, 1] - one[:, 0], [1e-3, 1e-3])
    with pytest.raises(ValueError, match="margin"):
        log.bounds(-0.1)


# -- logs ergoprobe did not write: straight probing rays -----------------------------------------
@pytest.mark.parametrize("start", ["box", "circle"])
def test_ray_log_contacts_lie_on_the_surface_and_free_readings_outside(tmp_path, start):
    rows = ray_log_rows(SQUARE.sdf, SQUARE.bounds, n_rays=30, seed=1, start=start)
    path = write_ray_log(tmp_path / "rays.csv", rows, comment="lab robot, straight rays")
    log = load_log(path)
    assert log.dim == 2 and len(log) == len(rows)
    np.testing.assert_array_equal(log.t, [r["t"] for r in rows])
    np.testing.assert_array_equal(log.points, [[r["x"], r["y"]] for r in rows])
    d = SQUARE.sdf(log.points)
    hit = log.contact == 1
    assert hit.sum() >= 3 * 25  # nearly every ray aimed at the centre hits the square
    assert np.max(np.abs(d[hit])) < 1e-6
    assert np.all(d[~hit] > 0)
    np.testing.assert_array_equal(log.blocked, hit)
    # each stop is held for 3 to 5 readings at one point, at the sample rate
    edges = np.flatnonzero(np.diff(np.r_[0, log.contact, 0]))
    runs = edges[1::2] - edges[::2]
    assert len(runs) >= 25 and runs.min() >= 3 and runs.max() <= 5
    for a, n in zip(edges[::2], runs, strict=True):
        assert np.all(log.points[a : a + n] == log.points[a])
    np.testing.assert_allclose(np.diff(log.t), 0.01)
    # free readings move at the probing speed
    step = np.linalg.norm(np.diff(log.points, axis=0), axis=1)
    both_free = ~hit[:-1] & ~hit[1:] & (step < 0.1)
    np.testing.assert_allclose(step[both_free], 0.2 * 0.01, rtol=1e-9)


def test_ray_log_without_blocked_and_with_word_booleans(tmp_path):
    rows = ray_log_rows(SQUARE.sdf, SQUARE.bounds, n_rays=5, seed=2)
    plain = load_log(write_ray_log(tmp_path / "plain.csv", rows, blocked=False))
    assert plain.blocked is None
    assert plain.contact.sum() > 0
    assert (tmp_path / "plain.csv").read_text().splitlines()[0] == "t,x,y,contact"
    words = load_log(write_ray_log(tmp_path / "words.csv", rows, words=True))
    assert "true" in (tmp_path / "words.csv").read_text()
    np.testing.assert_array_equal(words.blocked, words.contact == 1)


def test_rays_that_miss_end_at_the_far_side():
    b = np.array([[0.0, 1.0], [0.0, 1.0]])
    rows = ray_log_rows(lambda p: np.ones(len(p)), b, n_rays=4, rate=50.0, speed=0.5, seed=4)
    assert all(r["contact"] == 0 for r in rows)
    pts = np.array([[r["x"], r["y"]] for r in rows])
    jumps = np.flatnonzero(np.linalg.norm(np.diff(pts, axis=0), axis=1) > 0.5 / 50.0 + 1e-9)
    assert len(jumps) == 3  # four rays
    for end in [*jumps, len(pts) - 1]:  # the last reading of a ray is within one step of the border
        assert np.min(np.r_[pts[end], 1.0 - pts[end]]) <= 0.5 / 50.0 + 1e-12


def test_3d_ray_log_on_a_sphere(tmp_path):
    centre, radius = np.array([0.5, 0.5, 0.5]), 0.2

    def sphere(p):
        return np.linalg.norm(p - centre, axis=1) - radius

    rows = ray_log_rows(sphere, [[0, 1]] * 3, n_rays=10, seed=5)
    path = write_ray_log(tmp_path / "sphere.csv", rows)
    assert path.read_text().splitlines()[0] == "t,x,y,z,contact,blocked"
    log = load_log(path)
    assert log.dim == 3
    hit = log.contact == 1
    assert hit.sum() >= 30
    assert np.max(np.abs(sphere(log.points[hit]))) < 1e-6
    assert np.all(sphere(log.points[~hit]) > 0)
    b = log.bounds()
    assert np.all((b[:, :1] <= log.points.T) & (log.points.T <= b[:, 1:]))


def test_columns_listed_in_the_order_save_writes():
    assert COLUMNS == ("t", "x", "y", "z", "contact", "blocked")
