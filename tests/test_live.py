"""The live view (``ergoprobe run --live``): frames from a running loop, a closed window
stops the run with its results, no display is said in one line, and under Xvfb the window
shows its panels (a screenshot of the X framebuffer) while the run's files stay the same."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe.plot.live import LiveHook, LiveView

ROOT = Path(__file__).resolve().parents[1]
TIMING = {"ctrl_ms", "step_ms", "est_ms"}


def cli(*args: str, env: dict | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    e = {**os.environ, "PYTHONPATH": str(ROOT / "src"), **(env or {})}
    return subprocess.run(
        [sys.executable, "-m", "ergoprobe", *args], capture_output=True, text=True, env=e, cwd=cwd, timeout=300
    )


def same_files(d1: Path, d2: Path) -> None:
    """Two run directories hold the same result (wall times aside)."""
    a, b = ep.RunResult.load(d1), ep.RunResult.load(d2)
    assert set(a.arrays) == set(b.arrays)
    for key in sorted(set(a.arrays) - TIMING):
        np.testing.assert_array_equal(a.arrays[key], b.arrays[key], err_msg=key)
    drop = {"wall_time_s", "real_time_factor", "estimator_update_ms_median", "control_step_ms_median"}
    ma, mb = ({k: v for k, v in m.items() if k not in drop} for m in (a.metrics, b.metrics))
    assert ma == mb
    assert (d1 / "config.json").read_text() == (d2 / "config.json").read_text()


def test_frames_follow_the_run_and_closing_stops_it(tmp_path):
    scene = ep.load_scene("square")
    view = LiveView(scene)  # off screen (Agg)
    hook = LiveHook(view, 200, frame_s=0.0, share=0.0)  # a frame at every tick

    def on_tick(k, explorer, recorder):
        if k == 119:
            view.closed = True  # what the window's close event does
        return hook(k, explorer, recorder) if k % 10 == 0 or k == 119 else None

    res = ep.simulate(scene, ep.RunConfig(duration=2.0), seed=0, on_tick=on_tick)
    assert hook.frames == 12 and len(res.arrays["t"]) == 120  # the tick of the close is the last
    assert res.arrays["snap_t"][-1] == res.arrays["t"][-1] == pytest.approx(1.19)
    full = ep.simulate(scene, ep.RunConfig(duration=2.0), seed=0)
    np.testing.assert_array_equal(res.arrays["x"], full.arrays["x"][:120])
    np.testing.assert_array_equal(res.arrays["snap_P"][:-1], full.arrays["snap_P"][:3])
    assert res.metrics["sim_time_s"] == pytest.approx(1.2) and res.metrics["first_contact_s"] is not None
    res.save(tmp_path / "stopped")
    assert ep.RunResult.load(tmp_path / "stopped").arrays["x"].shape == (120, 4)
    img = view.rgb()
    assert img.shape[2] == 3 and len(np.unique(img.reshape(-1, 3), axis=0)) > 50


def test_frames_are_rate_limited():
    scene = ep.load_scene("square")
    hook = LiveHook(LiveView(scene), 200)  # at most every 0.2 s of wall time, and the last tick
    t0 = time.perf_counter()
    ep.simulate(scene, ep.RunConfig(duration=2.0), seed=0, on_tick=hook)
    wall = time.perf_counter() - t0
    assert 2 <= hook.frames <= wall / 0.2 + 2


@pytest.fixture(scope="module")
def headless_run(tmp_path_factory):
    """``ergoprobe run square --duration 5 --live`` without a display: the process and its directory
    (the run the window test under Xvfb makes, whose files it must equal)."""
    out = tmp_path_factory.mktemp("headless") / "run"
    env = {"DISPLAY": "", "WAYLAND_DISPLAY": ""}
    return cli("run", "square", "--duration", "5", "--live", "--out", str(out), "--quiet", env=env), out


def test_without_a_display_it_says_so_and_runs(headless_run):
    r, out = headless_run
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip() == "ergoprobe: --live: no display (DISPLAY is not set); running without the live view"
    assert (out / "result.npz").exists() and (out / "summary.png").exists()


def read_xwd(path: Path) -> np.ndarray:
    """An X window dump (Xvfb's ``-fbdir`` framebuffer, 24-bit TrueColor) as ``(H, W, 3)`` uint8."""
    raw = path.read_bytes()
    h = np.frombuffer(raw[:100], dtype=">u4")
    header, width, height, byte_order, bpp, bpl, ncolors = (int(h[i]) for i in (0, 4, 5, 7, 11, 12, 19))
    off = header + 12 * ncolors
    px = np.frombuffer(raw[off : off + bpl * height], dtype=np.uint8).reshape(height, bpl)[:, : width * bpp // 8]
    px = px.reshape(height, width, bpp // 8)
    return px[..., [2, 1, 0]] if byte_order == 0 else px[..., [1, 2, 3]]


@pytest.fixture
def xvfb(tmp_path):
    """A virtual X display with its framebuffer in a file."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (Debian package xvfb)")
    pytest.importorskip("tkinter")
    n = next(i for i in range(90, 200) if not Path(f"/tmp/.X{i}-lock").exists())
    fb = tmp_path / "fb"
    fb.mkdir()
    proc = subprocess.Popen(
        ["Xvfb", f":{n}", "-screen", "0", "1280x720x24", "-fbdir", str(fb), "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    for _ in range(50):
        if (fb / "Xvfb_screen0").exists():
            break
        time.sleep(0.1)
    yield f":{n}", fb / "Xvfb_screen0"
    proc.terminate()
    proc.wait(timeout=10)


def test_live_window_under_xvfb(xvfb, tmp_path, headless_run):
    display, screen = xvfb
    blank = read_xwd(screen)
    out = tmp_path / "live"
    proc = subprocess.Popen(
        # 5 s: a 2 s run shows its estimate for one or two screenshots only (the window opens
        # late into it), and a test that reads the screen then fails at random
        [sys.executable, "-m", "ergoprobe", "run", "square", "--duration", "5", "--live", "--out", str(out), "--quiet"],
        env={**os.environ, "PYTHONPATH": str(ROOT / "src"), "DISPLAY": display, "MPLBACKEND": "TkAgg"},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )

    def red(img: np.ndarray) -> int:  # the posterior's colour map: deep red inside a found object
        return int(np.count_nonzero((img[..., 0] > 120) & (img[..., 1] < 40) & (img[..., 2] < 40)))

    shot = None
    while proc.poll() is None:  # keep the screenshot that shows the most of the estimate
        img = read_xwd(screen)
        if shot is None or red(img) > red(shot):
            shot = img
        time.sleep(0.2)
    assert proc.returncode == 0, proc.stderr.read()
    import matplotlib.pyplot as plt

    plt.imsave(tmp_path / "screenshot.png", shot)
    assert not np.array_equal(shot, blank) and len(np.unique(shot[::8, ::8].reshape(-1, 3), axis=0)) > 100
    blue = np.count_nonzero((shot[..., 2] > 150) & (shot[..., 0] < 40))  # the posterior far from contacts
    assert red(shot) > 1000 and blue > 20000
    assert headless_run[0].returncode == 0
    same_files(out, headless_run[1])  # the same files as the run without the window


def test_closing_the_window_under_xvfb_stops_the_run(xvfb, tmp_path):
    display, _ = xvfb
    code = f"""
import matplotlib.pyplot as plt
import ergoprobe as ep
from ergoprobe.plot.live import LiveHook, LiveView, open_display
pyplot, why = open_display()
assert why is None, why
scene = ep.load_scene("square")
view = LiveView(scene, pyplot)
hook = LiveHook(view, 100, frame_s=0.0, share=0.0)
def on_tick(k, explorer, recorder):
    if k == 60:
        plt.close(view.fig)  # as the window manager's close button does
    return hook(k, explorer, recorder) if k % 20 == 0 or k == 60 else None
res = ep.simulate(scene, ep.RunConfig(duration=1.0), seed=0, on_tick=on_tick)
res.save(r"{tmp_path / 'closed'}")
print(len(res.arrays["t"]), view.closed)
"""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "DISPLAY": display, "MPLBACKEND": "TkAgg"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["61", "True"]
    assert ep.RunResult.load(tmp_path / "closed").metrics["sim_time_s"] == pytest.approx(0.61)


def test_a_team_and_a_3d_scene_are_drawn():
    """Every sensing point's contacts are shown (a two-point team); a 3D scene shows its middle slice."""
    from ergoprobe.worlds import PointProbe, Reading

    class Pair(PointProbe):  # a second probe point 0.02 behind the first
        def _measure(self):
            r = super()._measure()
            back = r.points + np.array([[-0.02, 0.0]])
            lab = np.array([int(self.scene.sdf(back)[0] <= 0)], np.int8)
            return Reading(r.t, r.x, np.vstack([r.points, back]), np.r_[r.labels, lab], np.r_[r.blocked, False],
                           None, r.info)

    scene, cfg = ep.load_scene("square"), ep.RunConfig(duration=1.5)
    comp = ep.build(scene, cfg)
    comp.world = Pair(scene, cfg)
    view = LiveView(scene)
    res = ep.simulate(scene, cfg, seed=0, components=comp, on_tick=LiveHook(view, cfg.steps, frame_s=1e9))
    assert len(view.hits.get_offsets()) == np.count_nonzero(res.arrays["labels_all"] == 1) > 0
    torus = ep.load_scene("torus")
    view3 = LiveView(torus)
    ep.simulate(torus, ep.RunConfig(duration=0.3), seed=0, on_tick=LiveHook(view3, 30, frame_s=1e9))
    assert view3.im_T.get_array().shape == (32, 32)  # the target's middle slice
