"""The one validation gate: every value that reaches a kernel passes here,
whichever way it came — XML, a dict, ``-D``, a sweep, ``params.update()``.

- The plugins' constructors read their properties through :func:`number`,
  :func:`texture` and :func:`choice`, then run their
  :class:`Gate` (a texture's values are checked there, once).
- Their ``parameters_changed`` (which ``params.update()`` calls, and so does
  a sweep before its first frame) runs a :class:`Gate` over the exposed
  parameters: a bad value is refused and the last accepted one put back, so
  it never reaches an image.
- Mitsuba's own plugins that the lab reads (point lights, sensors) pass
  :func:`check_scene`: the ``course`` integrator calls it whenever it traces,
  the command line after loading a scene and the sweep for every value.

Every refusal is one line, ``plugin: 'key' must be …, got …``, naming the
plugin, the parameter, the value and what is allowed. A non-zero value
below 2^-126 in magnitude (a float32 subnormal, which drjit's kernels flush
to 0) is refused as such. The entry points' Python arguments and a scene's
counts pass :mod:`mitsuba_phong.arguments`.

The upper bounds keep the model's products inside float32 (3.4e38): a
reflectance (≤ 1e6) times a light (≤ 1e9) times the energy normalization of
the sharpest lobe ((s + 2)/2π ≤ 1.6e5 for s ≤ 1e6) times the inverse square
of the nearest distance a light still counts at (2^-20: ≤ 1.1e12) is
1.8e32; positions up to 1e15 keep squared distances finite.
"""

from __future__ import annotations

import contextlib
import math
import re
import threading

import drjit as dr
import mitsuba as mi
import numpy as np

from .arguments import check_sample_count  # noqa: F401 (the gate of sample counts, as validate's)

#: Largest reflectance channel (constant, checkerboard colour, bitmap texel).
MAX_REFLECTANCE = 1e6
#: Largest radiance or intensity channel (point lights, the hemisphere's sky and ground).
MAX_RADIANCE = 1e9
#: Largest Phong exponent.
MAX_SHININESS = 1e6
#: Largest coordinate of a light's position.
MAX_COORDINATE = 1e15
#: Largest value of a BSDF (× cos θo) per unit reflectance: the sharpest lobe
#: the bounds allow peaks at (s + 2)/2π ≤ 1.6e5, and with a reflectance, a
#: light and the inverse square at their largest a value of 1e6 still stays
#: inside float32 (1e6 · 1e9 · 1e6 · 1.1e12 = 1.1e33). What
#: :func:`mitsuba_phong.testing.check_stability` holds a model to.
MAX_EVAL = 1e6
#: Smallest magnitude of a non-zero value: float32's smallest normal number
#: (drjit's kernels flush smaller ones, subnormals, to 0).
MIN_NORMAL = 2.0 ** -126


def _bound(bound) -> str:
    return str(bound) if isinstance(bound, int) else f"{bound:g}"


def _shown(values: np.ndarray):
    if values.size == 1:
        return float(values[0])
    return [float(v) for v in values] if values.size <= 3 else "a texture"


class Bounds:
    """Allowed values of a number, or of every channel of a colour, vector or
    texture: finite, within [minimum, maximum] (``exclusive`` leaves the
    minimum out)."""

    def __init__(self, minimum: float = -math.inf, maximum: float = math.inf, *,
                 exclusive: bool = False, what: str = "a finite number"):
        self.minimum, self.maximum, self.exclusive, self.what = minimum, maximum, exclusive, what

    def describe(self) -> str:
        parts = []
        if math.isfinite(self.minimum):
            parts.append(f"{'>' if self.exclusive else '>='} {_bound(self.minimum)}")
        if math.isfinite(self.maximum):
            parts.append(f"<= {_bound(self.maximum)}")
        return " ".join([self.what, " and ".join(parts)]).strip()

    def check(self, plugin: str, key: str, value) -> None:
        values = np.asarray(value, dtype=np.float64).ravel()
        # the bounds as float32 too: a stored 1.6 is 1.600000024, within (0, 1.6)
        minimum = min(self.minimum, float(np.float32(self.minimum)))
        maximum = max(self.maximum, float(np.float32(self.maximum)))
        above = values > minimum if self.exclusive else values >= minimum
        shown = repr(value) if isinstance(value, (int, float)) else str(_shown(values))
        if not np.all(np.isfinite(values) & above & (values <= maximum)):
            raise ValueError(f"{plugin}: '{key}' must be {self.describe()}, got {shown}")
        if np.any((values != 0) & (np.abs(values) < MIN_NORMAL)):
            raise ValueError(f"{plugin}: '{key}' must be {self.describe()}, each value 0 or at least "
                             f"2^-126 (1.2e-38) in magnitude (float32 flushes smaller ones to 0), got {shown}")


class Direction(Bounds):
    """A finite vector of non-zero length (it gets normalized): its largest
    component at least float32's smallest normal number, 2^-126."""

    def __init__(self):
        super().__init__(what="a finite non-zero vector")

    def check(self, plugin: str, key: str, value) -> None:
        values = np.asarray(value, dtype=np.float64).ravel()
        # its largest component a normal float32 (>= 2^-126): smaller ones
        # flush to zero in drjit's kernels. (A constant: np.finfo computed while
        # drjit flushes subnormals warns on numpy 2.0's stderr)
        if not (np.all(np.isfinite(values)) and np.max(np.abs(values)) >= 2.0 ** -126):
            raise ValueError(f"{plugin}: '{key}' must be {self.what}, got {_shown(values)}")


SHININESS = Bounds(0.0, MAX_SHININESS)
REFLECTANCE = Bounds(0.0, MAX_REFLECTANCE, what="a colour with finite channels")
RADIANCE = Bounds(0.0, MAX_RADIANCE, what="a colour with finite channels")
POSITION = Bounds(-MAX_COORDINATE, MAX_COORDINATE, what="a point with finite coordinates")
FOV = Bounds(0.0, 180.0, exclusive=True, what="a field of view in degrees")
FINITE = Bounds()
UP = Direction()


class Transform(Bounds):
    """A transform with finite entries whose linear part is invertible (a
    singular camera or shape matrix renders black, without a word)."""

    def __init__(self):
        super().__init__(what="a transform with finite entries")

    def check(self, plugin: str, key: str, value) -> None:
        super().check(plugin, key, value)
        matrix = np.asarray(value, dtype=np.float64).reshape(4, 4)
        linear = matrix[:3, :3]
        scale = max(float(np.abs(linear).max()), 2.0 ** -126)
        if not np.allclose(matrix[3], [0.0, 0.0, 0.0, 1.0]) or abs(np.linalg.det(linear / scale)) < 1e-12:
            raise ValueError(f"{plugin}: '{key}' must be an invertible affine transform (last row 0 0 0 1, "
                             f"its 3×3 part not singular)")


TRANSFORM = Transform()
CLIP = Bounds(0.0, exclusive=True, what="a distance")


def one_line(message: str) -> str:
    """Mitsuba's multi-line error text as one readable line: no "[file.cpp:N]"
    tags, no embedded Python traceback, list items joined with '; '."""
    message = re.sub(r"\[[\w.]+\.(?:cpp|h):\d+\]\s*", "", message)
    message = re.sub(r"Traceback \(most recent call last\):.*?\n(?=\w)", "", message, flags=re.S)
    lines = [re.sub(r"^-\s+", "", line.strip()) for line in message.splitlines()]  # "- item", not "-D"
    return "; ".join(line for line in lines if line).replace(":;", ":")


# ---------------------------------------------------------------- properties

def choice(plugin: str, props: mi.Properties, key: str, choices: tuple[str, ...]) -> str:
    """The string property ``key`` (default: the first choice), refused unless
    it is one of ``choices``."""
    value = props.get(key, choices[0])
    if value not in choices:
        allowed = ", ".join(f'"{c}"' for c in choices)
        raise ValueError(f'{plugin}: \'{key}\' must be one of {allowed}, got "{value}"')
    return value


def flag(plugin: str, props: mi.Properties, key: str, default: bool) -> bool:
    """The boolean property ``key``."""
    value = props.get(key, default)
    if not isinstance(value, bool):
        raise ValueError(f"{plugin}: '{key}' must be a boolean, got {value!r}")
    return value


def integer(plugin: str, props: mi.Properties, key: str, default: int, minimum: int = 0) -> int:
    """The integer property ``key``, refused below ``minimum``."""
    value = props.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{plugin}: '{key}' must be an integer >= {minimum}, got {value!r}")
    return value


def names(plugin: str, props: mi.Properties, key: str, choices: tuple[str, ...]) -> list[str]:
    """The string property ``key`` as a comma-separated list of ``choices``
    (default: none), or "all" of them."""
    value = props.get(key, "")
    listed = list(choices) if value == "all" else [n.strip() for n in str(value).split(",") if n.strip()]
    if not isinstance(value, str) or any(n not in choices for n in listed):
        raise ValueError(f"{plugin}: '{key}' must be \"all\" or a comma-separated list of "
                         f"{', '.join(choices)}, got \"{value}\"")
    return listed


def number(plugin: str, props: mi.Properties, key: str, default: float, bounds: Bounds) -> float:
    """The float property ``key``, refused outside ``bounds``."""
    value = props.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{plugin}: '{key}' must be {bounds.describe()}, got {value!r}")
    bounds.check(plugin, key, value)
    return float(value)


def texture(plugin: str, props: mi.Properties, key: str, default: float) -> mi.Texture:
    """A colour or texture property, Mitsuba's own refusals (an rgb value
    outside [0, 1]) as one line naming the key. Its values pass the plugin's
    :class:`Gate`, which its constructor runs (Mitsuba lets NaN through)."""
    try:
        return props.get_texture(key, default)
    except RuntimeError as error:
        raise ValueError(f"{plugin}: '{key}': {str(error).split('] ')[-1]}") from None


# ---------------------------------------------------------------- params.update()

_checked = threading.local()


@contextlib.contextmanager
def prevalidated():
    """Updates whose values have passed the gate already (a sweep checks every
    value before its first frame): inside, the checks are skipped, as their
    reads of the values would wait for the frame before."""
    _checked.active = True
    try:
        yield
    finally:
        _checked.active = False


def _skipped() -> bool:
    """No checks here: inside a ``dr.freeze`` recording (values cannot be read)
    or :func:`prevalidated`."""
    return dr.flag(dr.JitFlag.FreezingScope) or getattr(_checked, "active", False)


class Gate:
    """The checks of one plugin object's exposed parameters, for its
    ``parameters_changed``: ``bounds`` maps a parameter name (the first part
    of its traverse key) to its :class:`Bounds`."""

    def __init__(self, plugin: str, bounds: dict[str, Bounds]):
        self.plugin, self.bounds = plugin, bounds
        self.accepted: dict[str, object] = {}

    def check(self, obj, keys=()) -> None:
        """Check the parameters of ``obj`` that ``keys`` names (all when
        empty). A refused value is replaced by the last accepted one before
        the error is raised. Inside a ``dr.freeze`` recording values cannot be
        read: the sweep checks every value before it records."""
        if _skipped():
            return
        params = mi.traverse(obj)
        for key in params.keys():
            name = key.split(".")[0]
            if name not in self.bounds or (keys and not any(k.split(".")[0] == name for k in keys)):
                continue
            if "." in key and key.split(".")[-1] not in ("value", "data"):
                continue  # a texture's other parameters (its uv transform, ...)
            try:
                value = np.array(params[key])
                if key in self.accepted and value.size != np.array(self.accepted[key]).size:
                    raise ValueError(f"{self.plugin}: '{name}' must keep its "
                                     f"{np.array(self.accepted[key]).size} value(s) (one per "
                                     f"channel or texel), got {value.size}")
                self.bounds[name].check(self.plugin, name, value)
            except ValueError:
                if key in self.accepted:
                    params[key] = self.accepted[key]
                    params.update()
                raise
            self.accepted[key] = type(params[key])(params[key])


# ---------------------------------------------------------------- Mitsuba's own plugins

def check_film(film) -> None:
    """Refuse a film or crop window with no pixels: drjit fails deep inside
    the render loop on them ("jit_var_shr(...): incompatible sizes")."""
    (width, height), (crop_width, crop_height) = film.size(), film.crop_size()
    if min(width, height, crop_width, crop_height) < 1:
        raise ValueError(f"the film is {width}×{height} pixels with a {crop_width}×{crop_height} "
                         f"crop window; width, height, crop_width and crop_height must be >= 1")


def check_scene(scene: mi.Scene, only=None) -> None:
    """The values the lab reads from Mitsuba's own plugins: each point light's
    intensity and position, each sensor's field of view, transform, clip
    distances, principal point, film size and sample count, each shape's
    transform; ``only``: of these emitters, sensors and shapes (default: all).
    (Not inside a ``dr.freeze`` recording, where values cannot be read.)"""
    if _skipped():
        return

    def checked(obj) -> bool:
        return only is None or any(obj is o for o in only)

    for emitter in filter(checked, scene.emitters()):
        if emitter.class_name() == "PointLight":
            plugin = f"point light '{emitter.id()}'"
            params = mi.traverse(emitter)
            for key in params.keys():
                if key.startswith("intensity.") and key.split(".")[-1] in ("value", "data"):
                    RADIANCE.check(plugin, "intensity", np.array(params[key]))
            POSITION.check(plugin, "position", np.array(params["position"]))
    for sensor in filter(checked, scene.sensors()):
        check_film(sensor.film())
        check_sample_count(sensor.sampler().sample_count(), "the sampler's sample_count")
        plugin = f"sensor '{sensor.id()}'"
        params = mi.traverse(sensor)
        if "x_fov" in params.keys():
            FOV.check(plugin, "fov", np.array(params["x_fov"]))
        if "to_world" in params.keys():
            TRANSFORM.check(plugin, "to_world", np.array(params["to_world"].matrix))
        for key in ("principal_point_offset_x", "principal_point_offset_y"):
            if key in params.keys():
                FINITE.check(plugin, key, np.array(params[key]))
        if "near_clip" in params.keys():
            near = float(np.array(params["near_clip"]).ravel()[0])
            CLIP.check(plugin, "near_clip", near)
            Bounds(near, exclusive=True, what="a distance beyond near_clip").check(
                plugin, "far_clip", np.array(params["far_clip"]))
    for shape in filter(checked, scene.shapes()):
        params = mi.traverse(shape)
        if "to_world" in params.keys():
            TRANSFORM.check(f"shape '{shape.id()}'", "to_world", np.array(params["to_world"].matrix))


def checked_objects(scene: mi.Scene, owners) -> list:
    """The emitters, sensors and shapes whose values :func:`check_scene` must
    check again when the parameters of these ``owners`` (the objects
    ``mi.traverse`` names for their keys) change: those owners themselves,
    and the emitters and sensors a texture owner belongs to (a point light's
    intensity). A BSDF's values are its plugin's :class:`Gate`'s to check,
    in ``params.update()``: for them the list is empty, which saves a sweep
    0.3 ms a value."""
    objects = [owner for owner in owners if isinstance(owner, (mi.Emitter, mi.Sensor, mi.Shape))]
    for node in [*scene.emitters(), *scene.sensors()]:
        params = mi.traverse(node)
        if not any(node is o for o in objects) and \
                any(params.properties[k][2] is owner for k in params.keys() for owner in owners):
            objects.append(node)
    return objects


#: Keys of Mitsuba's own plugins that :func:`check_scene` checks, by the
#: plugin's kind (a name in ``mitsuba``: its classes are the variant's) and
#: the key's leaf (a point light's intensity is its texture's).
SCENE_KEYS = {"Emitter": ("position", "intensity"), "Shape": ("to_world",),
              "Sensor": ("to_world", "x_fov", "near_clip", "far_clip", "principal_point_offset_x",
                         "principal_point_offset_y")}


class KeyChecks:
    """The checks of values given to the traverse ``keys`` of ``scene`` (a
    sweep's, a viewer control's), or a ValueError naming a key that nothing
    checks. A lab plugin's keys (and its textures') are its :class:`Gate`'s,
    run by ``params.update()``; those of point lights, sensors and shapes
    that :func:`check_scene` reads are its (:data:`SCENE_KEYS`); a number or
    colour of Mitsuba's own BSDFs and textures must be finite (a colour's
    channels also >= 0); nothing else is reachable (a film's size, a
    sampler's count: load another scene)."""

    def __init__(self, scene: mi.Scene, keys):
        self.scene, self.keys = scene, list(keys)
        params = mi.traverse(scene)
        self.params = params
        owners, self.generic = [], []
        for key in self.keys:
            owner = params.properties[key][2]
            parent = self._parent(params, key, owner)
            leaf = key.split(".")[-1]
            named = key.split(".")[-2] if leaf in ("value", "data") and key.count(".") >= 1 else leaf
            if hasattr(owner, "m_gate") or hasattr(parent, "m_gate"):  # the plugin gates its own (a lab plugin)
                continue
            kind = next((k for k in SCENE_KEYS if isinstance(parent, getattr(mi, k))), None)
            if kind is not None and named in SCENE_KEYS[kind]:
                owners.append(owner)
            elif isinstance(parent, (mi.BSDF, mi.Texture)) and leaf not in ("to_uv",):
                self.generic.append((key, f"Mitsuba's {parent.class_name()}"))
            else:
                raise ValueError(f"'{key}' is not a parameter the lab checks: it takes its own plugins' "
                                 f"values, point lights' position and intensity, shapes' and sensors' "
                                 f"to_world, sensors' fov, clip distances and principal point, and numbers "
                                 f"and colours of Mitsuba's BSDFs (a film's size, a sampler's count: in "
                                 f"the scene file)")
        self.objects = checked_objects(scene, owners)

    @staticmethod
    def _parent(params, key: str, owner):
        """The plugin a texture's value belongs to (its key's prefix's owner),
        or the owner itself."""
        if not isinstance(owner, mi.Texture) or key.count(".") < 2:
            return owner
        prefix = key.rsplit(".", 2)[0] + "."
        for other in params.keys():
            candidate = params.properties[other][2]
            if other.startswith(prefix) and not isinstance(candidate, mi.Texture):
                return candidate
        return owner

    def check(self) -> None:
        """Check the keys' current values (after ``params.update()``)."""
        if _skipped():
            return
        for key, plugin in self.generic:
            bounds = REFLECTANCE if isinstance(self.params[key], mi.Color3f) else FINITE
            bounds.check(plugin, key, np.array(self.params[key]))
        if self.objects:
            check_scene(self.scene, only=self.objects)
