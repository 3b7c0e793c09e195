"""The local contact levels of the reported 3D estimate: the posterior's level set passes
through exact surface contacts at sub-cell resolution."""

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe.estimate.base import _LOCAL_RANGE, shape_mask, through_contact_levels
from ergoprobe.grid import Grid
from ergoprobe.metrics import iou


def _radial(grid: Grid, c: np.ndarray, r0: float, s: float) -> np.ndarray:
    """A posterior falling smoothly across the sphere ``|x - c| = r0`` (0.5 on it)."""
    r = np.linalg.norm(grid.points - c, axis=1)
    return (1.0 / (1.0 + np.exp((r - r0) / s))).reshape(grid.shape)


def _on_sphere(c: np.ndarray, r: float, m: int, rng: np.random.Generator) -> np.ndarray:
    n = rng.normal(size=(m, c.size))
    return c + r * n / np.linalg.norm(n, axis=1, keepdims=True)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("r_true", [0.17, 0.23])
def test_contacts_all_around_put_the_boundary_on_them(dim, r_true):
    """A posterior whose 0.5 level is a sphere of radius 0.2 and whose global level is 0.5,
    exact contacts all over a sphere of another radius: the reported solid is that sphere
    (IoU above 0.97 where the level set of the global level is 0.85 or less), its volume
    within half a cell's worth of surface."""
    n = 100 if dim == 2 else 48
    grid = Grid.regular(np.array([[0.0, 1.0]] * dim), n)
    c = np.full(dim, 0.5) + 0.003
    P = _radial(grid, c, 0.2, 0.05)
    X = _on_sphere(c, r_true, 400 if dim == 2 else 3000, np.random.default_rng(dim))
    true = (np.linalg.norm(grid.points - c, axis=1) <= r_true).reshape(grid.shape)
    out = through_contact_levels(P, grid, X, width=0.03, level=0.5, prior=0.1)
    assert iou(shape_mask(P, 0.5), true) < 0.85
    assert iou(out, true) > 0.97
    h = float(grid.spacing[0])
    area = 2 * np.pi * r_true if dim == 2 else 4 * np.pi * r_true**2
    assert abs(float(out.sum() - true.sum())) * h**dim < area * 0.5 * h


def _direct(P, grid, X, width, level, prior):
    """The local level at every cell summed over every contact (weights from the contact's
    cell centre, as the fast path splats them), without the box."""
    from scipy.ndimage import map_coordinates

    at = ((X - grid.bounds[:, 0]) / grid.spacing - 0.5).T
    p = np.clip(map_coordinates(P, at, order=1, mode="nearest"), *_LOCAL_RANGE)
    centres = grid.points[grid.cell_index(X)]
    w = np.exp(-((grid.points[:, None, :] - centres[None]) ** 2).sum(-1) / width**2)
    L = ((w * p).sum(1) + prior * level) / (w.sum(1) + prior)
    return shape_mask(P - L.reshape(grid.shape), 0.0)


@pytest.mark.parametrize("dim", [2, 3])
def test_the_box_and_splat_equal_the_direct_sum(dim):
    """Taking the sums on the contacts' box grown by four widths changes no cell against
    summing every contact at every cell; far from the contacts the global level decides."""
    rng = np.random.default_rng(10 + dim)
    grid = Grid.regular(np.array([[0.0, 1.0]] * dim), 60 if dim == 2 else 24)
    c = np.full(dim, 0.45)
    P = _radial(grid, c, 0.25, 0.06)
    X = _on_sphere(c, 0.27, 30, rng)
    X = X[X[:, 0] > 0.45]  # contacts on one side only
    for width in (0.02, 0.05):
        fast = through_contact_levels(P, grid, X, width, 0.4, 0.1)
        np.testing.assert_array_equal(fast, _direct(P, grid, X, width, 0.4, 0.1))
        far = (grid.points[:, 0] < 0.45 - 4 * width - 0.05).reshape(grid.shape)
        np.testing.assert_array_equal(fast[far], shape_mask(P, 0.4)[far])
    none = through_contact_levels(P, grid, np.empty((0, dim)), 0.03, 0.4, 0.1)
    np.testing.assert_array_equal(none, shape_mask(P, 0.4))


def test_local_levels_change_only_the_reported_3d_estimate():
    """A 3D run with and without them: the same path and target; the reported estimate
    differs and, within 0.02 of the surface contacts, has at most two thirds of the wrong
    cells; a position error turns it off."""
    from scipy.spatial import cKDTree

    from ergoprobe.sim import eval_grid_for

    scene = ep.load_scene("torus")
    cfg = ep.RunConfig(duration=6.0)
    on = ep.simulate(scene, cfg, seed=0)
    off = ep.simulate(scene, cfg.replace(contact_level_width_3d=0.0), seed=0)
    np.testing.assert_array_equal(on.arrays["x"], off.arrays["x"])
    np.testing.assert_array_equal(on.arrays["snap_P"], off.arrays["snap_P"])
    assert not np.array_equal(on.arrays["est_mask"], off.arrays["est_mask"])
    g = eval_grid_for(scene.bounds, cfg)
    true = (scene.sdf(g.points) <= 0).reshape(g.shape)
    near = (cKDTree(on.arrays["surface_X"]).query(g.points)[0] < 0.02).reshape(g.shape)
    wrong_on, wrong_off = ((near & (r.arrays["est_mask"] != true)).sum() for r in (on, off))
    assert 3 * wrong_on <= 2 * wrong_off
    noisy = ep.RunConfig(duration=3.0, position_noise=0.005)
    a = ep.simulate(scene, noisy, seed=1)
    b = ep.simulate(scene, noisy.replace(contact_level_width_3d=0.0), seed=1)
    np.testing.assert_array_equal(a.arrays["est_mask"], b.arrays["est_mask"])
