"""The simulated world: objects as signed distance functions, scenes, the binary contact
sensor and the non-penetration contact model."""

from ergoprobe.world.contact import ContactModel
from ergoprobe.world.scene import BUILTIN_SCENES, Scene, load_scene
from ergoprobe.world.sensor import ContactSensor
from ergoprobe.world.shapes import Box, Circle, Ellipse, Polygon, Shape, Sphere, Torus

__all__ = [
    "BUILTIN_SCENES",
    "Box",
    "Circle",
    "ContactModel",
    "ContactSensor",
    "Ellipse",
    "Polygon",
    "Scene",
    "Shape",
    "Sphere",
    "Torus",
    "load_scene",
]
