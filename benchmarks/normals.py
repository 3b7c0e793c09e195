"""Estimation quality with and without measured surface normals (``[point] normals``), over
random starts, optionally with position noise: does the algorithm need a force sensor?

    python benchmarks/normals.py --shapes triangle,square,circle --starts 10-13 --duration 20 --position-noise 0.01

Prints each start's IoU and the medians; starts are ``ergoprobe.world.scene.random_start``
seeds (the tests use 0-2, so 10 and above are held out).
"""

from __future__ import annotations

import argparse

import numpy as np

import ergoprobe as ep
from ergoprobe.world.scene import random_start


def main() -> None:
    """Run each shape and start with and without normals and print the IoUs."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--shapes", default="triangle,square,circle")
    p.add_argument("--starts", default="10-13", help="a range A-B of start seeds")
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--position-noise", type=float, default=0.01)
    a = p.parse_args()
    lo, hi = (int(v) for v in a.starts.split("-"))
    base = ep.RunConfig(duration=a.duration, position_noise=a.position_noise)
    blind = base.replace(point=ep.worlds.PointConfig(normals=False))
    for shape in a.shapes.split(","):
        rows = {"normals": [], "no normals": []}
        for s in range(lo, hi + 1):
            sc = random_start(ep.load_scene(shape), s)
            rows["normals"].append(ep.simulate(sc, base, seed=s).metrics["iou"])
            rows["no normals"].append(ep.simulate(sc, blind, seed=s).metrics["iou"])
        text = "  ".join(f"{k}: {np.round(v, 3).tolist()} median {np.median(v):.3f}" for k, v in rows.items())
        print(f"{shape:<9} {text}", flush=True)


if __name__ == "__main__":
    main()
