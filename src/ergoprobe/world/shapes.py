"""Objects as signed distance functions ``phi(x)`` (negative inside), the paper's boundary
function of eq. 1.

Each shape evaluates ``phi`` on a batch of points and knows its bounding box. Shapes are
built from scene-file entries by :func:`shape_from_spec`, which checks every key.
Depends on numpy.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ergoprobe._types import Array, Points
from ergoprobe.errors import ConfigError
from ergoprobe.validate import check_numbers, check_value, key_name, short


class Shape(ABC):
    """Base class: a solid object given by its signed distance function."""

    dim: int = 2
    type_name: str = "shape"

    @abstractmethod
    def sdf(self, x: Points) -> Array:
        """Signed distance ``phi(x)``, ``(m,)`` for ``(m, n)`` points (negative inside)."""

    @abstractmethod
    def bbox(self) -> Array:
        """``(n, 2)`` axis-aligned bounding box."""

    @abstractmethod
    def spec(self) -> dict[str, Any]:
        """The scene-file entry that rebuilds this shape."""


def _rot2(angle_deg: float) -> Array:
    a = np.deg2rad(angle_deg)
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


@dataclass(frozen=True, eq=False)
class Circle(Shape):
    """Disc (2D) of ``radius`` about ``center``."""

    center: Array
    radius: float
    type_name = "circle"

    def __post_init__(self) -> None:
        object.__setattr__(self, "dim", len(self.center))

    def sdf(self, x: Points) -> Array:
        return np.linalg.norm(np.atleast_2d(x) - self.center, axis=1) - self.radius

    def bbox(self) -> Array:
        return np.stack([self.center - self.radius, self.center + self.radius], 1)

    def spec(self) -> dict[str, Any]:
        return {"type": self.type_name, "center": self.center.tolist(), "radius": self.radius}


class Sphere(Circle):
    """Ball (3D) of ``radius`` about ``center``."""

    type_name = "sphere"


@dataclass(frozen=True, eq=False)
class Box(Shape):
    """Box with full side lengths ``size`` about ``center``; in 2D rotated by ``angle`` degrees."""

    center: Array
    size: Array
    angle: float = 0.0

    type_name = "box"

    def __post_init__(self) -> None:
        object.__setattr__(self, "dim", len(self.center))

    def _local(self, x: Points) -> Points:
        d = np.atleast_2d(x) - self.center
        if self.dim == 2 and self.angle:
            d = d @ _rot2(self.angle)  # rotate into the box frame: R^T d for each row
        return d

    def sdf(self, x: Points) -> Array:
        q = np.abs(self._local(x)) - 0.5 * self.size
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        return outside + inside

    def corners(self) -> Points:
        """``(2^n, n)`` corner points in world coordinates."""
        signs = np.stack(np.meshgrid(*[[-0.5, 0.5]] * self.dim, indexing="ij"), -1).reshape(-1, self.dim)
        local = signs * self.size
        if self.dim == 2 and self.angle:
            local = local @ _rot2(self.angle).T
        return local + self.center

    def bbox(self) -> Array:
        c = self.corners()
        return np.stack([c.min(0), c.max(0)], 1)

    def spec(self) -> dict[str, Any]:
        out = {"type": "box", "center": self.center.tolist(), "size": self.size.tolist()}
        if self.angle:
            out["angle"] = self.angle
        return out


@dataclass(frozen=True, eq=False)
class Ellipse(Shape):
    """Ellipse with semi-axes ``axes`` rotated by ``angle`` degrees.

    The distance is the first-order approximation ``k1 (k1 - 1) / k2`` with ``k1 = |q/a|``,
    ``k2 = |q/a^2|``: exact zero set and sign, distance accurate near the boundary.
    """

    center: Array
    axes: Array
    angle: float = 0.0
    type_name = "ellipse"
    dim = 2

    def sdf(self, x: Points) -> Array:
        q = (np.atleast_2d(x) - self.center) @ _rot2(self.angle)
        k1 = np.linalg.norm(q / self.axes, axis=1)
        k2 = np.linalg.norm(q / self.axes**2, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            d = k1 * (k1 - 1.0) / k2
        return np.where(k2 > 0, d, -self.axes.min())

    def bbox(self) -> Array:
        R = _rot2(self.angle)
        half = np.sqrt((R**2) @ (self.axes**2))
        return np.stack([self.center - half, self.center + half], 1)

    def spec(self) -> dict[str, Any]:
        out = {"type": "ellipse", "center": self.center.tolist(), "axes": self.axes.tolist()}
        if self.angle:
            out["angle"] = self.angle
        return out


@dataclass(frozen=True, eq=False)
class Polygon(Shape):
    """Any simple polygon given by its ``(V, 2)`` vertices (either orientation).

    Exact signed distance: the distance to the nearest edge, negative inside by the
    even-odd crossing rule.
    """

    vertices: Array
    type_name = "polygon"
    dim = 2

    def __post_init__(self) -> None:
        v = self.vertices
        object.__setattr__(self, "_a", v)
        object.__setattr__(self, "_e", np.roll(v, -1, axis=0) - v)

    def sdf(self, x: Points) -> Array:
        x = np.atleast_2d(x)
        a, e = self._a, self._e  # type: ignore[attr-defined]
        w = x[:, None, :] - a[None, :, :]  # (m, V, 2)
        ee = np.einsum("vi,vi->v", e, e)
        t = np.clip(np.einsum("mvi,vi->mv", w, e) / ee, 0.0, 1.0)
        d = w - t[..., None] * e
        dist = np.sqrt(np.einsum("mvi,mvi->mv", d, d).min(axis=1))
        # even-odd rule: count edges crossed by the ray to +x
        y = x[:, 1:2]
        y0, y1 = a[None, :, 1], a[None, :, 1] + e[None, :, 1]
        cond = (y0 > y) != (y1 > y)
        with np.errstate(invalid="ignore", divide="ignore"):
            xint = a[None, :, 0] + (y - y0) / (y1 - y0) * e[None, :, 0]
        inside = (np.sum(cond & (x[:, 0:1] < xint), axis=1) % 2) == 1
        return np.where(inside, -dist, dist)

    def area(self) -> float:
        """Exact area by the shoelace formula."""
        v = self.vertices
        return 0.5 * abs(float(np.dot(v[:, 0], np.roll(v[:, 1], -1)) - np.dot(v[:, 1], np.roll(v[:, 0], -1))))

    def bbox(self) -> Array:
        return np.stack([self.vertices.min(0), self.vertices.max(0)], 1)

    def spec(self) -> dict[str, Any]:
        return {"type": "polygon", "vertices": self.vertices.tolist()}


@dataclass(frozen=True, eq=False)
class Torus(Shape):
    """Torus about the z axis: ring radius ``major_radius``, tube radius ``minor_radius``."""

    center: Array
    major_radius: float
    minor_radius: float
    type_name = "torus"
    dim = 3

    def sdf(self, x: Points) -> Array:
        d = np.atleast_2d(x) - self.center
        ring = np.hypot(d[:, 0], d[:, 1]) - self.major_radius
        return np.hypot(ring, d[:, 2]) - self.minor_radius

    def bbox(self) -> Array:
        R = self.major_radius + self.minor_radius
        half = np.array([R, R, self.minor_radius])
        return np.stack([self.center - half, self.center + half], 1)

    def spec(self) -> dict[str, Any]:
        return {
            "type": "torus",
            "center": self.center.tolist(),
            "major_radius": self.major_radius,
            "minor_radius": self.minor_radius,
        }


# -- construction from scene-file entries -----------------------------------------------------
def _vec(spec: Mapping[str, Any], key: str, n: int, where: str, positive: bool = False) -> Array:
    val = spec[key]
    try:
        arr = check_numbers(val, n, key)
    except ConfigError as exc:
        raise ConfigError(exc.message, source=where, key=key) from None
    if positive and np.any(arr <= 0):
        raise ConfigError(f"must be positive, got {short(val)}", source=where, key=key)
    return arr


def _num(spec: Mapping[str, Any], key: str, where: str, positive: bool = False) -> float:
    val = spec[key]
    try:
        check_value(val, "float", key)
    except ConfigError as exc:
        raise ConfigError(exc.message, source=where, key=key) from None
    if positive and val <= 0:
        raise ConfigError(f"must be positive, got {short(val)}", source=where, key=key)
    return float(val)


#: Most vertices of one polygon.
MAX_VERTICES = 5000


def _polygon(spec: Mapping[str, Any], n: int, where: str) -> Shape:
    raw = spec["vertices"]
    if not isinstance(raw, list | tuple) or not 3 <= len(raw) <= MAX_VERTICES:
        msg = f"must be a list of 3 to {MAX_VERTICES} [x, y] pairs, got {short(raw)}"
        raise ConfigError(msg, source=where, key="vertices")
    try:
        v = np.array([check_numbers(p, 2, f"vertices[{i}]") for i, p in enumerate(raw)])
    except ConfigError as exc:
        raise ConfigError(f"must be an [x, y] pair, {exc.message}", source=where, key=exc.key) from None
    try:
        v = normalise_polygon(v)
    except ValueError as exc:
        raise ConfigError(str(exc), source=where, key="vertices") from None
    return Polygon(v)


def normalise_polygon(v: Array) -> Array:
    """The simple polygon of the vertices ``v`` ``(V, 2)``: a closed ring (the first vertex
    repeated at the end) and repeated consecutive vertices are accepted and dropped.

    Raises
    ------
    ValueError
        With the reason: fewer than 3 distinct vertices, a vertex visited twice (the
        boundary touches itself), no enclosed area, or crossing edges.
    """
    scale = float(np.max(np.abs(v))) + 1.0
    tol = 1e-12 * scale
    keep = np.linalg.norm(v - np.roll(v, -1, axis=0), axis=1) > tol  # drops the ring's closing copy too
    v = v[keep] if keep.any() else v[:1]
    if len(v) < 3:
        raise ValueError(f"needs at least 3 distinct vertices, got {len(v)}")
    d = np.linalg.norm(v[:, None, :] - v[None, :, :], axis=2) if len(v) <= 2000 else None
    if d is not None:
        i, j = np.nonzero(np.triu(d <= tol, k=1))
        if len(i):
            raise ValueError(f"vertex {int(j[0])} repeats vertex {int(i[0])}: the boundary touches itself")
    if not _is_simple(v):
        raise ValueError("polygon edges cross each other; give a simple polygon")
    if Polygon(v).area() <= 1e-12 * scale**2:
        raise ValueError("the vertices enclose no area (degenerate polygon)")
    return v


def _is_simple(v: Array) -> bool:
    """True when no two non-adjacent edges of the closed polygon intersect."""
    V = len(v)
    a, b = v, np.roll(v, -1, axis=0)

    def orient(p: Array, q: Array, r: Array) -> Array:
        return np.sign(
            (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
        )

    i, j = np.triu_indices(V, k=2)
    keep = ~((i == 0) & (j == V - 1))
    i, j = i[keep], j[keep]
    o1 = orient(a[i], b[i], a[j])
    o2 = orient(a[i], b[i], b[j])
    o3 = orient(a[j], b[j], a[i])
    o4 = orient(a[j], b[j], b[i])
    return not bool(np.any((o1 * o2 < 0) & (o3 * o4 < 0)))


_Builder = Callable[[Mapping[str, Any], int, str], Shape]

#: type -> (dims allowed, required keys, optional keys, builder)
SHAPE_TYPES: dict[str, tuple[tuple[int, ...], tuple[str, ...], tuple[str, ...], _Builder]] = {
    "circle": (
        (2,),
        ("center", "radius"),
        (),
        lambda s, n, w: Circle(_vec(s, "center", n, w), _num(s, "radius", w, True)),
    ),
    "sphere": (
        (3,),
        ("center", "radius"),
        (),
        lambda s, n, w: Sphere(_vec(s, "center", n, w), _num(s, "radius", w, True)),
    ),
    "box": (
        (2, 3),
        ("center", "size"),
        ("angle",),
        lambda s, n, w: Box(
            _vec(s, "center", n, w),
            _vec(s, "size", n, w, True),
            _num(s, "angle", w) if "angle" in s else 0.0,
        ),
    ),
    "ellipse": (
        (2,),
        ("center", "axes"),
        ("angle",),
        lambda s, n, w: Ellipse(
            _vec(s, "center", n, w), _vec(s, "axes", n, w, True), _num(s, "angle", w) if "angle" in s else 0.0
        ),
    ),
    "polygon": ((2,), ("vertices",), (), _polygon),
    "torus": (
        (3,),
        ("center", "major_radius", "minor_radius"),
        (),
        lambda s, n, w: Torus(
            _vec(s, "center", n, w), _num(s, "major_radius", w, True), _num(s, "minor_radius", w, True)
        ),
    ),
}


def register_shape(
    name: str,
    dims: tuple[int, ...],
    required: tuple[str, ...],
    optional: tuple[str, ...],
    builder: _Builder,
) -> None:
    """Add a shape type to the scene-file vocabulary (used by optional extras such as meshes)."""
    SHAPE_TYPES[name] = (dims, required, optional, builder)


def shape_from_spec(spec: object, dim: int, where: str = "scene") -> Shape:
    """Build a shape from a scene-file entry, checking every key.

    Parameters
    ----------
    spec
        Mapping with ``type`` and that type's keys.
    dim
        The scene's dimension.
    where
        Where the entry came from, for error messages (e.g. ``"scene.yaml: objects[1]"``).
    """
    if not isinstance(spec, Mapping):
        raise ConfigError(f"each object must be a mapping with a 'type', got {short(spec)}", source=where)
    kind = spec.get("type")
    if not isinstance(kind, str) or kind not in SHAPE_TYPES:
        allowed = ", ".join(sorted(t for t, v in SHAPE_TYPES.items() if dim in v[0]))
        raise ConfigError(f"unknown object type {short(kind)}; allowed in {dim}D: {allowed}", source=where, key="type")
    dims, required, optional, builder = SHAPE_TYPES[kind]
    if dim not in dims:
        allowed = ", ".join(sorted(t for t, v in SHAPE_TYPES.items() if dim in v[0]))
        raise ConfigError(f"type {kind!r} is not available in {dim}D; allowed: {allowed}", source=where, key="type")
    allowed_keys = {"type", *required, *optional}
    for key in spec:
        if not isinstance(key, str) or key not in allowed_keys:
            allowed = ", ".join(sorted(allowed_keys))
            raise ConfigError(f"unknown key for a {kind}; allowed: {allowed}", source=where, key=key_name(key))
    for key in required:
        if key not in spec:
            raise ConfigError(f"missing key for a {kind} (required: {', '.join(required)})", source=where, key=key)
    return builder(spec, dim, where)
