"""Scenes: a box workspace, a probe start and the objects in it; built-ins and scene files.

A scene's boundary function is the union of its objects, ``phi(x) = min_j phi_j(x)``.
Scene files are YAML or JSON with the keys ``name, dim, bounds, start, objects``; every key
is checked and an error names the file, the key and what is allowed.
Depends on :mod:`ergoprobe.world.shapes`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ergoprobe._types import Array, Points, Vector
from ergoprobe.budget import MAX_OBJECTS
from ergoprobe.errors import ConfigError
from ergoprobe.grid import as_bounds
from ergoprobe.validate import Document, check_numbers, key_name, read_document, short
from ergoprobe.world.shapes import Box, Circle, Polygon, Shape, Torus, shape_from_spec

SCENE_KEYS = ("name", "dim", "bounds", "start", "objects")


@dataclass(frozen=True, eq=False)
class Scene:
    """A workspace box with objects.

    Parameters
    ----------
    bounds
        ``(n, 2)`` workspace box.
    objects
        The objects; at least one.
    start
        ``(n,)`` probe start position (velocity starts at zero).
    name
        Display name.
    description
        One line for ``ergoprobe scenes``.
    """

    bounds: Array
    objects: tuple[Shape, ...]
    start: Vector
    name: str = "scene"
    description: str = ""
    source: str = field(default="scene", repr=False)

    def __post_init__(self) -> None:
        b = as_bounds(self.bounds)
        object.__setattr__(self, "bounds", b)
        object.__setattr__(self, "objects", tuple(self.objects))
        object.__setattr__(self, "start", np.asarray(self.start, dtype=float))
        self.validate()

    @property
    def dim(self) -> int:
        """Workspace dimension."""
        return self.bounds.shape[0]

    def validate(self) -> None:
        """Check objects and start against the workspace; raise :class:`ConfigError`."""
        src = self.source
        if not self.objects:
            raise ConfigError("a scene needs at least one object", source=src, key="objects")
        tol = 1e-9
        for j, obj in enumerate(self.objects):
            if obj.dim != self.dim:
                raise ConfigError(f"object is {obj.dim}D in a {self.dim}D scene", source=src, key=f"objects[{j}]")
            bb = obj.bbox()
            if np.any(bb[:, 0] < self.bounds[:, 0] - tol) or np.any(bb[:, 1] > self.bounds[:, 1] + tol):
                raise ConfigError(
                    f"object extends outside the bounds {self.bounds.tolist()} (its box is {np.round(bb, 4).tolist()})",
                    source=src,
                    key=f"objects[{j}]",
                )
        s = self.start
        if s.shape != (self.dim,) or not np.all(np.isfinite(s)):
            raise ConfigError(f"must be {self.dim} finite numbers, got {s.tolist()}", source=src, key="start")
        if np.any(s < self.bounds[:, 0]) or np.any(s > self.bounds[:, 1]):
            raise ConfigError(
                f"start {s.tolist()} is outside the bounds {self.bounds.tolist()}", source=src, key="start"
            )
        d = self.sdf(s[None])[0]
        if d <= 0:
            j = int(self.object_index(s[None])[0])
            raise ConfigError(
                f"start {s.tolist()} is inside object {j} ({self.objects[j].type_name})", source=src, key="start"
            )

    def sdf(self, x: Points) -> Array:
        """Union boundary function ``phi(x) = min_j phi_j(x)``, ``(m,)`` for ``(m, n)``."""
        x = np.atleast_2d(x)
        if len(self.objects) == 1:
            return self.objects[0].sdf(x)
        return np.min(np.stack([o.sdf(x) for o in self.objects]), axis=0)

    def sdf_each(self, x: Points) -> Array:
        """``(n_objects, m)`` per-object boundary functions."""
        x = np.atleast_2d(x)
        return np.stack([o.sdf(x) for o in self.objects])

    def object_index(self, x: Points) -> np.ndarray:
        """``(m,)`` index of the nearest object."""
        return np.argmin(self.sdf_each(x), axis=0)

    def with_start(self, start: Vector) -> Scene:
        """The same scene with another probe start."""
        return Scene(self.bounds, self.objects, np.asarray(start, float), self.name, self.description, self.source)

    def to_dict(self) -> dict[str, Any]:
        """The scene-file mapping that rebuilds this scene."""
        return {
            "name": self.name,
            "dim": self.dim,
            "bounds": self.bounds.tolist(),
            "start": self.start.tolist(),
            "objects": [o.spec() for o in self.objects],
        }


# -- built-in scenes of the paper ---------------------------------------------------------------
def _unit(n: int) -> Array:
    return np.array([[0.0, 1.0]] * n)


def _regular(center: tuple[float, float], radius: float, k: int, phase: float) -> Array:
    a = phase + np.arange(k) * 2 * np.pi / k
    return np.stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)], 1)


def _clover(center: tuple[float, float], r0: float, m: int = 240) -> Array:
    # four-leaf polar curve r = r0 (0.72 + 0.28 cos 4 theta)
    a = np.arange(m) * 2 * np.pi / m
    r = r0 * (0.72 + 0.28 * np.cos(4 * a))
    return np.stack([center[0] + r * np.cos(a), center[1] + r * np.sin(a)], 1)


def _sine(m: int = 200) -> Array:
    # region under y = 0.3 + 0.1 sin(3 pi x) across the workspace
    x = np.linspace(1.0, 0.0, m)
    top = np.stack([x, 0.3 + 0.1 * np.sin(3 * np.pi * x)], 1)
    return np.vstack([[[0.0, 0.0], [1.0, 0.0]], top])


def _builtins() -> dict[str, Scene]:
    B2 = _unit(2)
    s = {}
    s["square"] = Scene(
        B2,
        (Box(np.array([0.5, 0.5]), np.array([0.3, 0.3])),),
        np.array([0.1, 0.1]),
        "square",
        "Fig. 1: a 0.3 x 0.3 square at the centre",
    )
    s["circle"] = Scene(
        B2, (Circle(np.array([0.5, 0.5]), 0.15),), np.array([0.1, 0.1]), "circle", "Baxter table: a disc of radius 0.15"
    )
    s["triangle"] = Scene(
        B2,
        (Polygon(_regular((0.5, 0.47), 0.2, 3, np.pi / 2)),),
        np.array([0.1, 0.1]),
        "triangle",
        "Baxter table: an equilateral triangle, circumradius 0.2",
    )
    s["diamond"] = Scene(
        B2,
        (Polygon(np.array([[0.5, 0.27], [0.66, 0.5], [0.5, 0.73], [0.34, 0.5]])),),
        np.array([0.1, 0.1]),
        "diamond",
        "Fig. diffShapes: a rhombus, diagonals 0.32 x 0.46",
    )
    s["clover"] = Scene(
        B2,
        (Polygon(_clover((0.5, 0.5), 0.2)),),
        np.array([0.1, 0.1]),
        "clover",
        "Fig. diffShapes: a four-leaf clover, outer radius 0.2",
    )
    s["sine"] = Scene(
        B2,
        (Polygon(_sine()),),
        np.array([0.5, 0.9]),
        "sine",
        "Fig. sine: the surface y = 0.3 + 0.1 sin(3 pi x) across the workspace",
    )
    s["multi"] = Scene(
        B2,
        (
            Circle(np.array([0.25, 0.72]), 0.1),
            Box(np.array([0.72, 0.7]), np.array([0.16, 0.16]), 20.0),
            Polygon(_regular((0.62, 0.25), 0.12, 3, np.pi / 2)),
        ),
        np.array([0.1, 0.1]),
        "multi",
        "Fig. mult_obj: a disc, a rotated square and a triangle",
    )
    s["torus"] = Scene(
        _unit(3),
        (Torus(np.array([0.5, 0.5, 0.5]), 0.25, 0.1),),
        np.array([0.1, 0.1, 0.1]),
        "torus",
        "Fig. torus: ring radius 0.25, tube radius 0.1 (3D)",
    )
    for name, sc in s.items():
        object.__setattr__(sc, "source", f"built-in scene '{name}'")
    return s


BUILTIN_SCENES: dict[str, Scene] = _builtins()


# -- scene files ---------------------------------------------------------------------------------
SCENE_SUFFIXES = (".yaml", ".yml", ".json")


def _read_mapping(path: Path) -> Document:
    doc = read_document(path, SCENE_SUFFIXES)
    if not isinstance(doc.data, Mapping):
        raise ConfigError(f"the file must hold a mapping with keys {', '.join(SCENE_KEYS)}", source=str(path))
    return doc


def scene_from_document(doc: Document) -> Scene:
    """A :class:`Scene` from a parsed scene file (errors located at their line)."""
    try:
        return scene_from_dict(doc.data, source=doc.source)
    except ConfigError as exc:
        raise doc.located(exc) from None


def _bounds(value: object, source: str) -> Array:
    """``bounds``: 2 or 3 rows ``[low, high]`` of finite numbers, low below high."""
    if not isinstance(value, list | tuple) or not 2 <= len(value) <= 3:
        raise ConfigError(f"must be 2 or 3 [low, high] pairs, got {short(value)}", source=source, key="bounds")
    rows = []
    for i, row in enumerate(value):
        try:
            rows.append(check_numbers(row, 2, f"bounds[{i}]"))
        except ConfigError as exc:
            raise ConfigError(f"must be [low, high], {exc.message}", source=source, key=exc.key) from None
    b = np.array(rows)
    if np.any(b[:, 1] <= b[:, 0]):
        raise ConfigError(f"needs low < high on every axis, got {short(b.tolist())}", source=source, key="bounds")
    return b


def default_start(bounds: Array, objects: list[Shape] | tuple[Shape, ...]) -> Vector:
    """The start of a scene file without one: 10 % in from the lower corner, or, when that
    point is on or in an object, the first free point of a lattice of candidates from there
    (clear of every object by 1 % of the workspace).

    Parameters
    ----------
    bounds
        ``(n, 2)`` workspace.
    objects
        The scene's shapes.

    Returns
    -------
    numpy.ndarray
        ``(n,)`` start.
    """
    L = bounds[:, 1] - bounds[:, 0]
    n = bounds.shape[0]
    fracs = np.array([0.1, 0.05, 0.2, 0.3, 0.5, 0.7, 0.8, 0.9, 0.95])
    mesh = np.stack(np.meshgrid(*[fracs] * n, indexing="ij"), -1).reshape(-1, n)
    cand = bounds[:, 0] + mesh * L
    d = np.min(np.stack([o.sdf(cand) for o in objects]), axis=0)
    free = np.flatnonzero(d > 0.01 * float(L.min()))
    return cand[free[0]] if len(free) else cand[0]  # none free: the scene's check says why


def scene_from_dict(data: Mapping[str, Any], source: str = "scene") -> Scene:
    """Build a :class:`Scene` from a scene-file mapping, checking every key."""
    for key in data:
        if key not in SCENE_KEYS:
            raise ConfigError(f"unknown key; allowed: {', '.join(SCENE_KEYS)}", source=source, key=key_name(key))
    for key in ("bounds", "objects"):
        if key not in data:
            raise ConfigError("missing required key", source=source, key=key)
    bounds = _bounds(data["bounds"], source)
    dim = data.get("dim", None)
    if dim is None:
        dim = bounds.shape[0]
    if isinstance(dim, bool) or not isinstance(dim, int) or dim not in (2, 3):
        raise ConfigError(f"must be 2 or 3, got {short(dim)}", source=source, key="dim")
    if bounds.shape[0] != dim:
        raise ConfigError(f"has {bounds.shape[0]} rows but dim is {dim}", source=source, key="bounds")
    objs = data["objects"]
    if not isinstance(objs, list) or not objs:
        raise ConfigError(f"must be a non-empty list of objects, got {short(objs)}", source=source, key="objects")
    if len(objs) > MAX_OBJECTS:
        raise ConfigError(f"{len(objs)} objects; at most {MAX_OBJECTS}", source=source, key="objects")
    shapes = []
    for j, spec in enumerate(objs):
        try:
            shapes.append(shape_from_spec(spec, dim, where=source))
        except ConfigError as exc:
            key = f"objects[{j}]" + (f".{exc.key}" if exc.key else "")
            raise ConfigError(exc.message, source=source, key=key) from None
    if "start" in data:
        try:
            start = check_numbers(data["start"], dim, "start")
        except ConfigError as exc:
            raise ConfigError(exc.message, source=source, key="start") from None
    else:
        start = default_start(bounds, shapes)
    name = data.get("name", None)
    if name is not None and (not isinstance(name, str) or len(name) > 100):
        raise ConfigError(f"must be a string of up to 100 characters, got {short(name)}", source=source, key="name")
    return Scene(bounds, tuple(shapes), start, name or Path(source).stem, source=source)


def load_scene(name_or_path: str | Path) -> Scene:
    """A built-in scene by name, or a scene file (``.yaml``, ``.yml``, ``.json``).

    Raises
    ------
    ConfigError
        Unknown name, unreadable file, or any invalid key or value.
    """
    key = str(name_or_path)
    if key in BUILTIN_SCENES:
        return BUILTIN_SCENES[key]
    path = Path(key)
    if path.suffix.lower() in (".yaml", ".yml", ".json") or path.exists():
        if not path.exists():
            raise ConfigError("no such file", source=key)
        return scene_from_document(_read_mapping(path))
    raise ConfigError(
        f"unknown scene {key!r}; built-ins: {', '.join(BUILTIN_SCENES)}, or a path to a .yaml/.yml/.json file"
    )


#: Stream of the start-position generator, apart from the run's own ``default_rng(seed)``.
START_STREAM = 0x5354


def random_start(scene: Scene, seed: int, margin: float = 0.03, max_tries: int = 10_000) -> Scene:
    """The scene with a start drawn uniformly from the free workspace, from ``seed``.

    Without sensor noise the seed changes only the (unused) sensor randomness, so a seed
    sweep of the default scene would repeat one run; drawing the start from the seed makes
    the seeds independent trials. The start is at least ``margin`` from every object and
    wall; its generator is a separate stream from the run's own. ``reproduce``'s sweeps and
    ``compare``'s trials both draw their starts here.

    Parameters
    ----------
    scene
        The world.
    seed
        Sweep seed, ``>= 0``.
    margin
        Clearance from objects and walls, workspace units.

    Returns
    -------
    Scene
        ``scene.with_start(start)``.
    """
    rng = np.random.default_rng([START_STREAM, int(seed)])
    lo, hi = scene.bounds[:, 0] + margin, scene.bounds[:, 1] - margin
    for _ in range(max_tries):
        p = rng.uniform(lo, hi)
        if scene.sdf(p[None])[0] > margin:
            return scene.with_start(p)
    raise ConfigError(f"no free start found with margin {margin} in {max_tries} draws", source=scene.source)
