"""The command line: a real run, the scene list, and one-line errors with status 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from ergoprobe.cli import main


def _run(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ergoprobe", *args], capture_output=True, text=True, cwd=cwd)


def test_run_writes_figures_and_metrics(tmp_path):
    out = tmp_path / "r"
    assert main(["run", "circle", "--duration", "2", "--out", str(out), "--quiet", "--animate"]) == 0
    for name in ("summary.png", "metrics.json", "result.npz", "config.json", "run.gif"):
        assert (out / name).stat().st_size > 0, name
    m = json.loads((out / "metrics.json").read_text())
    assert m["n_samples"] == 200
    # redraw from the saved run
    (out / "summary.png").unlink()
    assert main(["plot", str(out)]) == 0
    assert (out / "summary.png").exists()


def test_scenes_lists_builtins(capsys):
    assert main(["scenes"]) == 0
    text = capsys.readouterr().out
    for name in ("square", "circle", "triangle", "diamond", "clover", "sine", "multi", "torus"):
        assert name in text


@pytest.mark.parametrize(
    ("content", "suffix", "needle"),
    [
        (
            "bounds: [[0, 1], [0, 1]]\nobjects: [{type: circle, center: [0.5, 0.5], radius: 0.1}]\ncolour: red\n",
            ".yaml",
            "'colour'",
        ),
        ("bounds: [[0, 1], [0, 1]\n", ".yaml", "not valid YAML"),
        ('{"bounds": [[0, 1], [0, 1]], "objects": [{"type": "blob"}]}', ".json", "'objects[0].type'"),
        (
            "bounds: [[0, 1], [0, 1]]\nstart: [0.5, 0.5]\nobjects: [{type: circle, center: [0.5, 0.5], radius: 0.1}]\n",
            ".yml",
            "inside object",
        ),
        (
            "bounds: [[0, 1], [0, 1]]\nobjects: [{type: circle, center: [0.95, 0.5], radius: 0.1}]\n",
            ".yaml",
            "outside the bounds",
        ),
        (
            "bounds: [[0, 1], [0, 1]]\nobjects: [{type: circle, center: [0.5, 0.5], radius: -1}]\n",
            ".yaml",
            "must be positive",
        ),
    ],
)
def test_bad_scene_files_exit_2_with_one_line(tmp_path, content, suffix, needle):
    f = tmp_path / f"scene{suffix}"
    f.write_text(content)
    p = _run("run", str(f), "--duration", "1", "--quiet", cwd=tmp_path)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert needle in lines[0] and str(f) in lines[0]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "nosuchscene"], "unknown scene"),
        (["run", "--duration", "-3"], "must be positive"),
        (["run", "--duration", "0"], "must be positive"),
        (["run", "--estimator", "magic", "--duration", "1"], "unknown estimator"),
        (["run", "--noise", "0.7"], "[0, 0.5)"),
        (["run", "--sensing", "baxter", "--duration", "1"], "'--sensing': unknown preset 'baxter'"),
        (["run", "missing.yaml"], "no such file"),
    ],
)
def test_bad_arguments_exit_2(tmp_path, args, needle):
    p = _run(*args, cwd=tmp_path)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    assert needle in p.stderr


def test_run_with_the_robot_sensing_preset(tmp_path):
    out = tmp_path / "r"
    assert main(["run", "circle", "--duration", "2", "--out", str(out), "--quiet", "--sensing", "robot"]) == 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["run"]["sensing"]["preset"] == "robot" and cfg["run"]["sensing"]["latency"] == 3


def test_a_closed_output_pipe_ends_the_command_without_a_traceback(tmp_path):
    """``ergoprobe run ... | head -1``: the reader leaves before the summary lines are
    printed; the run's files are written and the command ends with 141, no traceback."""
    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "ergoprobe", "run", "square", "--duration", "1", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # nobody reads: the first line printed meets a closed pipe
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141, err
    assert "Traceback" not in err
    assert (out / "metrics.json").exists()
