"""Detached pieces without a surface contact of their own (``ergoprobe.estimate.pieces``)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import label

from ergoprobe.estimate.pieces import closed_where_unvisited, without_unsupported_pieces
from ergoprobe.grid import Grid

G = Grid.regular(np.array([[0.0, 1.0], [0.0, 1.0]]), 200)
XY = G.points.reshape((*G.shape, 2))
REACH = 0.07


def _disc(c: tuple[float, float], r: float) -> np.ndarray:
    return np.linalg.norm(XY - np.array(c), axis=-1) <= r


def _on_circle(c: tuple[float, float], r: float, angles: np.ndarray) -> np.ndarray:
    return np.stack([c[0] + r * np.cos(angles), c[1] + r * np.sin(angles)], 1)


BODY = ((0.5, 0.5), 0.15)
BLOB = ((0.5, 0.73), 0.04)  # 0.04 beyond the body, radius 0.04: a detached piece
RING = _on_circle(*BODY, np.linspace(0, 2 * np.pi, 40, endpoint=False))


def test_a_blob_whose_contacts_the_body_explains_goes():
    inner_side = _on_circle(BLOB[0], 0.03, np.array([-2.0, -1.57, -1.1]))  # toward the body
    mask = _disc(*BODY) | _disc(*BLOB)
    out = without_unsupported_pieces(mask, G, np.vstack([RING, inner_side]), REACH)
    np.testing.assert_array_equal(out, _disc(*BODY))


def test_a_blob_with_a_contact_beyond_reach_stays():
    far_side = _on_circle(BLOB[0], 0.035, np.array([1.57]))  # 0.115 beyond the body's surface
    mask = _disc(*BODY) | _disc(*BLOB)
    np.testing.assert_array_equal(without_unsupported_pieces(mask, G, np.vstack([RING, far_side]), REACH), mask)
    # the same contact is explained by the body once the reach is longer than its distance
    np.testing.assert_array_equal(without_unsupported_pieces(mask, G, np.vstack([RING, far_side]), 0.13), _disc(*BODY))


def test_a_piece_without_contacts_goes_and_two_touched_objects_stay():
    a, b = ((0.25, 0.3), 0.1), ((0.72, 0.7), 0.12)
    ring_a = _on_circle(*a, np.linspace(0, 6, 12))
    ring_b = _on_circle(*b, np.linspace(0, 6, 12))
    mask = _disc(*a) | _disc(*b)
    np.testing.assert_array_equal(without_unsupported_pieces(mask, G, np.vstack([ring_a, ring_b]), REACH), mask)
    np.testing.assert_array_equal(without_unsupported_pieces(mask, G, ring_b, REACH), _disc(*b))
    # one piece, or no contact at all: the largest piece stays whatever the contacts
    np.testing.assert_array_equal(without_unsupported_pieces(_disc(*a), G, ring_b, REACH), _disc(*a))
    np.testing.assert_array_equal(without_unsupported_pieces(mask, G, np.zeros((0, 2)), REACH), _disc(*b))


def test_the_second_of_two_blobs_is_judged_without_the_first():
    """A small blob explained only by a larger blob, which the body explains: both go."""
    blob2 = ((0.5, 0.83), 0.03)  # beyond BLOB, 0.025 apart
    mask = _disc(*BODY) | _disc(*BLOB) | _disc(*blob2)
    down = np.array([-1.57])
    contacts = np.vstack([RING, _on_circle(BLOB[0], 0.03, down), _on_circle(blob2[0], 0.02, down)])
    assert (np.linalg.norm(contacts[-1] - np.array(BODY[0])) - BODY[1]) > REACH  # the body does not explain it
    np.testing.assert_array_equal(without_unsupported_pieces(mask, G, contacts, REACH), _disc(*BODY))


def _reference(mask: np.ndarray, points: np.ndarray, reach: float) -> np.ndarray:
    """The rule written out: brute-force distances to every cell of every piece, a contact at a time."""
    parts, n = label(mask)
    if n <= 1:
        return mask
    dist = np.array([[np.min(np.linalg.norm(XY[parts == j] - p, axis=1)) for p in points] for j in range(1, n + 1)])
    dist = dist.reshape(n, len(points))
    sizes = np.array([(parts == j).sum() for j in range(1, n + 1)])
    kept = np.ones(n, dtype=bool)
    owner = dist.argmin(axis=0) if len(points) else np.zeros(0, dtype=int)
    for i in np.argsort(sizes, kind="stable")[:-1]:
        ok = False
        for k in np.flatnonzero(owner == i):
            others = [dist[j, k] for j in range(n) if j != i and kept[j]]
            ok = ok or all(d > reach for d in others)
        kept[i] = ok
    keep = np.concatenate([[False], kept])
    return keep[parts]


@pytest.mark.parametrize("seed", range(6))
def test_random_pieces_agree_with_the_rule_written_out(seed):
    rng = np.random.default_rng(seed)
    mask = np.zeros(G.shape, dtype=bool)
    for _ in range(rng.integers(2, 6)):
        mask |= _disc(tuple(rng.uniform(0.15, 0.85, 2)), rng.uniform(0.02, 0.1))
    points = rng.uniform(0.05, 0.95, (rng.integers(0, 12), 2))
    out = without_unsupported_pieces(mask, G, points, REACH)
    np.testing.assert_array_equal(out, _reference(mask, points, REACH))
    assert not (out & ~mask).any()  # never a cell added
    parts, _ = label(mask)
    for j in np.unique(parts[out]):
        assert out[parts == j].all()  # whole pieces only


@pytest.mark.parametrize("seed", [0, 1])
def test_every_touched_object_of_a_noisy_run_keeps_its_piece(seed):
    """``multi`` under the noisy sweep (3 % flips, position noise 0.02): each object the probe
    touched (three surface contacts within 0.03 of it, judged on the truth here only) still
    has estimate on it after the pieces without a contact of their own are dropped."""
    from ergoprobe.config import RunConfig
    from ergoprobe.explorer import PIECE_REACH
    from ergoprobe.sim import eval_grid_for, simulate_full
    from ergoprobe.world.scene import load_scene, random_start

    assert PIECE_REACH > 0  # the rule is on
    scene = random_start(load_scene("multi"), seed)
    cfg = RunConfig(duration=20.0, noise=0.03, position_noise=0.02)
    _, ex = simulate_full(scene, cfg, seed=seed)
    grid = eval_grid_for(scene.bounds, cfg)
    mask = ex.estimate(grid).mask
    touched = 0
    for obj in scene.objects:
        if (np.abs(obj.sdf(ex.surface_points)) < 0.03).sum() >= 3:
            touched += 1
            inside = (obj.sdf(grid.points) <= 0).reshape(grid.shape)
            assert (mask & inside).sum() > 0.5 * inside.sum(), obj
    assert touched >= 2  # the case the test is for: more than one object


def _channel(x0: float, x1: float, half: float) -> np.ndarray:
    """Cells of a horizontal channel ``x0 <= x <= x1``, ``|y - 0.5| <= half``."""
    return (XY[..., 0] >= x0) & (XY[..., 0] <= x1) & (np.abs(XY[..., 1] - 0.5) <= half)


def _free_counts(points: np.ndarray) -> np.ndarray:
    from ergoprobe.explorer import cell_counts

    return cell_counts(G, points.reshape(-1, 2))


def test_a_channel_no_free_reading_entered_is_closed():
    body = _disc(*BODY)
    carved = body & ~_channel(0.5, 0.7, 0.015)  # 0.03 wide, from the centre out of the right side
    outside = _on_circle(BODY[0], 0.25, np.linspace(0, 2 * np.pi, 200, endpoint=False))  # the path, away
    out = closed_where_unvisited(carved, G, _free_counts(outside), 0.03, 0.02)
    assert not (out & ~body).any()  # a disc is its own closing
    # all but the mouth's outermost cells, where a disk outside the disc reaches in
    assert (body & ~out).sum() <= 8 < (body & ~carved).sum() // 10


def test_a_channel_the_probe_entered_stays_open():
    carved = _disc(*BODY) & ~_channel(0.5, 0.7, 0.015)
    inside = np.stack([np.linspace(0.505, 0.7, 40), np.full(40, 0.5)], 1)  # free readings along it
    out = closed_where_unvisited(carved, G, _free_counts(inside), 0.03, 0.02)
    np.testing.assert_array_equal(out[_channel(0.5, 0.6, 0.01)], False)
    assert not (out & ~carved & _channel(0.0, 0.66, 0.015)).any()  # nothing inside the object added


def test_a_notch_wider_than_the_disk_stays_and_nothing_is_removed():
    notched = _disc(*BODY) & ~_channel(0.5, 0.7, 0.045)  # 0.09 wide, more than the disk's 0.06
    out = closed_where_unvisited(notched, G, np.zeros(G.size), 0.03, 0.02)
    assert not (notched & ~out).any()  # never a cell removed
    # only the notch's four concave corners, each rounded by the disk: r^2 (1 - pi / 4) apiece
    assert (out & ~notched).sum() * G.cell_volume < 4 * 1.5 * 0.03**2 * (1 - np.pi / 4)
    # a square is its own closing: the corners of a convex solid are not rounded off
    sq = (np.abs(XY - 0.5) <= 0.15).all(axis=-1)
    np.testing.assert_array_equal(closed_where_unvisited(sq, G, np.zeros(G.size), 0.03, 0.02), sq)


def _closed_on_the_whole_grid(mask: np.ndarray, free: np.ndarray, radius: float, clearance: float) -> np.ndarray:
    """The closing written out on the whole grid: no box."""
    from scipy.ndimage import binary_closing, distance_transform_edt

    h = float(G.spacing[0])
    k = int(np.ceil(radius / h))
    a = np.arange(-k, k + 1) * h
    disk = a[:, None] ** 2 + a[None, :] ** 2 <= radius**2 + 1e-12
    pad = 2 * k + 1
    closed = binary_closing(np.pad(mask, pad), disk)[pad:-pad, pad:-pad]
    far = distance_transform_edt(~free, sampling=G.spacing) > clearance if free.any() else True
    return mask | (closed & far)


@pytest.mark.parametrize("seed", range(6))
def test_the_closing_on_the_solids_box_is_the_closing_on_the_whole_grid(seed):
    rng = np.random.default_rng(seed)
    mask = np.zeros(G.shape, dtype=bool)
    for _ in range(rng.integers(1, 5)):  # discs with notches, some near the workspace's edge
        c, r = tuple(rng.uniform(0.05, 0.95, 2)), rng.uniform(0.05, 0.15)
        mask |= _disc(c, r) & ~((np.abs(XY[..., 1] - c[1]) < rng.uniform(0.005, 0.03)) & (XY[..., 0] > c[0]))
    free_pts = rng.uniform(0.0, 1.0, (rng.integers(0, 300), 2))
    free = _free_counts(free_pts).reshape(G.shape) > 0
    out = closed_where_unvisited(mask, G, free.reshape(-1).astype(float), 0.028, 0.021)
    np.testing.assert_array_equal(out, _closed_on_the_whole_grid(mask, free, 0.028, 0.021))
