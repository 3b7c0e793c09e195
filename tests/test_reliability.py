"""Issue 20: every bad input is a one-line error naming the file and the key, valid input
never crashes, files are written atomically, memory of a run is bounded.

The inputs are the ones the issue lists; the hostile documents of the fuzz test live in
``test_fuzz.py`` and its corpus in ``tests/corpus``.
"""

from __future__ import annotations

import contextlib
import errno
import io
import json
import os
from pathlib import Path

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe._key_lines import json_key_lines, toml_key_lines
from ergoprobe._rows import Rows
from ergoprobe.budget import MAX_SNAPSHOTS
from ergoprobe.cli import main
from ergoprobe.errors import ConfigError, OutputError
from ergoprobe.record import atomic_write_bytes, prepare_output_dir
from ergoprobe.validate import read_document, short
from ergoprobe.world.scene import load_scene, scene_from_dict
from ergoprobe.world.shapes import normalise_polygon

ROOT = Path(__file__).resolve().parents[1]


def cli(*args: str) -> tuple[int, str, str]:
    """``ergoprobe ARGS`` in this process: status, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(list(args))
        except SystemExit as exc:  # argparse
            rc = int(exc.code or 0)
    return rc, out.getvalue(), err.getvalue()


def one_line_error(rc: int, err: str, *needles: str) -> str:
    """Assert a clean rejection: status 2, one line, short, with each needle; return it."""
    assert rc == 2, err
    lines = err.strip("\n").split("\n")
    assert len(lines) == 1, err[:2000]
    assert len(lines[0]) <= 450 and "Traceback" not in err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


# -- documents ----------------------------------------------------------------------------------
CONFIG_CASES = [
    ("esac:\n  T: .inf\n", "'esac.T'", "finite"),
    ("esac:\n  R: .nan\n", "'esac.R'", "finite"),
    ("esac:\n  q: .inf\n", "'esac.q'", "finite"),
    ("esac:\n  alpha_d: -.inf\n", "'esac.alpha_d'", "finite"),
    ("position_noise: .inf\n", "'position_noise'", "finite"),
    ('esac:\n  R: "abc"\n', "'esac.R'", "'abc'"),
    ("esac:\n  R: [1, 2, 3]\n", "'esac.R'", "one per control"),
    ('noise: "x"\n', "'noise'", "number"),
    ("K: 1" + "0" * 400 + "\n", "'K'", "magnitude"),
    ("K: 100000\n", "'K'", "<= 64"),
    ("target_cells: 1000000\n", "'target_cells'", "<= 2000"),
    ("svm:\n  cell: 1.0e-6\n", "'svm.cell'", "2000 per axis"),
    ("dt: 1.0e-12\n", "'dt'", ">= 1e-05"),
    ("svm:\n  sigma: 1e-3\n  sigma: 2\n", "line 3", "duplicate key"),
    ("a: [\n", "line 2", "not valid YAML"),
    ("x: !!python/object/apply:os.system ['true']\n", "line 1", "could not determine a constructor"),
    ("K: " + "[" * 60 + "]" * 60 + "\n", "nested deeper", ""),
    ("noise: 0.1\nesac:\n  T: -1\n", "line 3", "'esac.T'"),
]


@pytest.mark.parametrize("text, key, needle", CONFIG_CASES, ids=[c[1] + c[2] for c in CONFIG_CASES])
def test_bad_config_files_one_line(tmp_path, text, key, needle):
    p = tmp_path / "c.yaml"
    p.write_text(text)
    rc, _, err = cli("run", "square", "--config", str(p), "--duration", "0.05", "--out", str(tmp_path / "o"))
    one_line_error(rc, err, str(p), key, needle)
    assert not (tmp_path / "o" / "result.npz").exists()  # refused before any work


def test_yaml_11_exponent_is_a_number(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("svm:\n  sigma: 5e-2\ntarget:\n  uniform: 1E-1\n")
    cfg = ep.load_config(p)
    assert cfg.svm.sigma == 0.05 and cfg.target.uniform == 0.1


def test_alias_bomb_refused_fast_and_not_echoed(tmp_path):
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i, name in enumerate("bcdefgh"):
        prev = "abcdefg"[i]
        lines.append(f"{name}: &{name} [" + ",".join([f"*{prev}"] * 9) + "]")
    lines.append("K: [" + ",".join(["*h"] * 9) + "]")
    p = tmp_path / "bomb.yaml"
    p.write_text("\n".join(lines) + "\n")
    rc, _, err = cli("config", "check", str(p))
    line = one_line_error(rc, err, "aliases expanded")
    assert "lol" not in line


def test_non_utf8_and_json_duplicates(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_bytes(b"bounds: [[0, 1], [0, 1]]\nname: \xff\xfe\n")
    one_line_error(*cli("config", "check", str(p))[::2], "not UTF-8", "line 2")
    q = tmp_path / "c.json"
    q.write_text('{"K": 3, "K": 4}')
    one_line_error(*cli("config", "check", str(q))[::2], "'K'", "duplicate")


KEY_LINE_CASES = [
    ("c.json", '{\n  "K": 8,\n  "esac": {"T": "abc"}\n}\n', 3),
    ("c.json", '{"K": 8, "esac": {"T": "abc"}}', 1),
    ("c.toml", 'K = 8\n\n[esac]\nT = "abc"\n', 4),
    ("c.toml", 'K = 8\nesac = { q = 1.0, T = "abc" }\n', 2),
    ("c.toml", 'K = 8\nesac.T = "abc"\n', 2),
    ("c.toml", '[esac]\nR = [\n  1.0,\n  "x",\n]\n', 2),
]


@pytest.mark.parametrize("name, text, line", KEY_LINE_CASES)
def test_json_and_toml_errors_name_the_key_line(tmp_path, name, text, line):
    p = tmp_path / name
    p.write_text(text)
    rc, _, err = cli("config", "check", str(p))
    one_line_error(rc, err, f"{p}, line {line}: 'esac.")


def test_toml_key_lines_past_strings_arrays_and_arrays_of_tables():
    text = (
        'notes = """\n[esac]\nT = 1\n"""\n'  # a multi-line string is not a table
        "dims = [\n  [1, 2],\n  {a = 1},\n]\n"  # nor are the lines of a multi-line array
        '[[objects]]\ntype = "circle" # [x]\n[objects.extra]\nr = 1\n'
        "[[objects]]\n'type' = \"box\"\n[esac]\nT = 2\n"
    )
    lines = toml_key_lines(text)
    assert lines == {
        "notes": 1, "dims": 5, "objects[0]": 9, "objects[0].type": 10, "objects[0].extra": 11,
        "objects[0].extra.r": 12, "objects[1]": 13, "objects[1].type": 14, "esac": 15, "esac.T": 16,
    }  # fmt: skip
    assert json_key_lines('[{"a": {"b": [1, {"c": 2}]}},\n {"a": 1}]') == {
        "[0]": 1, "[0].a": 1, "[0].a.b": 1, "[0].a.b[0]": 1, "[0].a.b[1]": 1, "[1]": 2, "[1].a": 2,
    }  # fmt: skip


def test_huge_value_is_shortened():
    assert len(short("x" * 10**6)) <= 60
    assert len(short([[1.0] * 1000] * 1000)) <= 60
    e = ConfigError("got " + "y" * 10**5, source="f.yaml", key="k")
    assert len(str(e)) <= 400 and "\n" not in str(e)


SCENE_CASES = [
    ("bounds: abc\n", "'bounds'"),
    ("bounds: [[0, 1], [0, 1, 2]]\n", "'bounds[1]'"),
    ("bounds: {a: 1}\n", "'bounds'"),
    ('bounds: [[0, 1], ["0", 1]]\n', "'bounds[1]'"),
    ("bounds: [[0, 1], [0, 1]]\nstart: [true, 0.1]\n", "'start'"),
    ("bounds: [[0, 1], [0, 1]]\nstart: '0.1'\n", "'start'"),
    ("bounds: [[0, 1], [0, 1]]\ndim: 2.5\n", "'dim'"),
]


@pytest.mark.parametrize("head, key", SCENE_CASES)
def test_bad_scene_keys_one_line(tmp_path, head, key):
    p = tmp_path / "s.yaml"
    p.write_text(head + "objects: [{type: circle, center: [0.5, 0.5], radius: 0.1}]\n")
    one_line_error(*cli("config", "check", str(p))[::2], str(p), key)


@pytest.mark.parametrize(
    "obj, needle",
    [
        ("{type: [circle], center: [0.5, 0.5], radius: 0.1}", "unknown object type"),
        ("{type: circle, center: [0.5, '0.5'], radius: 0.1}", "'objects[0].center'"),
        ("{type: circle, center: [0.5, 0.5], radius: 1e-3}", "evaluation cells"),
        ("{type: polygon, vertices: [[0.2, 0.2], [0.8, 0.8], [0.8, 0.2], [0.2, 0.8]]}", "cross"),
        ("{type: polygon, vertices: [[0.2, 0.2], [0.5, 0.2], [0.8, 0.2]]}", "no area"),
        ("{type: polygon, vertices: [[0.2, 0.2], [0.2, 0.2], [0.2, 0.2]]}", "3 distinct"),
        ("{type: polygon, vertices: [[0.2, 0.2], [0.5, 0.5], [0.8, 0.2], [0.5, 0.5], [0.5, 0.8]]}", "touches"),
    ],
)
def test_bad_objects_one_line(tmp_path, obj, needle):
    p = tmp_path / "s.yaml"
    p.write_text(f"bounds: [[0, 1], [0, 1]]\nstart: [0.05, 0.95]\nobjects:\n  - {obj}\n")
    rc, _, err = cli("run", str(p), "--duration", "0.05", "--out", str(tmp_path / "o"), "--quiet")
    one_line_error(rc, err, str(p), needle)


def test_huge_workspace_refused_with_the_memory_number(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("bounds: [[0, 1000], [0, 1000]]\nobjects: [{type: circle, center: [500, 500], radius: 100}]\n")
    line = one_line_error(*cli("run", str(p), "--duration", "0.05", "--out", str(tmp_path / "o"))[::2], "svm.cell")
    assert "133334" in line  # the grid it would need
    p.write_text("bounds: [[0, 100], [0, 100]]\nobjects: [{type: circle, center: [50, 50], radius: 10}]\n")
    cfg = tmp_path / "c.yaml"
    cfg.write_text("svm:\n  cell: 0.06\n")  # 1667 cells per axis: each fits, the 2.8e6 cells in all do not
    assert cli("config", "check", str(cfg))[0] == 0  # the file itself is fine
    rc, _, err = cli("run", str(p), "--config", str(cfg), "--duration", "0.05", "--out", str(tmp_path / "o"))
    one_line_error(rc, err, str(cfg), "'svm.cell'", "2.78e+06 cells", "at least 0.1")


def test_too_many_objects(tmp_path):
    objs = "\n".join(f"  - {{type: circle, center: [{0.02 + 0.0009 * i:.4f}, 0.5], radius: 0.01}}" for i in range(300))
    p = tmp_path / "s.yaml"
    p.write_text(f"bounds: [[0, 1], [0, 1]]\nobjects:\n{objs}\n")
    one_line_error(*cli("config", "check", str(p))[::2], "at most 256")


# -- valid input that crashed ----------------------------------------------------------------------
def test_closed_ring_polygon_runs_like_the_open_one(tmp_path):
    tri = [[0.3, 0.3], [0.7, 0.3], [0.5, 0.7]]
    base = {"bounds": [[0, 1], [0, 1]], "start": [0.1, 0.1]}
    open_ = scene_from_dict({**base, "objects": [{"type": "polygon", "vertices": tri}]})
    ring = scene_from_dict({**base, "objects": [{"type": "polygon", "vertices": [*tri, tri[0]]}]})
    rep = scene_from_dict({**base, "objects": [{"type": "polygon", "vertices": [tri[0], *tri, tri[2]]}]})
    assert np.array_equal(open_.objects[0].vertices, ring.objects[0].vertices)
    assert np.array_equal(open_.objects[0].vertices, rep.objects[0].vertices)
    pts = np.random.default_rng(0).uniform(0, 1, (500, 2))
    assert np.all(np.isfinite(ring.sdf(pts)))
    cfg = ep.RunConfig(duration=2.0)
    a, b = ep.simulate(open_, cfg, seed=1), ep.simulate(ring, cfg, seed=1)
    assert np.array_equal(a.arrays["x"], b.arrays["x"]) and a.metrics["iou"] == b.metrics["iou"]
    assert a.metrics["area_error"] is not None


def test_normalise_polygon_reasons():
    sq = np.array([[0.0, 0], [1, 0], [1, 1], [0, 1]])
    assert np.array_equal(normalise_polygon(np.vstack([sq, sq[:1]])), sq)
    for bad, why in (
        (np.array([[0.0, 0], [1, 0], [0, 0]]), "3 distinct"),
        (np.array([[0.0, 0], [1, 1], [1, 0], [0, 1]]), "cross"),
        (np.array([[0.0, 0], [1, 0], [2, 0]]), "no area"),
    ):
        with pytest.raises(ValueError, match=why):
            normalise_polygon(bad)


def test_scene_file_without_a_start_on_a_vertex(tmp_path):
    """The README's example without its optional start: the default start (10 % in from
    the corner) is the triangle's vertex [0.1, 0.1]; another free start is taken."""
    text = (ROOT / "README.md").read_text()
    block = text.split("## Scene files", 1)[1].split("```yaml\n", 1)[1].split("```", 1)[0]
    p = tmp_path / "readme.yaml"
    p.write_text("\n".join(ln for ln in block.splitlines() if not ln.startswith("start:")) + "\n")
    sc = load_scene(p)
    assert sc.sdf(sc.start[None])[0] > 0
    assert cli("config", "check", str(p))[0] == 0


def test_3d_run_before_first_contact_and_one_tick_run(tmp_path):
    rc, out, err = cli("run", "torus", "--duration", "0.1", "--out", str(tmp_path / "t"), "--quiet")
    assert rc == 0, err
    assert "volume IoU 0.000" in out and (tmp_path / "t" / "summary.png").stat().st_size > 1000
    m = json.loads((tmp_path / "t" / "metrics.json").read_text())
    assert m["first_contact_s"] is None
    rc, _, err = cli("run", "square", "--duration", "0.01", "--out", str(tmp_path / "s"), "--quiet")
    assert rc == 0, err
    one_line_error(*cli("run", "square", "--duration", "0.004")[::2], "--duration", "one control period")


# -- files -------------------------------------------------------------------------------------------
def test_output_paths_one_line(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    for out in (f, Path("/dev/null"), f / "sub", tmp_path / ("x" * 300)):
        rc, _, err = cli("run", "square", "--duration", "0.05", "--out", str(out), "--quiet")
        one_line_error(rc, err)
    with pytest.raises(OutputError, match="not a directory"):
        prepare_output_dir(f)


class _Full:
    """A file object whose writes fail like a full disk after ``room`` bytes."""

    def __init__(self, fd: int, mode: str, room: int = 100, code: int = errno.ENOSPC):
        self.fh, self.room, self.code = os.fdopen(fd, mode), room, code

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.fh.close()

    def write(self, data: bytes) -> int:
        self.fh.write(data[: self.room])
        raise OSError(self.code, os.strerror(self.code))

    def flush(self) -> None:
        self.fh.flush()

    def fileno(self) -> int:
        return self.fh.fileno()

    def __getattr__(self, name: str):  # tell, seek, seekable: as the real file
        return getattr(self.fh, name)


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS, errno.EACCES])
def test_failed_write_keeps_the_earlier_file(tmp_path, code):
    p = tmp_path / "summary.png"
    p.write_bytes(b"earlier")
    with pytest.raises(OutputError) as exc:
        atomic_write_bytes(p, b"new" * 1000, opener=lambda fd, mode: _Full(fd, mode, code=code))
    assert os.strerror(code) in str(exc.value) and "\n" not in str(exc.value)
    assert p.read_bytes() == b"earlier"
    assert list(tmp_path.iterdir()) == [p]  # no temporary file left


def test_disk_full_during_a_run_is_one_line_and_keeps_results(tmp_path, monkeypatch):
    out = tmp_path / "run"
    assert cli("run", "square", "--duration", "0.3", "--out", str(out), "--quiet")[0] == 0
    before = {f.name: f.read_bytes() for f in out.iterdir()}
    (out / ".summary.png.abc123.tmp").write_bytes(b"stale")  # a killed earlier write

    import ergoprobe.record as record

    real = record.atomic_write  # every write of a run goes through it: arrays, JSON, figures
    monkeypatch.setattr(record, "atomic_write", lambda path, write, opener=None: real(path, write, _Full))
    rc, _, err = cli("run", "square", "--duration", "0.3", "--seed", "5", "--out", str(out), "--quiet")
    one_line_error(rc, err, "No space left on device", "unchanged")
    assert {f.name: f.read_bytes() for f in out.iterdir()} == before  # stale .tmp removed too


def test_plot_of_broken_run_dirs(tmp_path):
    out = tmp_path / "r"
    assert cli("run", "square", "--duration", "0.2", "--out", str(out), "--quiet")[0] == 0
    npz = (out / "result.npz").read_bytes()
    (out / "result.npz").write_bytes(npz[: len(npz) // 2])
    one_line_error(*cli("plot", str(out))[::2], "result.npz")
    (out / "result.npz").write_bytes(npz)
    (out / "config.json").write_text('{"scene": ')
    one_line_error(*cli("plot", str(out))[::2], "config.json", "line")
    (out / "config.json").write_text("[1, 2]")
    one_line_error(*cli("plot", str(out))[::2], "config.json")


# -- memory ------------------------------------------------------------------------------------------
def test_snapshots_are_thinned_to_a_bound():
    """A run of 1.5 x MAX_SNAPSHOTS snapshot periods keeps at most MAX_SNAPSHOTS, evenly
    spaced, and the last tick's."""
    cfg = ep.RunConfig(duration=0.02 * 1.5 * MAX_SNAPSHOTS, snapshot_every=0.02)
    a = ep.simulate(load_scene("square"), cfg, seed=0).arrays
    t = a["snap_t"]
    assert len(t) <= MAX_SNAPSHOTS and len(a["snap_P"]) == len(t)
    assert np.allclose(np.diff(t[:-1]), 0.04) and t[-1] == pytest.approx(a["t"][-1])


def test_growing_rows_equal_the_concatenation_and_stay_read_only():
    rows, blocks = Rows((2,)), [np.full((m, 2), float(m)) for m in (3, 1000, 0, 700, 1)]
    first = None
    for b in blocks:
        rows.extend(b)
        first = rows.view() if first is None else first
    rows.append(np.array([7.0, 8.0]))
    assert np.array_equal(rows.view(), np.concatenate([*blocks, [[7.0, 8.0]]]))
    assert np.array_equal(first, blocks[0]) and not rows.view().flags.writeable
    assert len(rows) == 1705 and rows.nbytes <= 1.5 * 1705 * 16 + 16


def test_chunked_binning_equals_the_whole():
    """``cell_counts`` and ``coverage`` bin by chunks; the counts are those of all points at once."""
    from ergoprobe.explorer import CHUNK, cell_counts
    from ergoprobe.grid import Grid
    from ergoprobe.metrics import coverage

    X = np.random.default_rng(0).uniform(-0.1, 1.1, (2 * CHUNK + 5, 2))
    b = np.array([[0.0, 1.0], [0.0, 1.0]])
    g = Grid.regular(b, 50)
    assert np.array_equal(cell_counts(g, X), np.bincount(g.cell_index(X), minlength=g.size).astype(float))
    for m in (300, len(X)):
        assert coverage(X[:m], b) == np.unique(g.cell_index(X[:m])).size / g.size


def test_npz_is_streamed_and_is_what_numpy_writes():
    """``write_npz`` writes the bytes of ``numpy.savez_compressed``, strided views included."""
    import zipfile

    from ergoprobe.record import write_npz

    x = np.random.default_rng(0).normal(size=(70_000, 4))
    a = {"x": x, "sample_pos": x[:, :2], "level": np.array(0.5), "none": np.empty((0, 2)),
         "P": np.ones((3, 10, 10), np.float32), "y": np.arange(7, dtype=np.int8)}  # fmt: skip
    mine, theirs = io.BytesIO(), io.BytesIO()
    write_npz(mine, a)
    np.savez_compressed(theirs, **a)
    assert mine.getvalue() == theirs.getvalue()
    with zipfile.ZipFile(mine) as z:
        assert z.namelist() == [f"{k}.npy" for k in a]


@pytest.fixture
def ctrl_c_raises():
    """Python's own SIGINT handler for the test: ``_thread.interrupt_main`` does nothing while
    SIGINT is ignored, as in a suite started in the background (``nohup ... &``)."""
    import signal

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_call_beside_returns_raises_and_survives_an_interrupt(ctrl_c_raises):
    """A call beside the main thread returns its value or raises its error there; Ctrl-C
    while it runs interrupts the wait at once, the call runs on (``calls_running``), and the
    next call gets its own result, not the interrupted one's."""
    import _thread
    import threading
    import time

    from ergoprobe._threads import call_beside, calls_running

    assert call_beside(divmod, 7, 2) == (3, 1)
    with pytest.raises(ZeroDivisionError):
        call_beside(divmod, 1, 0)
    threading.Timer(0.1, _thread.interrupt_main).start()
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        call_beside(time.sleep, 1.0)
    assert time.monotonic() - t0 < 0.5 and calls_running()
    assert call_beside(divmod, 9, 4) == (2, 1)
    t0 = time.monotonic()
    while calls_running() and time.monotonic() - t0 < 5:
        time.sleep(0.05)
    assert not calls_running()


def _without_timing(a: dict) -> dict:
    return {k: v for k, v in a.items() if k not in ("ctrl_ms", "step_ms", "est_ms")}


def test_sample_pos_is_a_view_of_x_until_a_reading_differs():
    """Noise-free, the sensed positions are the true ones and take no memory of their own;
    with position noise they are their own array, as the readings gave them."""
    a = ep.simulate(load_scene("square"), ep.RunConfig(duration=0.5), seed=0).arrays
    assert np.shares_memory(a["sample_pos"], a["x"]) and np.array_equal(a["sample_pos"], a["x"][:, :2])
    b = ep.simulate(load_scene("square"), ep.RunConfig(duration=0.5, position_noise=0.005), seed=0).arrays
    d = np.abs(b["sample_pos"] - b["x"][:, :2])
    assert not np.shares_memory(b["sample_pos"], b["x"]) and 0 < d.max() < 0.05
    assert b["ctrl_ms"].dtype == np.float32 and b["step_ms"].dtype == np.float32


@pytest.mark.parametrize("changes", [{}, {"position_noise": 0.005, "estimator_lag": 0.05}], ids=["plain", "noisy-lag"])
def test_updates_beside_the_main_thread_change_nothing(changes):
    """An update made on a thread beside the main one (Ctrl-C acts during it) gives the run it
    gives when made in the calling thread (a run in another thread calls it directly); the
    same seed gives the same arrays, bit for bit."""
    import threading

    cfg = ep.RunConfig(duration=1.5, **changes)
    here = _without_timing(ep.simulate(load_scene("square"), cfg, seed=4).arrays)
    box = {}
    t = threading.Thread(target=lambda: box.update(ep.simulate(load_scene("square"), cfg, seed=4).arrays))
    t.start()
    t.join()
    there = _without_timing(box)
    assert here.keys() == there.keys()
    for k in here:
        assert here[k].dtype == there[k].dtype and np.array_equal(here[k], there[k], equal_nan=True), k


def test_what_grows_with_a_run_is_under_120_bytes_a_tick():
    """The arrays that grow with the run's length (one row per tick, the samples, the updates),
    their buffers' room included: an hour (360,000 ticks) then holds at most 43 MB of them."""
    from ergoprobe.bench import growing_bytes

    a = ep.simulate(load_scene("square"), ep.RunConfig(duration=20.0, snapshot_every=5.0), seed=0).arrays
    per_tick = growing_bytes(a, len(a["t"])) / len(a["t"])
    assert 67 <= per_tick <= 120, per_tick  # t, x, u, y, contact, object_hit, 2 float32 timings: 67 B


# -- documents of the README and docs ----------------------------------------------------------------
def _scene_blocks() -> list[tuple[str, str]]:
    out = []
    for md in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for i, block in enumerate(md.read_text().split("```yaml\n")[1:]):
            body = block.split("```", 1)[0]
            if "objects:" in body:
                out.append((f"{md.name}#{i}", body))
    return out


def _blocks(lang: str) -> list[tuple[str, str]]:
    out = []
    for md in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for i, block in enumerate(md.read_text().split(f"```{lang}\n")[1:]):
            out.append((f"{md.name}#{i}", block.split("```", 1)[0]))
    return out


def test_documented_commands_parse():
    """Every ``ergoprobe ...`` line of a shell block in the README and docs parses."""
    import shlex

    from ergoprobe.cli import _parser

    lines = [
        (name, ln.split("#")[0].strip())
        for name, body in _blocks("bash") + _blocks("sh") + _blocks("")
        for ln in body.splitlines()
        if ln.strip().startswith("ergoprobe ") and "[" not in ln and "|" not in ln
    ]
    assert len(lines) >= 5
    for name, ln in lines:
        try:
            _parser().parse_args(shlex.split(ln)[1:])
        except SystemExit as exc:  # --help / --version exit 0
            assert exc.code == 0, f"{name}: {ln}"


@pytest.mark.parametrize(
    "name, body", [b for b in _blocks("python") if b[1].startswith("import ergoprobe")], ids=lambda v: str(v)[:20]
)
def test_documented_python_blocks_run(tmp_path, monkeypatch, name, body):
    """The README's and docs' self-contained Python blocks run (durations cut to 0.3 s)."""
    import re

    monkeypatch.chdir(tmp_path)
    exec(compile(re.sub(r"duration=[0-9.]+", "duration=0.3", body), name, "exec"), {})


@pytest.mark.parametrize("name, body", _scene_blocks(), ids=[n for n, _ in _scene_blocks()])
def test_documented_scene_files_run(tmp_path, name, body):
    import yaml

    data = yaml.safe_load(body)
    data["objects"] = [o for o in data["objects"] if o.get("type") != "mesh"]  # a mesh needs its file
    p = tmp_path / "scene.yaml"
    p.write_text(yaml.safe_dump(data))
    rc, _, err = cli("run", str(p), "--duration", "0.1", "--out", str(tmp_path / "o"), "--quiet")
    assert rc == 0, f"{name}: {err}"


def test_strict_reader_reads_what_safe_load_reads(tmp_path):
    """Apart from its refusals (and YAML 1.1's ``1e-3``), the reader gives yaml.safe_load's data."""
    import yaml

    text = (ROOT / "README.md").read_text().split("## Scene files", 1)[1].split("```yaml\n", 1)[1]
    text = text.split("```", 1)[0] + "extra: {a: [1, 2.5, .inf, null, true, 'x'], b: &r [3], c: *r}\n"
    p = tmp_path / "d.yaml"
    p.write_text(text)
    doc = read_document(p)
    assert doc.data == yaml.safe_load(text)
    assert doc.lines["objects[1]"] == 1 + text.splitlines().index(
        next(ln for ln in text.splitlines() if "type: box" in ln)
    )
