"""Shape and exploration metrics on masks with known answers."""

import numpy as np
import pytest

from ergoprobe.grid import Grid
from ergoprobe.metrics import (
    area_error,
    boundary_distances,
    coverage,
    fraction_outside,
    gamma,
    iou,
    per_object_metrics,
    shape_metrics,
)


def rect_mask(shape, r0, r1, c0, c1):
    m = np.zeros(shape, bool)
    m[r0:r1, c0:c1] = True
    return m


def test_iou_gamma_area_error_rectangles():
    grid = Grid(np.array([[0.0, 2.0], [0.0, 1.0]]), (40, 20))  # cells 0.05 x 0.05
    true = rect_mask(grid.shape, 10, 20, 5, 15)  # 100 cells
    est = rect_mask(grid.shape, 15, 25, 5, 15)  # 100 cells, 50 shared
    assert iou(est, true) == pytest.approx(50 / 150)
    assert gamma(est, true, grid) == pytest.approx(100 * 0.0025)
    assert area_error(est, true) == 0.0
    big = rect_mask(grid.shape, 10, 22, 5, 15)  # 120 cells
    assert area_error(big, true) == pytest.approx(0.2)
    assert iou(big, true) == pytest.approx(100 / 120)
    assert gamma(big, true, grid) == pytest.approx(20 * 0.0025)
    assert iou(true, true) == 1.0 and gamma(true, true, grid) == 0.0
    empty = np.zeros(grid.shape, bool)
    assert iou(empty, empty) == 1.0
    assert iou(empty, true) == 0.0
    assert area_error(empty, true) == 1.0
    assert np.isnan(area_error(true, empty))


def disc(grid, c, r):
    return (np.linalg.norm(grid.points - c, axis=1) <= r).reshape(grid.shape)


def test_boundary_distances_concentric_discs():
    grid = Grid(np.array([[0.0, 1.0], [0.0, 1.0]]), (200, 200))
    h = grid.spacing[0]
    a, b = disc(grid, [0.5, 0.5], 0.3), disc(grid, [0.5, 0.5], 0.2)
    mean, haus = boundary_distances(a, b, grid)
    assert mean == pytest.approx(0.1, abs=1.5 * h)
    assert haus == pytest.approx(0.1, abs=1.5 * h)
    assert haus >= mean
    same_mean, same_haus = boundary_distances(a, a, grid)
    assert same_mean == 0.0 and same_haus == 0.0
    # shifted disc: the mean is about the mean |shift . n| = 2 s / pi, the Hausdorff about s
    s = 0.05
    c = disc(grid, [0.5 + s, 0.5], 0.3)
    m2, h2 = boundary_distances(a, c, grid)
    assert h2 == pytest.approx(s, abs=1.5 * h)
    assert m2 == pytest.approx(2 * s / np.pi, abs=1.5 * h)


def test_boundary_distances_anisotropic_spacing_and_empty():
    grid = Grid(np.array([[0.0, 2.0], [0.0, 1.0]]), (200, 50))  # spacing 0.01 x 0.02
    true = rect_mask(grid.shape, 50, 150, 10, 40)
    est = rect_mask(grid.shape, 60, 140, 10, 40)  # shorter along axis 0 by 0.1 at each end
    _, haus = boundary_distances(est, true, grid)
    assert haus == pytest.approx(0.1, abs=0.011)
    empty = np.zeros(grid.shape, bool)
    assert boundary_distances(empty, empty, grid) == (0.0, 0.0)
    assert boundary_distances(empty, true, grid) == (float("inf"), float("inf"))


def test_shape_and_per_object_metrics():
    grid = Grid(np.array([[0.0, 1.0], [0.0, 1.0]]), (100, 100))
    sdf_each = np.stack(
        [
            np.linalg.norm(grid.points - [0.25, 0.25], axis=1) - 0.1,
            np.linalg.norm(grid.points - [0.75, 0.75], axis=1) - 0.15,
        ]
    )
    true = (sdf_each.min(0) <= 0).reshape(grid.shape)
    m = shape_metrics(true, true, grid)
    assert m["iou"] == 1.0 and m["gamma"] == 0.0 and m["area_error"] == 0.0
    est = (sdf_each[0] <= 0).reshape(grid.shape)  # only the first object found
    per = per_object_metrics(est, sdf_each, grid)
    assert per[0]["iou"] == 1.0
    assert per[1]["iou"] == 0.0 and per[1]["area_error"] == 1.0
    area1 = np.count_nonzero(sdf_each[1] <= 0) * grid.cell_volume
    assert per[1]["gamma"] == pytest.approx(area1)
    assert area1 == pytest.approx(np.pi * 0.15**2, rel=0.03)


def test_fraction_outside():
    b = np.array([[0.0, 1.0], [-1.0, 1.0]])
    p = np.array(
        [[0.5, 0.0], [1.0, 1.0], [1.0 + 1e-6, 0.0], [0.5, -1.5], [0.0, -1.0], [-0.1, 2.0], [0.2, 0.2], [0.3, 0.3]]
    )
    assert fraction_outside(p, b) == pytest.approx(3 / 8)
    assert fraction_outside(np.empty((0, 2)), b) == 0.0


def test_coverage():
    b = np.array([[0.0, 1.0], [0.0, 1.0]])
    g = Grid.regular(b, 10)
    assert g.shape == (10, 10)
    # one point in each of 7 distinct cells, several repeats
    pts = np.array(
        [
            [0.05, 0.05],
            [0.06, 0.04],
            [0.15, 0.05],
            [0.95, 0.95],
            [0.55, 0.25],
            [0.25, 0.55],
            [0.35, 0.35],
            [0.45, 0.45],
            [0.451, 0.449],
        ]
    )
    assert coverage(pts, b, cells=10) == pytest.approx(7 / 100)
    full = g.points
    assert coverage(full, b, cells=10) == 1.0
    # non-square box: Grid.regular keeps cells square-ish (20 x 10 for cells=20)
    b2 = np.array([[0.0, 2.0], [0.0, 1.0]])
    assert coverage(np.array([[0.01, 0.01], [1.99, 0.99]]), b2, cells=20) == pytest.approx(2 / 200)
