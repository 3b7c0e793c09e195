"""World: signed distance functions, scene files, non-penetration contact, the binary sensor."""

import json

import numpy as np
import pytest

from ergoprobe.errors import ConfigError
from ergoprobe.world import (
    BUILTIN_SCENES,
    Box,
    Circle,
    ContactModel,
    ContactSensor,
    Ellipse,
    Polygon,
    Sphere,
    Torus,
    load_scene,
)
from ergoprobe.world.scene import scene_from_dict
from ergoprobe.world.shapes import shape_from_spec

SQ2 = np.sqrt(2.0)


# -- signed distance functions ----------------------------------------------------------------------
def test_circle_sdf():
    c = Circle(np.array([0.5, 0.4]), 0.2)
    p = np.array([[0.5, 0.4], [0.7, 0.4], [0.5, 0.1], [0.5 + 0.3 / SQ2, 0.4 + 0.3 / SQ2], [0.6, 0.4]])
    np.testing.assert_allclose(c.sdf(p), [-0.2, 0.0, 0.1, 0.1, -0.1], atol=1e-15)
    np.testing.assert_allclose(c.bbox(), [[0.3, 0.7], [0.2, 0.6]], atol=1e-15)


def test_sphere_sdf():
    s = Sphere(np.array([0.5, 0.5, 0.5]), 0.25)
    assert s.dim == 3
    p = np.array([[0.5, 0.5, 0.5], [0.5, 0.5, 1.0], [0.6, 0.6, 0.6], [1.0, 1.0, 1.0]])
    np.testing.assert_allclose(s.sdf(p), [-0.25, 0.25, 0.1 * np.sqrt(3) - 0.25, 0.5 * np.sqrt(3) - 0.25], atol=1e-15)


def test_box_sdf_axis_aligned():
    b = Box(np.array([0.5, 0.5]), np.array([0.4, 0.2]))
    p = np.array([[0.5, 0.5], [0.5, 0.8], [0.9, 0.5], [0.8, 0.7], [0.6, 0.5], [0.5, 0.45]])
    # inside: minus the distance to the nearest side; outside a corner: Euclidean to the corner
    np.testing.assert_allclose(b.sdf(p), [-0.1, 0.2, 0.2, 0.1 * SQ2, -0.1, -0.05], atol=1e-15)


def test_box_sdf_rotated():
    # a 0.2 x 0.2 square rotated by 45 degrees has a corner at distance 0.1 sqrt(2) on the x axis
    sq = Box(np.array([0.5, 0.5]), np.array([0.2, 0.2]), 45.0)
    p = np.array([[0.5, 0.5], [0.7, 0.5], [0.5, 0.5 + 0.1 * SQ2], [0.5 + 0.1, 0.5 + 0.1]])
    np.testing.assert_allclose(sq.sdf(p), [-0.1, 0.2 - 0.1 * SQ2, 0.0, SQ2 * 0.1 - 0.1], atol=1e-12)
    # a 0.4 x 0.1 bar rotated by +30 degrees (counter-clockwise): its long axis points at 30 deg
    bar = Box(np.array([0.5, 0.5]), np.array([0.4, 0.1]), 30.0)
    a, b = np.deg2rad(30.0), np.deg2rad(-30.0)
    on_axis = np.array([0.5 + 0.15 * np.cos(a), 0.5 + 0.15 * np.sin(a)])
    off_axis = np.array([0.5 + 0.15 * np.cos(b), 0.5 + 0.15 * np.sin(b)])
    tip = np.array([0.5 + 0.3 * np.cos(a), 0.5 + 0.3 * np.sin(a)])
    d = bar.sdf(np.array([on_axis, off_axis, tip]))
    np.testing.assert_allclose(d, [-0.05, 0.15 * np.sin(np.deg2rad(60.0)) - 0.05, 0.1], atol=1e-12)
    # corners and bounding box agree with the rotation
    corners = bar.corners()
    np.testing.assert_allclose(bar.sdf(corners), 0.0, atol=1e-12)
    half = np.array([0.2 * np.cos(a) + 0.05 * np.sin(a), 0.2 * np.sin(a) + 0.05 * np.cos(a)])
    np.testing.assert_allclose(bar.bbox(), np.stack([0.5 - half, 0.5 + half], 1), atol=1e-12)


def test_box_sdf_3d():
    b = Box(np.array([0.5, 0.5, 0.5]), np.array([0.2, 0.4, 0.6]))
    p = np.array([[0.5, 0.5, 0.5], [0.7, 0.8, 0.9], [0.5, 0.5, 0.85], [0.55, 0.5, 0.5]])
    np.testing.assert_allclose(b.sdf(p), [-0.1, 0.1 * np.sqrt(3), 0.05, -0.05], atol=1e-12)
    assert b.corners().shape == (8, 3)


def test_ellipse_sdf_sign_and_axes():
    e = Ellipse(np.array([0.5, 0.5]), np.array([0.3, 0.1]), 30.0)
    a = np.deg2rad(30.0)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    t = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    boundary = 0.5 + (np.stack([0.3 * np.cos(t), 0.1 * np.sin(t)], 1)) @ R.T
    np.testing.assert_allclose(e.sdf(boundary), 0.0, atol=1e-12)
    # along the semi-axes the first-order distance is exact
    major, minor = R[:, 0], R[:, 1]
    for delta in (-0.05, 0.02, 0.1):
        assert e.sdf((0.5 + (0.3 + delta) * major)[None])[0] == pytest.approx(delta, abs=1e-12)
        assert e.sdf((0.5 + (0.1 + delta * 0.5) * minor)[None])[0] == pytest.approx(delta * 0.5, abs=1e-12)
    # sign: 0.25 along the long axis is inside; 0.25 at -30 deg (60 deg off the axis) is outside
    b = np.deg2rad(-30.0)
    assert e.sdf(np.array([[0.5 + 0.25 * np.cos(a), 0.5 + 0.25 * np.sin(a)]]))[0] < 0
    assert e.sdf(np.array([[0.5 + 0.25 * np.cos(b), 0.5 + 0.25 * np.sin(b)]]))[0] > 0
    assert e.sdf(np.array([[0.5, 0.5]]))[0] < 0
    # bounding box touches the boundary samples
    bb = e.bbox()
    dense = (
        0.5
        + np.stack([0.3 * np.cos(np.linspace(0, 2 * np.pi, 20001)), 0.1 * np.sin(np.linspace(0, 2 * np.pi, 20001))], 1)
        @ R.T
    )
    np.testing.assert_allclose(bb, np.stack([dense.min(0), dense.max(0)], 1), atol=1e-6)


def seg_dist(p, a, b):
    ab = b - a
    t = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0, 1)
    return float(np.linalg.norm(p - a - t * ab))


SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
L_SHAPE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]])


@pytest.mark.parametrize("reverse", [False, True])
def test_polygon_convex_exact(reverse):
    v = SQUARE[::-1] if reverse else SQUARE
    poly = Polygon(v)
    p = np.array([[0.5, 0.5], [2.0, 0.5], [2.0, 2.0], [0.5, 0.1], [-0.3, 0.5], [0.5, 1.0], [1.0, 0.3]])
    np.testing.assert_allclose(poly.sdf(p), [-0.5, 1.0, SQ2, -0.1, 0.3, 0.0, 0.0], atol=1e-15)
    assert poly.area() == pytest.approx(1.0)


@pytest.mark.parametrize("reverse", [False, True])
def test_polygon_concave_exact(reverse):
    v = L_SHAPE[::-1] if reverse else L_SHAPE
    poly = Polygon(v)
    p = np.array(
        [
            [1.5, 1.5],  # in the notch: 0.5 to both inner edges
            [1.2, 1.2],  # near the re-entrant corner, outside
            [1.3, 1.4],  # outside, nearest the edge x = 1
            [0.3, 0.6],  # inside, nearest x = 0
            [1.5, 0.8],  # inside, nearest the inner edge y = 1
            [0.4, 1.0],  # inside, ray along a horizontal edge through a vertex
            [0.9, 1.5],  # inside, close to the inner edge x = 1
            [3.0, 3.0],  # far outside: sqrt(5) to (2, 1) and (1, 2)
            [1.0, 1.0],  # the re-entrant vertex
        ]
    )
    expected = [0.5, 0.2, 0.3, -0.3, -0.2, -0.4, -0.1, np.sqrt(5.0), 0.0]
    np.testing.assert_allclose(poly.sdf(p), expected, atol=1e-15)
    assert poly.area() == pytest.approx(3.0)


def test_polygon_random_points_against_brute_force():
    rng = np.random.default_rng(0)
    # a concave star
    k = 7
    ang = np.arange(2 * k) * np.pi / k
    r = np.where(np.arange(2 * k) % 2 == 0, 0.4, 0.15)
    v = 0.5 + np.stack([r * np.cos(ang), r * np.sin(ang)], 1)
    poly = Polygon(v)
    pts = rng.random((300, 2))
    d = poly.sdf(pts)
    for p, dp in zip(pts, d, strict=True):
        exact = min(seg_dist(p, v[i], v[(i + 1) % len(v)]) for i in range(len(v)))
        assert abs(dp) == pytest.approx(exact, abs=1e-12)
    # sign: winding number of the point (non-zero inside a simple polygon)
    rel = v[None, :, :] - pts[:, None, :]
    a1 = np.arctan2(rel[..., 1], rel[..., 0])
    dang = np.diff(np.concatenate([a1, a1[:, :1]], axis=1), axis=1)
    dang = (dang + np.pi) % (2 * np.pi) - np.pi
    inside = np.abs(dang.sum(1)) > np.pi
    assert inside.sum() > 20
    np.testing.assert_array_equal(d < 0, inside)


def test_torus_sdf():
    t = Torus(np.array([0.5, 0.5, 0.5]), 0.25, 0.1)
    p = np.array(
        [
            [0.75, 0.5, 0.5],  # tube centre
            [0.5, 0.5, 0.5],  # centre of the hole
            [0.5, 0.25, 0.6],  # on the tube, top
            [0.5, 0.75, 0.7],  # above the tube
            [0.5, 1.5, 0.5],  # far along y
            [0.5 + 0.25 / SQ2, 0.5 + 0.25 / SQ2, 0.55],
        ]
    )
    np.testing.assert_allclose(t.sdf(p), [-0.1, 0.15, 0.0, 0.1, 0.65, -0.05], atol=1e-14)
    np.testing.assert_allclose(t.bbox(), [[0.15, 0.85], [0.15, 0.85], [0.4, 0.6]], atol=1e-15)


def pentagram():
    a = np.pi / 2 + np.arange(5) * 2 * np.pi / 5
    pts = np.stack([0.5 + 0.3 * np.cos(a), 0.5 + 0.3 * np.sin(a)], 1)
    return pts[[0, 2, 4, 1, 3]]


def test_self_intersecting_polygon_rejected():
    spec = {"type": "polygon", "vertices": pentagram().tolist()}
    with pytest.raises(ConfigError, match="cross") as exc:
        shape_from_spec(spec, 2)
    assert exc.value.key == "vertices"
    data = {"bounds": [[0, 1], [0, 1]], "start": [0.05, 0.05], "objects": [spec]}
    with pytest.raises(ConfigError) as exc:
        scene_from_dict(data, source="star.yaml")
    assert "objects[0].vertices" in str(exc.value) and "star.yaml" in str(exc.value)
    # a bow tie encloses no net area and is rejected too
    bow = {"type": "polygon", "vertices": [[0.2, 0.2], [0.8, 0.8], [0.8, 0.2], [0.2, 0.8]]}
    with pytest.raises(ConfigError):
        shape_from_spec(bow, 2)
    # a simple concave polygon is accepted
    assert isinstance(shape_from_spec({"type": "polygon", "vertices": L_SHAPE.tolist()}, 2), Polygon)


# -- scene files -------------------------------------------------------------------------------------------
def base_scene():
    return {
        "name": "t",
        "dim": 2,
        "bounds": [[0.0, 1.0], [0.0, 1.0]],
        "start": [0.1, 0.1],
        "objects": [{"type": "circle", "center": [0.5, 0.5], "radius": 0.2}],
    }


def test_scene_from_dict_ok():
    sc = scene_from_dict(base_scene())
    assert sc.dim == 2 and sc.name == "t"
    assert sc.sdf(np.array([[0.5, 0.5]]))[0] == pytest.approx(-0.2)
    # round trip through to_dict
    again = scene_from_dict(sc.to_dict())
    pts = np.random.default_rng(1).random((50, 2))
    np.testing.assert_allclose(again.sdf(pts), sc.sdf(pts), atol=0)


def _mutate(path, value):
    d = base_scene()
    node = d
    for p in path[:-1]:
        node = node[p]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


@pytest.mark.parametrize(
    ("path", "value", "key"),
    [
        (("colour",), "red", "colour"),  # unknown top-level key
        (("objects", 0, "radiuss"), 0.2, "objects[0].radiuss"),  # unknown object key
        (("objects", 0, "radius"), "big", "objects[0].radius"),  # wrong type
        (("objects", 0, "radius"), True, "objects[0].radius"),  # a bool is not a number
        (("objects", 0, "radius"), -0.1, "objects[0].radius"),  # must be positive
        (("objects", 0, "center"), [0.5, 0.5, 0.5], "objects[0].center"),  # wrong length
        (("objects", 0, "type"), "hexagon", "objects[0].type"),  # unknown type
        (("objects", 0, "type"), "torus", "objects[0].type"),  # a 3D shape in 2D
        (("objects", 0, "radius"), KeyError, "objects[0].radius"),  # missing key
        (("objects", 0, "center"), [0.9, 0.5], "objects[0]"),  # object outside the bounds
        (("start",), [0.5, 0.5], "start"),  # start inside the object
        (("start",), [1.5, 0.5], "start"),  # start outside the bounds
        (("start",), [0.1, 0.1, 0.1], "start"),  # start of the wrong length
        (("start",), "here", "start"),  # start not numbers
        (("dim",), 4, "dim"),
        (("dim",), 3, "bounds"),  # dim disagrees with the bounds
        (("bounds",), [[0, 1], [1, 0]], "bounds"),
        (("bounds",), KeyError, "bounds"),
        (("objects",), [], "objects"),
        (("objects",), KeyError, "objects"),
        (("name",), 5, "name"),
    ],
)
def test_scene_from_dict_errors_name_the_key(path, value, key):
    data = _mutate(path, value)
    with pytest.raises(ConfigError) as exc:
        scene_from_dict(data, source="my_scene.yaml")
    assert exc.value.key == key
    assert f"'{key}'" in str(exc.value)
    assert "my_scene.yaml" in str(exc.value)


def test_sphere_in_2d_and_circle_in_3d_rejected():
    d3 = {
        "bounds": [[0, 1]] * 3,
        "start": [0.05] * 3,
        "objects": [{"type": "circle", "center": [0.5] * 3, "radius": 0.1}],
    }
    with pytest.raises(ConfigError, match="not available in 3D"):
        scene_from_dict(d3)
    d2 = base_scene()
    d2["objects"] = [{"type": "sphere", "center": [0.5, 0.5], "radius": 0.1}]
    with pytest.raises(ConfigError, match="not available in 2D"):
        scene_from_dict(d2)


def test_load_scene_yaml_and_json(tmp_path):
    yaml_text = """\
name: two
bounds: [[0, 2], [0, 1]]
start: [0.1, 0.1]
objects:
  - {type: box, center: [1.0, 0.5], size: [0.4, 0.2], angle: 10}
  - type: polygon
    vertices: [[1.5, 0.2], [1.9, 0.2], [1.7, 0.6]]
"""
    yp = tmp_path / "two.yaml"
    yp.write_text(yaml_text)
    sc = load_scene(yp)
    assert sc.name == "two" and len(sc.objects) == 2 and sc.dim == 2
    assert sc.sdf(np.array([[1.0, 0.5]]))[0] == pytest.approx(-0.1)
    jp = tmp_path / "three.json"
    jp.write_text(
        json.dumps(
            {
                "bounds": [[0, 1]] * 3,
                "start": [0.05, 0.05, 0.05],
                "objects": [{"type": "torus", "center": [0.5, 0.5, 0.5], "major_radius": 0.2, "minor_radius": 0.05}],
            }
        )
    )
    sc3 = load_scene(str(jp))
    assert sc3.dim == 3 and sc3.name == "three"
    assert sc3.sdf(np.array([[0.7, 0.5, 0.5]]))[0] == pytest.approx(-0.05)
    # a key error in a file names the file and the key
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml_text.replace("angle: 10", "angel: 10"))
    with pytest.raises(ConfigError) as exc:
        load_scene(bad)
    assert str(bad) in str(exc.value) and "objects[0].angel" in str(exc.value)


@pytest.mark.parametrize(
    ("fname", "text"),
    [
        ("broken.yaml", "bounds: [[0, 1], [0, 1]\nobjects: [\n"),
        ("broken.json", '{"bounds": [[0, 1], [0, 1]], "objects": [}'),
        ("list.yaml", "- 1\n- 2\n"),
    ],
)
def test_load_scene_unparseable_file_names_it(tmp_path, fname, text):
    p = tmp_path / fname
    p.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_scene(p)
    assert str(p) in str(exc.value)


def test_load_scene_missing_and_unknown(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_scene(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="unknown scene"):
        load_scene("no_such_builtin")


@pytest.mark.parametrize("name", sorted(BUILTIN_SCENES))
def test_every_builtin_loads(name):
    sc = load_scene(name)
    assert sc is BUILTIN_SCENES[name]
    assert sc.dim == (3 if name == "torus" else 2)
    assert sc.sdf(sc.start[None])[0] > 0
    # objects have interior inside the workspace
    rng = np.random.default_rng(2)
    pts = sc.bounds[:, 0] + rng.random((8000, sc.dim)) * (sc.bounds[:, 1] - sc.bounds[:, 0])
    frac = np.mean(sc.sdf(pts) < 0)
    assert 0.005 < frac < 0.6
    # the scene file mapping rebuilds it
    again = scene_from_dict(sc.to_dict())
    np.testing.assert_allclose(again.sdf(pts[:500]), sc.sdf(pts[:500]), atol=1e-12)


# -- non-penetration --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(BUILTIN_SCENES))
def test_steps_into_objects_never_penetrate(name):
    sc = BUILTIN_SCENES[name]
    cm = ContactModel(sc, walls=True, restitution=0.0)
    rng = np.random.default_rng(sum(map(ord, name)))
    lo, hi = sc.bounds[:, 0], sc.bounds[:, 1]
    pts = lo + rng.random((40000, sc.dim)) * (hi - lo)
    phis = sc.sdf(pts)
    targets = pts[phis < -1e-3][:60]
    assert len(targets) >= 30
    n_contact = 0
    for tgt in targets:
        # a start outside, a short step (up to 0.08) away, aimed at the target inside
        for _ in range(50):
            d = rng.normal(size=sc.dim)
            p0 = np.clip(tgt + rng.uniform(0.005, 0.08) * d / np.linalg.norm(d), lo, hi)
            if cm.phi(p0) > 0:
                break
        else:
            continue
        p = p0
        # keep pushing towards (and past) the target: the probe rests on the surface
        for _ in range(4):
            step = (tgt - p) * rng.uniform(1.0, 1.5)
            v_new = step / 0.01
            res = cm.resolve(p, p + step, v_new)
            assert cm.phi(res.p) >= -1e-9, (name, p, res.p)
            assert np.all(res.p >= lo) and np.all(res.p <= hi)
            if sc.sdf((p + step)[None])[0] < 0:
                assert res.contact
                n_contact += 1
                # a plastic contact only removes velocity (the normal part): it never adds speed
                assert np.linalg.norm(res.v) <= np.linalg.norm(v_new) * (1 + 1e-12)
            p = res.p
    assert n_contact >= 60


def test_step_across_a_corner_is_stopped():
    sc = BUILTIN_SCENES["square"]  # corner at (0.35, 0.35)
    cm = ContactModel(sc, walls=True, restitution=0.0)
    p0, p1 = np.array([0.345, 0.36]), np.array([0.36, 0.345])
    assert cm.phi(p0) > 0 and cm.phi(p1) > 0 and cm.phi(0.5 * (p0 + p1)) < 0
    res = cm.resolve(p0, p1, (p1 - p0) / 0.01)
    assert res.contact


def test_step_in_free_space_is_unchanged():
    sc = BUILTIN_SCENES["circle"]
    cm = ContactModel(sc, walls=True, restitution=0.0)
    res = cm.resolve(np.array([0.1, 0.1]), np.array([0.12, 0.11]), np.array([2.0, 1.0]))
    assert not res.contact and not res.wall
    np.testing.assert_array_equal(res.p, [0.12, 0.11])
    np.testing.assert_array_equal(res.v, [2.0, 1.0])


def test_contact_stops_at_surface_and_slides():
    sc = BUILTIN_SCENES["square"]  # 0.3 x 0.3 box centred at (0.5, 0.5): faces at 0.35 and 0.65
    cm = ContactModel(sc, walls=True, restitution=0.0)
    res = cm.resolve(np.array([0.3, 0.5]), np.array([0.4, 0.55]), np.array([10.0, 5.0]))
    assert res.contact
    # frictionless: the tangential part of the step survives, the normal part stops at x = 0.35
    np.testing.assert_allclose(res.p, [0.35, 0.55], atol=1e-9)
    np.testing.assert_allclose(res.v, [0.0, 5.0], atol=1e-6)
    elastic = ContactModel(sc, walls=True, restitution=1.0).resolve(
        np.array([0.3, 0.5]), np.array([0.4, 0.5]), np.array([10.0, 0.0])
    )
    np.testing.assert_allclose(elastic.v, [-10.0, 0.0], atol=1e-5)
    with pytest.raises(ConfigError):
        ContactModel(sc, walls=True, restitution=1.5)


@pytest.mark.parametrize(("name", "restitution"), [("circle", 0.8), ("circle", 0.0), ("torus", 0.8)])
def test_a_probe_pushed_against_a_surface_slides_along_it(name, restitution):
    """A probe resting on a convex surface, moving along it and pushed into it, slides: it
    never enters the object and never stays at its first impact point (a bouncing contact
    once ended every such step at its start, and the probe froze there)."""
    sc = BUILTIN_SCENES[name]
    cm = ContactModel(sc, walls=True, restitution=restitution)
    obj = sc.objects[0]
    centre = np.asarray(obj.center, dtype=float)
    outward = np.zeros(sc.dim)
    outward[1] = 1.0
    radius = obj.radius if name == "circle" else obj.major_radius + obj.minor_radius
    p = centre + radius * outward
    tangent = np.zeros(sc.dim)
    tangent[0] = 1.0
    v, dt = 0.5 * tangent, 0.01
    u = -5.0 * outward  # the controller keeps pushing into the surface
    start, contacts = p.copy(), 0
    for _ in range(20):
        res = cm.resolve(p, p + v * dt + 0.5 * u * dt**2, v + u * dt, phi_old=cm.phi(p))
        assert cm.phi(res.p) >= -1e-9
        contacts += res.contact
        p, v = res.p, res.v
    assert contacts >= 3
    # at least half the free motion along the surface survives: 20 steps at 0.5 -> 0.1
    assert float(np.linalg.norm(p - start)) > 0.05


def test_a_probe_resting_on_the_torus_keeps_sliding_under_a_bouncing_contact():
    """The state where a torus run once froze for 13 s: on the outer surface, moving along it
    at 0.7, pushed into it. Every step's crossing lay at its start, and a bouncing contact
    (restitution 0.8) ended each step at its impact point: the probe moved 1e-13 in 20 steps."""
    from ergoprobe.dynamics import DoubleIntegrator

    cm = ContactModel(BUILTIN_SCENES["torus"], walls=True, restitution=0.8)
    x = np.array([0.44508880274439394, 0.8407048752731119, 0.5309144457662324,
                  0.6809401929919019, 0.18003343936780647, -0.1286066076974493])  # fmt: skip
    us = [np.array([-0.09213653458547452, -5.741824158995396, -1.7386679344174347]),
          np.array([1.8904731743358714, -5.363318624358383, -1.9133542564634882])]  # fmt: skip
    di, p0 = DoubleIntegrator(3), x[:3].copy()
    for k in range(20):
        x_new = di.step(x, us[k % 2], 0.01)
        res = cm.resolve(x[:3], x_new[:3], x_new[3:], phi_old=cm.phi(x[:3]))
        assert cm.phi(res.p) >= -1e-9
        x = np.concatenate([res.p, res.v])
    assert float(np.linalg.norm(x[:3] - p0)) > 0.05


@pytest.mark.parametrize("name", ["circle", "sine", "torus"])
def test_wall_clamp_keeps_positions_in_bounds(name):
    sc = BUILTIN_SCENES[name]
    cm = ContactModel(sc, walls=True, restitution=0.0)
    rng = np.random.default_rng(7)
    lo, hi = sc.bounds[:, 0], sc.bounds[:, 1]
    n_wall = 0
    for _ in range(300):
        p0 = lo + rng.random(sc.dim) * (hi - lo)
        if cm.phi(p0) <= 0:
            continue
        step = rng.normal(size=sc.dim) * 0.3
        v = step / 0.01
        res = cm.resolve(p0, p0 + step, v)
        assert np.all(res.p >= lo) and np.all(res.p <= hi)
        assert cm.phi(res.p) >= -1e-9
        out_lo, out_hi = (p0 + step) < lo, (p0 + step) > hi
        if np.any(out_lo | out_hi):
            assert res.wall
            n_wall += 1
            if not res.contact:
                # velocity into the wall is removed, the rest is kept
                assert np.all(res.v[out_lo] >= 0) and np.all(res.v[out_hi] <= 0)
                keep = ~(out_lo | out_hi)
                np.testing.assert_array_equal(res.v[keep], v[keep])
    assert n_wall > 50
    # without walls the clamp is off
    free = ContactModel(sc, walls=False, restitution=0.0)
    p0 = sc.start.copy()
    res = free.resolve(p0, p0 - 1.0, -np.ones(sc.dim))
    assert not res.wall and np.all(res.p < lo)


# -- sensor --------------------------------------------------------------------------------------------------
def binom_ok(k, n, p, z=4.5):
    return abs(k - n * p) <= z * np.sqrt(n * p * (1 - p)) + 1


def test_sensor_noise_free():
    s = ContactSensor()
    rng = np.random.default_rng(0)
    assert s.measure(-0.1, rng) == 1
    assert s.measure(0.0, rng) == 1
    assert s.measure(5e-7, rng) == 1  # within the contact tolerance
    assert s.measure(1e-3, rng) == 0


def test_sensor_flip_and_drop_rates():
    s = ContactSensor(p_false_positive=0.1, p_false_negative=0.2, p_drop=0.3)
    rng = np.random.default_rng(123)
    n = 20000
    free = [s.measure(0.05, rng) for _ in range(n)]
    touch = [s.measure(-0.05, rng) for _ in range(n)]
    for reads, flip_to, p_flip in ((free, 1, 0.1), (touch, 0, 0.2)):
        dropped = sum(r is None for r in reads)
        assert binom_ok(dropped, n, 0.3)
        kept = [r for r in reads if r is not None]
        assert set(kept) <= {0, 1}
        assert binom_ok(sum(r == flip_to for r in kept), len(kept), p_flip)


def test_sensor_symmetric_noise_rate():
    s = ContactSensor.with_noise(0.05)
    assert s.p_false_positive == s.p_false_negative == 0.05
    rng = np.random.default_rng(9)
    n = 20000
    flips = sum(s.measure(0.2, rng) for _ in range(n))
    assert binom_ok(flips, n, 0.05)
    assert not binom_ok(flips, n, 0.07)


def test_sensor_seeded_is_deterministic():
    s = ContactSensor(p_false_positive=0.2, p_false_negative=0.2, p_drop=0.1)
    phis = np.random.default_rng(5).normal(size=500) * 0.1
    r1, r2 = np.random.default_rng(42), np.random.default_rng(42)
    a = [s.measure(p, r1) for p in phis]
    b = [s.measure(p, r2) for p in phis]
    assert a == b
    r5 = np.random.default_rng(43)
    c = [s.measure(p, r5) for p in phis]
    assert a != c
    # two draws per tick whatever the outcome: the generator stays in step across settings
    r3, r4 = np.random.default_rng(1), np.random.default_rng(1)
    ContactSensor().measure(0.1, r3)
    ContactSensor(p_drop=0.5).measure(0.1, r4)
    assert r3.random() == r4.random()


@pytest.mark.parametrize("kwargs", [{"p_false_positive": 0.5}, {"p_false_negative": -0.1}, {"p_drop": 1.0}])
def test_sensor_validation(kwargs):
    with pytest.raises(ConfigError):
        ContactSensor(**kwargs)
