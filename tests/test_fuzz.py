"""Fuzzing of scene and configuration documents through the command line's entry point.

Hypothesis writes documents (valid, nearly valid and hostile: wrong types, huge and tiny
numbers, NaN and inf, deep nesting, random bytes) to files and calls ``ergoprobe run`` or
``ergoprobe config check`` on them in this process (:func:`ergoprobe.cli.main`). Every
outcome must be a finished run (status 0, its files written) or a one-line error (status 2);
any other exception, a run past the deadline or a message of several lines fails. The
documents that once failed are kept in ``tests/corpus`` and replayed by
:func:`test_corpus` (``ok-*`` must run, ``bad-*`` must be refused in one line).

Runs are tiny (0.05 s) and the search is derandomized, so CI sees the same examples.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import signal
import tomllib
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ergoprobe._key_lines import json_key_lines, toml_key_lines
from ergoprobe.cli import main

CORPUS = Path(__file__).parent / "corpus"
#: Seconds one example may take (a hang fails the test instead of stalling the suite).
DEADLINE_S = 60
#: ``ERGOPROBE_FUZZ_EXAMPLES=500`` searches longer, with fresh random examples (to hunt, not in CI).
_HUNT = int(os.environ.get("ERGOPROBE_FUZZ_EXAMPLES", "0"))
FUZZ = settings(
    max_examples=_HUNT or 15,
    deadline=None,  # the alarm below is the deadline: a run also draws its figure
    derandomize=not _HUNT,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture],
    database=None,
)


class Hang(Exception):
    """An example ran past :data:`DEADLINE_S`."""


def _alarm(signum, frame):
    raise Hang(f"no outcome within {DEADLINE_S} s")


def run_cli(args: list[str]) -> tuple[int, str]:
    """``ergoprobe ARGS`` in this process under the deadline: status and stderr."""
    err = io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(DEADLINE_S)
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            try:
                rc = main(args)
            except SystemExit as exc:
                rc = int(exc.code or 0)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return rc, err.getvalue()


def assert_clean(rc: int, err: str, out: Path | None = None) -> None:
    """A finished run (its result written) or a one-line error."""
    if rc == 0:
        if out is not None:
            assert (out / "result.npz").exists() and (out / "metrics.json").exists()
        return
    assert rc == 2, f"status {rc}: {err[-2000:]}"
    lines = err.strip("\n").split("\n")
    assert len(lines) == 1, f"{len(lines)} lines: {err[:3000]}"
    assert lines[0].startswith("ergoprobe: error: ") and len(lines[0]) <= 450, lines[0][:600]


# -- values ---------------------------------------------------------------------------------------
finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)
hostile_scalar = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.sampled_from([0, -1, 1e-300, 1e300, 10**400, True, False, None, "", "x", "1e-3", "nan", [], {}]),
    st.text(max_size=30),
)


def nested(depth: int) -> st.SearchStrategy:
    """A list nested ``depth`` deep."""
    return st.just(0).map(lambda x, d=depth: json.loads("[" * d + "0" + "]" * d))


hostile = st.one_of(
    hostile_scalar,
    st.lists(hostile_scalar, max_size=5),
    st.lists(st.lists(hostile_scalar, max_size=3), max_size=3),
    st.dictionaries(st.text(max_size=5), hostile_scalar, max_size=3),
    st.integers(min_value=20, max_value=60).flatmap(nested),
)

# -- scenes --------------------------------------------------------------------------------------
unit = st.floats(min_value=0.25, max_value=0.75)
radius = st.floats(min_value=0.03, max_value=0.2)


@st.composite
def polygon(draw) -> dict:
    import math

    k = draw(st.integers(3, 8))
    c, r = (draw(unit), draw(unit)), draw(radius)
    ph = draw(st.floats(0, 6.28))
    v = [
        [c[0] + r * math.cos(ph + 2 * math.pi * i / k), c[1] + r * math.sin(ph + 2 * math.pi * i / k)] for i in range(k)
    ]
    if draw(st.booleans()):
        v.append(list(v[0]))  # a closed ring
    if draw(st.booleans()):
        v.insert(1, list(v[1]))  # a repeated vertex
    return {"type": "polygon", "vertices": v}


obj2d = st.one_of(
    st.builds(lambda x, y, r: {"type": "circle", "center": [x, y], "radius": r}, unit, unit, radius),
    st.builds(
        lambda x, y, w, h, a: {"type": "box", "center": [x, y], "size": [w, h], "angle": a},
        unit,
        unit,
        radius,
        radius,
        finite,
    ),
    st.builds(lambda x, y, a, b: {"type": "ellipse", "center": [x, y], "axes": [a, b]}, unit, unit, radius, radius),
    polygon(),
)
obj3d = st.one_of(
    st.builds(lambda x, y, z, r: {"type": "sphere", "center": [x, y, z], "radius": r}, unit, unit, unit, radius),
    st.builds(
        lambda x, y, z, R, r: {"type": "torus", "center": [x, y, z], "major_radius": R, "minor_radius": r},
        unit,
        unit,
        unit,
        st.floats(0.1, 0.2),
        st.floats(0.04, 0.08),
    ),
)


@st.composite
def scene_doc(draw) -> dict:
    """A valid-looking scene; often with one value replaced by a hostile one."""
    dim = draw(st.sampled_from([2, 2, 3]))
    objs = draw(st.lists(obj2d if dim == 2 else obj3d, min_size=1, max_size=3))
    doc = {"bounds": [[0, 1]] * dim, "objects": objs}
    if draw(st.booleans()):
        doc["start"] = [0.05] * dim
    if draw(st.booleans()):
        doc["dim"] = dim
    if draw(st.integers(0, 2)):  # nearly valid or hostile
        where = draw(st.sampled_from(["bounds", "start", "dim", "name", "objects", "obj", "objkey", "extra"]))
        val = draw(hostile)
        if where == "obj":
            doc["objects"][0] = val
        elif where == "objkey":
            key = draw(st.sampled_from(["center", "radius", "size", "vertices", "type", "axes", "angle", "x"]))
            doc["objects"][0][key] = val
        elif where == "extra":
            doc[draw(st.text(max_size=8))] = val
        else:
            doc[where] = val
    return doc


# -- configurations -------------------------------------------------------------------------------
TOP = ["dt", "K", "K_3d", "target_cells", "eval_cells", "noise", "p_drop", "position_noise", "estimator_rate"]
TOP += ["snapshot_every", "walls", "controller", "estimator", "estimate_level", "level_width", "restitution"]
TABLES = {
    "esac": ["T", "R", "q", "alpha_d", "u_max", "saturation", "mode", "beta", "barrier_weight"],
    "svm": ["sigma", "C", "cell", "weight", "sigma_3d", "cell_3d"],
    "target": ["band", "uniform", "uniform_3d", "score", "novelty"],
    "sensing": ["preset", "jitter", "offset", "drift", "latency", "p_false_contact"],
    "gp": ["sigma", "inducing", "cell", "likelihood"],
    "baselines": ["v_max", "geer_candidates", "lawn_spacing"],
}


@st.composite
def config_doc(draw) -> dict:
    """A configuration with a few settings, each valid-looking or hostile."""
    doc: dict = {}
    for _ in range(draw(st.integers(1, 4))):
        value = draw(st.one_of(hostile, finite, st.floats(0.001, 1.0)))
        if draw(st.booleans()):
            doc[draw(st.sampled_from(TOP))] = value
        else:
            table = draw(st.sampled_from(sorted(TABLES)))
            doc.setdefault(table, {})[draw(st.sampled_from(TABLES[table]))] = value
    if draw(st.integers(0, 9)) == 0:
        doc[draw(st.text(max_size=6))] = draw(hostile)
    return doc


def write(doc: object, path: Path, fmt: str) -> None:
    """``doc`` as YAML or JSON (NaN and inf as the formats spell them)."""
    if fmt == "json":
        path.write_text(json.dumps(doc))
    else:
        path.write_text(yaml.safe_dump(doc, default_flow_style=None, allow_unicode=True))


# -- the tests -------------------------------------------------------------------------------------
@FUZZ
@given(doc=scene_doc(), fmt=st.sampled_from(["yaml", "json"]))
def test_fuzz_scene_documents(tmp_path_factory, doc, fmt):
    d = tmp_path_factory.mktemp("scene")
    p = d / f"scene.{fmt}"
    write(doc, p, fmt)
    out = d / "out"
    rc, err = run_cli(["run", str(p), "--duration", "0.05", "--quiet", "--out", str(out)])
    assert_clean(rc, err, out)


@FUZZ
@given(doc=config_doc(), fmt=st.sampled_from(["yaml", "json", "toml"]))
def test_fuzz_config_documents(tmp_path_factory, doc, fmt):
    d = tmp_path_factory.mktemp("config")
    p = d / f"config.{fmt}"
    if fmt == "toml":
        p.write_text(_toml(doc))
    else:
        write(doc, p, fmt)
    out = d / "out"
    rc, err = run_cli(["run", "square", "--config", str(p), "--duration", "0.05", "--quiet", "--out", str(out)])
    assert_clean(rc, err, out)


@settings(FUZZ, max_examples=40)
@given(data=st.binary(max_size=300), suffix=st.sampled_from([".yaml", ".json", ".toml"]))
def test_fuzz_random_bytes(tmp_path_factory, data, suffix):
    p = tmp_path_factory.mktemp("bytes") / f"f{suffix}"
    p.write_bytes(data)
    assert_clean(*run_cli(["config", "check", str(p)]))


def _paths(doc: dict, prefix: str = "", depth: int = 1) -> dict[str, str]:
    """Dotted path -> last key of every mapping key of ``doc`` down to ``depth`` levels."""
    out = {}
    for k, v in doc.items():
        path = f"{prefix}.{k}" if prefix else k
        out[path] = k
        if isinstance(v, dict) and depth > 1:
            out.update(_paths(v, path, depth - 1))
    return out


_KEYS = st.text(st.characters(codec="utf-8", exclude_characters="."), min_size=1, max_size=6)
_TABLE = st.dictionaries(_KEYS, st.one_of(st.integers(), st.floats(), st.text(max_size=8)), max_size=4)


@FUZZ
@given(
    doc=st.dictionaries(_KEYS, st.one_of(st.integers(), st.text(max_size=8), _TABLE), min_size=1, max_size=5),
    indent=st.sampled_from([None, 0, 2]),
)
def test_key_lines_name_the_line_of_each_key(doc, indent):
    """JSON (one line or indented) and TOML (tables): every key of the top two levels gets a
    line, and that line holds the key as the writer quoted it."""
    for text, depth in ((json.dumps(doc, indent=indent), 2), (_toml(doc), 2)):
        is_json = text.startswith("{")
        if not is_json:
            try:
                tomllib.loads(text)
            except tomllib.TOMLDecodeError:
                continue  # a key TOML cannot spell
        lines = (json_key_lines if is_json else toml_key_lines)(text)
        rows = text.splitlines()
        for path, key in _paths(doc, depth=depth).items():
            assert path in lines, (path, text)
            assert json.dumps(key) in rows[lines[path] - 1], (path, lines[path], text)


def _toml(doc: dict) -> str:
    """A rough TOML writer (hostile values become strings where TOML has no form)."""

    def val(v: object) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return {"nan": "nan", "inf": "inf", "-inf": "-inf"}.get(repr(v), repr(v))
        if isinstance(v, int):
            return str(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return json.dumps(str(v))

    top = [f"{json.dumps(k)} = {val(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    tables = [
        f"[{json.dumps(k)}]\n" + "\n".join(f"{json.dumps(a)} = {val(b)}" for a, b in v.items())
        for k, v in doc.items()
        if isinstance(v, dict)
    ]
    return "\n".join(top) + "\n\n" + "\n\n".join(tables) + "\n"


def _corpus() -> list[Path]:
    return sorted(p for p in CORPUS.rglob("*") if p.is_file() and p.name.startswith(("ok-", "bad-")))


@pytest.mark.parametrize("path", _corpus(), ids=[str(p.relative_to(CORPUS)) for p in _corpus()])
def test_corpus(tmp_path, path):
    """Each kept failure: ``scenes/ok-*`` run, ``configs/ok-*`` run on the square, ``bad-*`` are
    refused in one line (naming the file)."""
    out = tmp_path / "out"
    if path.parent.name == "scenes":
        args = ["run", str(path), "--duration", "0.05", "--quiet", "--out", str(out)]
    else:
        args = ["run", "square", "--config", str(path), "--duration", "0.05", "--quiet", "--out", str(out)]
    rc, err = run_cli(args)
    if path.name.startswith("ok-"):
        assert rc == 0, err
        assert (out / "result.npz").exists()
    else:
        assert_clean(rc, err)
        assert rc == 2 and path.name in err, err
        line = re.search(r"-line-(\d+)\.", path.name)  # bad-...-line-N.json: the key's line
        if line:
            assert f"{path.name}, line {line.group(1)}: " in err, err
