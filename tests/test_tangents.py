"""The tangent-line step of the reported estimate: exact surface contacts with their normals
put the boundary on the surface at sub-cell resolution."""

import numpy as np
import pytest

import ergoprobe as ep
from ergoprobe.estimate.base import clipped_distance, shape_mask, signed_distance, through_tangents
from ergoprobe.grid import Grid
from ergoprobe.metrics import iou


def _disc(grid: Grid, c: np.ndarray, r: float) -> np.ndarray:
    return (np.linalg.norm(grid.points - c, axis=1) <= r).reshape(grid.shape)


def _contacts(c: np.ndarray, r: float, m: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    a = rng.uniform(0.0, 2 * np.pi, m)
    n = np.stack([np.cos(a), np.sin(a)], 1)
    return c + r * n, n


@pytest.mark.parametrize("offset", [-0.012, 0.008, 0.015])
def test_contacts_on_a_circle_move_an_offset_estimate_onto_it(offset):
    """A disc estimated too large or too small by a few cells, 200 exact contacts with their
    normals: the boundary goes onto the true circle (IoU up from the offset's, area within a
    cell's worth of perimeter)."""
    grid = Grid.regular(np.array([[0.0, 1.0], [0.0, 1.0]]), 200)
    c, r = np.array([0.52, 0.47]), 0.2
    true = _disc(grid, c, r)
    X, N = _contacts(c, r, 200, np.random.default_rng(0))
    est = _disc(grid, c, r + offset)
    out = through_tangents(est, grid, X, N, width=0.01, prior=0.01)
    assert iou(out, true) > 0.985 > iou(est, true)
    h = float(grid.spacing[0])
    assert abs(float(out.sum() - true.sum())) * h * h < 2 * np.pi * r * 0.5 * h


def test_no_contacts_or_no_solid_leave_it_unchanged():
    grid = Grid.regular(np.array([[0.0, 1.0], [0.0, 1.0]]), 50)
    est = _disc(grid, np.array([0.5, 0.5]), 0.2)
    np.testing.assert_array_equal(through_tangents(est, grid, np.empty((0, 2)), np.empty((0, 2)), 0.01, 0.01), est)
    far = np.array([[0.05, 0.05]])
    np.testing.assert_array_equal(through_tangents(est, grid, far, np.array([[1.0, 0.0]]), 0.01, 0.01), est)
    empty = np.zeros(grid.shape, bool)
    np.testing.assert_array_equal(through_tangents(empty, grid, far, np.array([[1.0, 0.0]]), 0.01, 0.01), empty)


def _dense(solid, grid, X, N, width, prior):
    """The blend at every cell over every contact, without neighbour search."""
    d = grid.points[:, None, :] - X[None]
    w = np.exp(-(d**2).sum(-1) / width**2)
    plane = np.einsum("ckn,kn->ck", d, N)
    cap = 4.0 * width + 2.0 * float(grid.spacing.max())  # the step's clip of the distance
    sd = np.clip(signed_distance(solid, grid).reshape(-1), -cap, cap)
    f = ((w * plane).sum(1) + prior * sd) / (w.sum(1) + prior)
    return shape_mask((f <= 0).reshape(grid.shape).astype(float), 0.5)


@pytest.mark.parametrize("dim", [2, 3])
def test_neighbour_search_equals_the_dense_blend(dim, monkeypatch):
    """Cutting the sums at four widths changes no cell against summing every contact, whether
    the pairs are summed in one block of contacts or in several."""
    from ergoprobe.estimate import base
    rng = np.random.default_rng(dim)
    grid = Grid.regular(np.array([[0.0, 1.0]] * dim), 60 if dim == 2 else 24)
    c, r = np.full(dim, 0.5), 0.25
    true = (np.linalg.norm(grid.points - c, axis=1) <= r).reshape(grid.shape)
    N = rng.normal(size=(80, dim))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    X = c + r * N + rng.normal(0.0, 0.004, (80, dim))
    est = (np.linalg.norm(grid.points - c, axis=1) <= r + 0.03).reshape(grid.shape)
    for width in (0.01, 0.03):
        dense = _dense(est, grid, X, N, width, 0.01)
        np.testing.assert_array_equal(through_tangents(est, grid, X, N, width, 0.01), dense)
        monkeypatch.setattr(base, "PAIR_BLOCK", 7)  # 12 blocks, the last one short
        np.testing.assert_array_equal(through_tangents(est, grid, X, N, width, 0.01), dense)
        monkeypatch.undo()
    assert not np.array_equal(through_tangents(est, grid, X, N, 0.03, 0.01), est)
    assert true.any()


def test_tangent_step_changes_only_the_reported_estimate():
    """The path and the target are those of a run without it; the reported estimate differs
    and, within 0.02 of the surface contacts (where the lines decide), has half of the wrong
    cells or fewer, summed over the own start and three random ones (one start alone ranges
    from none to about half); a position error turns it off."""
    from scipy.spatial import cKDTree

    from ergoprobe.sim import eval_grid_for
    from ergoprobe.world.scene import random_start

    square = ep.load_scene("square")
    g = eval_grid_for(square.bounds, ep.RunConfig())
    wrong = np.zeros(2, dtype=int)
    for scene in (square, *(random_start(square, s) for s in range(3))):
        on = ep.simulate(scene, ep.RunConfig(duration=8.0), seed=0)
        off = ep.simulate(scene, ep.RunConfig(duration=8.0, tangent_width=0.0), seed=0)
        np.testing.assert_array_equal(on.arrays["x"], off.arrays["x"])
        np.testing.assert_array_equal(on.arrays["snap_P"], off.arrays["snap_P"])
        assert not np.array_equal(on.arrays["est_mask"], off.arrays["est_mask"])
        true = (scene.sdf(g.points) <= 0).reshape(g.shape)
        near = (cKDTree(on.arrays["surface_X"]).query(g.points)[0] < 0.02).reshape(g.shape)
        wrong += [(near & (r.arrays["est_mask"] != true)).sum() for r in (on, off)]
    assert 2 * wrong[0] <= wrong[1]
    noisy = ep.RunConfig(duration=3.0, position_noise=0.005)
    a = ep.simulate(square, noisy, seed=1)
    b = ep.simulate(square, noisy.replace(tangent_width=0.0), seed=1)
    np.testing.assert_array_equal(a.arrays["est_mask"], b.arrays["est_mask"])


def test_a_line_away_from_the_solid_adds_no_object():
    """A contact 0.05 off a disc whose normal points back at it (a wrong or foreign normal):
    its line's far side would be a new blob beyond the contact; the step only moves the
    boundaries of what is there."""
    grid = Grid.regular(np.array([[0.0, 1.0], [0.0, 1.0]]), 100)
    disc = _disc(grid, np.array([0.5, 0.5]), 0.2)
    X, N = np.array([[0.5, 0.75]]), np.array([[0.0, -1.0]])
    np.testing.assert_array_equal(through_tangents(disc, grid, X, N, width=0.01, prior=0.01), disc)


@pytest.mark.parametrize("dim", [2, 3])
def test_the_clipped_distance_on_a_box_equals_the_whole_grids(dim):
    """Within its clip the box's distance is the whole grid's, and its sign always is."""
    grid = Grid.regular(np.array([[0.0, 1.0]] * dim), 80 if dim == 2 else 32)
    solid = (np.linalg.norm(grid.points - 0.45, axis=1) <= 0.25).reshape(grid.shape)
    idx = np.nonzero(np.abs(np.linalg.norm(grid.points - 0.45, axis=1) - 0.25) < 0.05)[0]
    reach = 0.04
    cap = reach + 2.0 * float(grid.spacing.max())
    full = np.clip(signed_distance(solid, grid).reshape(-1)[idx], -cap, cap)
    np.testing.assert_allclose(clipped_distance(solid, grid, idx, reach), full, atol=1e-12)
    inner = np.nonzero(np.linalg.norm(grid.points - 0.45, axis=1) < 0.05)[0]  # deep inside: clipped
    np.testing.assert_array_equal(clipped_distance(solid, grid, inner, reach), -cap)


def test_away_from_the_contacts_the_reported_estimate_keeps_the_papers_level():
    """On exact positions the lines are blended with ``{P >= 0.5}`` moved onto the contacts,
    not with the lower level through the contacts: the reported estimate is that composition,
    then closed where no free reading came, and it lies inside the one blended with the
    contact level wherever no contact is near."""
    from ergoprobe.estimate.base import shape_mask, through_contacts
    from ergoprobe.estimate.pieces import closed_where_unvisited
    from ergoprobe.explorer import TANGENT_LEVEL, TANGENT_PRIOR, UNVISITED_CLEARANCE, UNVISITED_CLOSING, cell_counts
    from ergoprobe.sim import eval_grid_for, simulate_full

    scene = ep.load_scene("triangle")
    _, ex = simulate_full(scene, ep.RunConfig(duration=6.0), seed=3)
    g = eval_grid_for(scene.bounds, ex.config)
    est = ex.estimate(g)
    assert est.level < TANGENT_LEVEL  # the case the rule is for
    counts = cell_counts(g, ex.surface_points)
    width = 0.5 * ex.config.svm.sigma_for(2)
    X, N = ex.surface_points, ex._surface_n.view()
    known = np.isfinite(N).all(axis=1)

    Xs, ys = ex.training_set()
    free = cell_counts(g, Xs[ys == 0])
    sigma = ex.config.svm.sigma_for(2)

    def reported(level: float) -> np.ndarray:
        moved = through_contacts(shape_mask(est.P, level), counts, g, width, 0.05)
        lined = through_tangents(moved, g, X[known], N[known], ex.config.tangent_width, TANGENT_PRIOR)
        return closed_where_unvisited(lined, g, free, UNVISITED_CLOSING * sigma, UNVISITED_CLEARANCE * sigma)

    np.testing.assert_array_equal(est.mask, reported(TANGENT_LEVEL))
    low = reported(est.level)
    far = (signed_distance(shape_mask(counts.reshape(g.shape), 0.5), g) > 0.1).reshape(g.shape)
    assert not (est.mask & ~low & far).any()
    assert (low & ~est.mask).any()
