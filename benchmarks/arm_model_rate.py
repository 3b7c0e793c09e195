"""What the arm's model loop costs in sensing: the felt force in free motion and the tracked
path with the robot model evaluated every 10 ms (``arm.model_rate = 100``, the default)
against every 2 ms (``500``, every servo update), with the sensing noise on and off.

    python benchmarks/arm_model_rate.py                 # 10 s of fast Lissajous motion, seed 0
    python benchmarks/arm_model_rate.py --seconds 30 --seed 1

Prints, per setting, the median and the 99th percentile of the force the detector sees above
its baseline (newtons; contact is declared above ``arm.force_on = 2``), the median error of
the measured tip position (mm), and the largest distance between the two settings' true tip
paths (mm). Needs the ``arm`` extra (MuJoCo).
"""

from __future__ import annotations

import argparse

import numpy as np

from ergoprobe.config import RunConfig
from ergoprobe.world.scene import Scene
from ergoprobe.world.shapes import Circle
from ergoprobe.worlds.arm.config import ArmConfig
from ergoprobe.worlds.arm.world import Arm


def free_motion(model_rate: float, noise: bool, seconds: float, seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    """``(T,)`` felt force above the baseline, ``(T, 2)`` true tip path (scene units), and the
    median measured-position error (mm) of a Lissajous figure over the free table."""
    scene = Scene(np.array([[0.0, 1.0], [0.0, 1.0]]), (Circle(np.array([0.05, 0.95]), 0.02),), np.array([0.5, 0.5]))
    arm = Arm(scene, RunConfig(world="arm", arm=ArmConfig(model_rate=model_rate, noise=noise)))
    r = arm.reset(seed)
    force, path, err = [], [], []
    for k in range(int(round(seconds / arm.dt))):
        t = k * arm.dt
        goal = 0.5 + 0.3 * np.array([np.sin(2 * np.pi * t / 3.1), np.sin(2 * np.pi * t / 2.3)])
        r = arm.step(np.clip(20.0 * (goal - r.x[:2]) - 6.0 * r.x[2:], -6.0, 6.0))
        force.append(arm.detector.magnitude)
        path.append(r.info["x"][:2])
        err.append(np.linalg.norm(r.x[:2] - r.info["x"][:2]) * arm.map.scale * 1e3)
    return np.array(force), np.array(path), float(np.median(err))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    scale = ArmConfig().workspace
    print("| noise | model rate (Hz) | force p50 (N) | force p99 (N) | position error p50 (mm) | paths apart (mm) |")
    print("|---|---|---|---|---|---|")
    for noise in (True, False):
        runs = {rate: free_motion(rate, noise, args.seconds, args.seed) for rate in (100.0, 500.0)}
        apart = 1e3 * scale * float(np.abs(runs[100.0][1] - runs[500.0][1]).max())
        for rate, (force, _, err) in runs.items():
            p50, p99 = np.percentile(force, [50, 99])
            print(f"| {'on' if noise else 'off'} | {rate:.0f} | {p50:.3f} | {p99:.3f} | {err:.3f} | {apart:.2f} |")


if __name__ == "__main__":
    main()
