"""The viewer's controls: one class per kind of parameter a user would move,
each knowing which traverse keys it takes, how the page's value becomes the
traversed one, what the page draws and what Save writes into the scene
file (by traverse key, through the scene layer:
:meth:`mitsuba_phong.scene.SceneFile.set_property`). :data:`KINDS` is the
registry the session derives its controls from (the first kind that takes
a key wins); a new kind of control is a class here and its entry there
(and, for a new widget, its drawing in ``static/viewer.js``, which draws by
``kind``)."""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np

from ..models.parameters import Float

#: The scene file's tag for each traversed value type (the leaf of a key).
TAGS = {mi.Float: "float", mi.Color3f: "rgb", mi.Point3f: "point", mi.Vector3f: "vector"}
#: A slider's range for a float the scene's plugin declares nothing about.
UNDECLARED = Float(0.0, bounds=(0.0, float("inf")))


def numbers(value, what: str, count: int) -> list[float]:
    """The page's value as ``count`` floats (one: a number; three: a list);
    ValueError, one line, for anything else."""
    items = [value] if count == 1 else value
    if not (isinstance(items, list) and len(items) == count and
            all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in items)):
        raise ValueError(f"'{what}' must be {'a number' if count == 1 else 'a list of three numbers'}, "
                         f"got {str(value)[:80]}")
    try:
        return [float(x) for x in items]
    except OverflowError:  # an integer beyond float's range
        raise ValueError(f"'{what}' must be a number within float range, got {str(value)[:80]}") from None


class Control:
    """One control of the page: ``key`` (its traverse key), the page's
    ``kind`` of widget, and what the page needs to draw it (``layout``).
    Bounds are the validation gate's, not the control's."""

    kind = ""
    #: Values of this kind: how many numbers.
    count = 3

    def __init__(self, key: str, **layout):
        self.key, self.layout = key, layout

    @classmethod
    def match(cls, session, key: str, value, tag: str, leaf: str):
        """The control of this kind for ``key`` (``value`` traversed, held by
        a plugin of the scene file's ``tag``, as ``leaf``), or None where it is
        not of this kind."""
        raise NotImplementedError

    def convert(self, value, params):
        """The page's value as the traversed type."""
        return type(params[self.key])(numbers(value, self.key, self.count))

    def shown(self, value):
        """The traversed value as the page shows it."""
        shown = np.array(value).ravel().tolist()
        return shown[0] if self.count == 1 else shown

    def describe(self, params) -> dict:
        return {"key": self.key, "kind": self.kind, "value": self.shown(params[self.key]), **self.layout}

    def write(self, tree, key: str, value) -> None:
        """The traversed ``value`` into the scene file ``tree`` (Save, a switch)."""
        tree.set_property(key, TAGS[type(value)], np.array(value).ravel().tolist())


class Camera(Control):
    """The first sensor's transform, as its origin: the page orbits it about
    the target (the session's ``orbit``: target and up, kept while it moves)."""

    kind = "camera"

    @classmethod
    def match(cls, session, key, value, tag, leaf):
        if tag == "sensor" and key == f"{session.tree.sensor_id()}.to_world":
            return cls(key, **session.orbit)
        return None

    def convert(self, value, params):
        origin = numbers(value, self.key, 3)
        return mi.AffineTransform4f(mi.ScalarTransform4f().look_at(
            origin=origin, target=self.layout["target"], up=self.layout["up"]))

    def shown(self, value):
        return np.array(value.matrix)[:3, 3, 0].tolist()

    def write(self, tree, key, value):
        tree.set_property(key, "transform", np.array(value.matrix)[..., 0].ravel().tolist())


class FieldOfView(Control):
    """A sensor's horizontal field of view (traversed as ``x_fov``)."""

    kind, count = "float", 1

    @classmethod
    def match(cls, session, key, value, tag, leaf):
        if tag == "sensor" and leaf == "x_fov":
            return cls(key, minimum=1.0, maximum=179.0, log=False)
        return None

    def convert(self, value, params):
        return numbers(value, self.key, 1)[0]

    def write(self, tree, key, value):  # written as fov along x
        tree.set_property(key, "string", "x", name="fov_axis")
        tree.set_property(key, "float", np.array(value).ravel()[0], name="fov")


class Colour(Control):
    """A colour of a BSDF, a texture or an emitter: a picker (a light brighter
    than 1 keeps its scale)."""

    kind = "colour"

    @classmethod
    def match(cls, session, key, value, tag, leaf):
        if isinstance(value, mi.Color3f) and tag in ("bsdf", "texture", "emitter"):
            return cls(key, scale=max(1.0, float(dr.max(value)[0])))
        return None


class Position(Control):
    """A point light's position: three numbers, and dragging on the frame."""

    kind = "position"

    @classmethod
    def match(cls, session, key, value, tag, leaf):
        if isinstance(value, mi.Point3f) and tag == "emitter" and leaf == "position":
            return cls(key)
        return None


class Number(Control):
    """A number of a BSDF or texture: a slider over the range its model
    declares (shininess on a log scale), and a number field that takes any
    value the gate allows."""

    kind, count = "float", 1

    @classmethod
    def match(cls, session, key, value, tag, leaf):
        if isinstance(value, mi.Float) and dr.width(value) == 1 and tag in ("bsdf", "texture"):
            declared = session.declared_parameter(key, leaf) or UNDECLARED
            return cls(key, **declared.slider(float(value[0])))
        return None

    def convert(self, value, params):
        return numbers(value, self.key, 1)[0]


#: The kinds of control, in the order they are tried.
KINDS = (Camera, FieldOfView, Colour, Position, Number)
