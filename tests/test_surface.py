"""The estimate moved onto the surface contacts (``estimate_level = "surface"``)."""

from __future__ import annotations

import numpy as np
import pytest

from ergoprobe.config import RunConfig
from ergoprobe.estimate.base import shape_mask, signed_distance, smooth_sum, through_contacts
from ergoprobe.estimate.pieces import closed_where_unvisited, without_unsupported_pieces
from ergoprobe.explorer import cell_counts
from ergoprobe.grid import Grid
from ergoprobe.sim import simulate
from ergoprobe.world.scene import load_scene, random_start

G = Grid.regular(np.array([[0.0, 1.0], [0.0, 1.0]]), 200)
R = np.linalg.norm(G.points - 0.5, axis=1).reshape(G.shape)


def _disc(r: float) -> np.ndarray:
    return R <= r


def _ring(r: float, m: int, rng: np.random.Generator | None = None, sd: float = 0.0) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, m, endpoint=False)
    rr = r + (rng.normal(0, sd, m) if rng is not None else 0.0)
    return np.stack([0.5 + rr * np.cos(a), 0.5 + rr * np.sin(a)], 1)


def _radius(mask: np.ndarray) -> float:
    return float(np.sqrt(mask.sum() * G.cell_volume / np.pi))


def test_smooth_sum_is_the_sum_of_gaussians():
    v = np.zeros(G.shape)
    v[30, 40], v[150, 20] = 2.0, 1.0
    s = smooth_sum(v, G, 0.05)
    x = G.points
    ref = sum(
        w * np.exp(-np.sum((x - G.points[np.ravel_multi_index(ij, G.shape)]) ** 2, 1) / 0.05**2)
        for w, ij in ((2.0, (30, 40)), (1.0, (150, 20)))
    )
    np.testing.assert_allclose(s.ravel(), ref, rtol=1e-10, atol=1e-12)


def test_signed_distance_of_a_disc():
    sd = signed_distance(_disc(0.2), G)
    band = np.abs(R - 0.2) < 0.1
    np.testing.assert_allclose(sd[band], (R - 0.2)[band], atol=G.spacing[0])


@pytest.mark.parametrize(("r0", "r1"), [(0.12, 0.15), (0.18, 0.15), (0.15, 0.15)])
def test_boundary_moves_onto_contacts_all_around(r0, r1):
    c = cell_counts(G, _ring(r1, 400))
    out = through_contacts(_disc(r0), c, G, width=0.035, clip=0.05)
    assert _radius(out) == pytest.approx(r1, abs=1.5 * G.spacing[0])


def test_noisy_contacts_give_an_unbiased_boundary():
    rng = np.random.default_rng(0)
    c = cell_counts(G, _ring(0.15, 2000, rng, sd=0.02))
    out = through_contacts(_disc(0.12), c, G, width=0.035, clip=0.06)
    assert _radius(out) == pytest.approx(0.15, abs=0.004)


def test_far_from_contacts_the_boundary_moves_by_far():
    c = cell_counts(G, _ring(0.15, 40)[:10])  # contacts on one side only
    out = through_contacts(_disc(0.15), c, G, width=0.035, clip=0.05, far=0.02)
    far_side = (G.points[:, 0] < 0.4).reshape(G.shape)  # the contacts are at x > 0.5 + 0.15 cos(<= 81 deg)
    r_far = R[out & far_side].max()
    assert r_far == pytest.approx(0.17, abs=1.5 * G.spacing[0])
    np.testing.assert_array_equal(through_contacts(_disc(0.15), np.zeros(G.size), G, 0.035, 0.05), _disc(0.15))


def test_empty_solid_stays_empty():
    empty = np.zeros(G.shape, dtype=bool)
    c = cell_counts(G, _ring(0.15, 40))
    assert not through_contacts(empty, c, G, 0.035, 0.05, far=0.02).any()
    assert shape_mask(np.zeros(G.shape), 0.5).sum() == 0


def test_surface_rule_leaves_the_loop_alone():
    """The target is masked with the level set under both rules: the same run, bit for bit."""
    sc = random_start(load_scene("square"), 2)
    cfg = RunConfig(duration=4.0, noise=0.03, position_noise=0.02)
    a = simulate(sc, cfg.replace(estimate_level="contacts"), seed=2)
    b = simulate(sc, cfg.replace(estimate_level="surface"), seed=2)
    np.testing.assert_array_equal(a.arrays["x"], b.arrays["x"])
    assert a.metrics["estimates"] == b.metrics["estimates"]
    assert b.metrics["iou"] == b.metrics["estimates"]["surface"]["iou"]
    assert a.metrics["iou"] == a.metrics["estimates"]["contacts"]["iou"]


def test_surface_rule_removes_the_shrinkage_under_position_noise():
    """Noisy sweep (3 % flips, position noise 0.02) on the disc, three starts, the raw
    positions (the shrinkage the rule is for; smoothed positions shrink it less): the estimate
    moved onto the contacts has a smaller area error than the level set on every start."""
    cfg = RunConfig(duration=20.0, noise=0.03, position_noise=0.02, position_smoothing=0)
    for s in (0, 1, 2):
        m = simulate(random_start(load_scene("circle"), s), cfg, seed=s).metrics["estimates"]
        assert m["surface"]["area_error"] < 0.6 * m["contacts"]["area_error"], m
        assert m["surface"]["iou"] > m["contacts"]["iou"], m


def test_noisy_level_moves_the_papers_level_set_and_leaves_the_loop_alone(monkeypatch):
    """Noisy sweep on the triangle, three starts: :data:`~ergoprobe.explorer.NOISY_LEVEL`
    changes only the reported estimate (the path is the same bit for bit), which is
    ``{P >= 0.5}`` moved onto the contacts where the level through them is lower (and out by
    :data:`~ergoprobe.explorer.SMOOTHED_FAR_SHIFT` far from them, without the pieces no
    contact supports, closed where no free reading came), and summed
    over the starts it claims less free space than the level set through the contacts, whose
    low level takes in pockets beside the object that the probe never sampled."""
    from ergoprobe import explorer
    from ergoprobe.sim import eval_grid_for, simulate_full

    cfg = RunConfig(duration=15.0, noise=0.03, position_noise=0.02)
    extra = np.zeros(2)
    for s in (0, 1, 2):
        scene = random_start(load_scene("triangle"), s)
        res, ex = simulate_full(scene, cfg, seed=s)
        g = eval_grid_for(scene.bounds, cfg)
        est = ex.estimate(g)
        monkeypatch.setattr(explorer, "NOISY_LEVEL", 0.0)
        off, _ = simulate_full(scene, cfg, seed=s)
        low = ex.estimate(g).mask
        monkeypatch.undo()
        np.testing.assert_array_equal(res.arrays["x"], off.arrays["x"])
        assert est.level < explorer.NOISY_LEVEL  # the case the rule is for
        counts = cell_counts(g, ex.surface_points)
        far = explorer.SMOOTHED_FAR_SHIFT * cfg.smoothed_sd
        moved = through_contacts(shape_mask(est.P, explorer.NOISY_LEVEL), counts, g, 0.035, 0.05, far)
        moved = without_unsupported_pieces(moved, g, ex.surface_points, explorer.PIECE_REACH * cfg.svm.sigma)
        Xs, ys = ex.training_set()
        reach, clear = explorer.UNVISITED_CLOSING * cfg.svm.sigma, explorer.UNVISITED_CLEARANCE * cfg.svm.sigma
        moved = closed_where_unvisited(moved, g, cell_counts(g, Xs[ys == 0]), reach, clear)
        seen = cell_counts(g, ex.training_set()[0])
        np.testing.assert_array_equal(est.mask, ex._reported(moved, est.level, seen, g))
        free = (scene.sdf(g.points) > 0).reshape(g.shape)
        extra += [(est.mask & free).sum(), (low & free).sum()]
    assert extra[0] < 0.9 * extra[1], extra  # this code: 0.79


@pytest.mark.parametrize(
    ("changes", "applies"),
    [
        ({"noise": 0.03, "position_noise": 0.02}, True),  # smoothed: 0.006 left in a free reading
        ({"noise": 0.03, "position_noise": 0.02, "position_smoothing": 0}, False),  # raw: 0.02
        ({"sensing": "robot"}, True),  # a drift, shared along the path, and a jitter of 0.002
        ({}, False),  # exact positions: the tangent-line step's own level
    ],
)
def test_noisy_level_applies_where_the_error_blurs_the_posterior_little(changes, applies):
    from ergoprobe.config import config_from_dict
    from ergoprobe.explorer import NOISY_BLUR, Explorer

    cfg = config_from_dict(changes)
    ex = Explorer(np.array([[0.0, 1.0], [0.0, 1.0]]), cfg)
    ex._surface.extend(np.array([[0.5, 0.5]]))  # one surface contact: the rule is about them
    assert ex._noisy_level_applies() is applies
    assert (cfg.free_jitter <= NOISY_BLUR * cfg.svm.sigma) is (applies or not changes)
