"""The viewer's scene: its controls (derived from ``mi.traverse`` and from the
options the plugins declare), its frames (progressive, term views, a split
view), and saving. Not thread-safe: the server calls it from one thread.

The scene is kept as its XML tree (``-D`` values and ``<default>``s
substituted, an id given to every shape, emitter and sensor without one, so
that traverse keys stay the same across reloads). A switch (a choice that
changes the kernel: a shading model's options, the model of a
``shading_model``, the integrator's declared ``options``) is written into the
tree, which is loaded again with the current values. Moving a control is a
``params.update()``, through the validation gate."""

from __future__ import annotations

import copy
import os
import xml.etree.ElementTree as ElementTree

import drjit as dr
import mitsuba as mi
import numpy as np

from .. import io, rendering, validate
from ..cli import check_loaded, read_scene_xml
from ..models import base
from ..plugins.course import CourseIntegrator
from ..plugins.shading_model import ShadingModelBSDF
from ..sweep import checked_objects, frozen_render

#: Term views besides the colour: the course integrator's AOVs.
TERMS = ("ambient", "diffuse", "specular", "normal")
#: Plugins the viewer names when the scene does not.
NAMED = ("shape", "emitter", "sensor")
#: Encoded frames: JPEG is faster to encode than PNG at 512² (quality 90).
JPEG_QUALITY = 90
#: XML element for each traversed value type (the leaf of a key).
_TAGS = {mi.Float: "float", mi.Color3f: "rgb", mi.Point3f: "point", mi.Vector3f: "vector"}


def _number(x) -> str:
    return f"{float(x):.9g}"


def _child(element, name: str):
    """The child a traverse key's part names: by its name, or a nested plugin by its tag."""
    for child in element:
        if child.get("name") == name or (child.get("name") is None and child.tag == name):
            return child
    return None


def _set_string(element, name: str, value: str) -> None:
    """Give ``element`` the child ``<string name=NAME value=VALUE/>``, in place
    of any child of that name."""
    old = _child(element, name)
    if old is not None:
        element.remove(old)
    ElementTree.SubElement(element, "string", name=name, value=value)


class Control:
    """One control of the page: ``key`` (its traverse key), ``kind`` (float,
    colour, position, camera), and what the page needs to draw it."""

    def __init__(self, key: str, kind: str, **layout):
        self.key, self.kind, self.layout = key, kind, layout

    def convert(self, value, params, camera):
        """The page's value (a number, three numbers) as the traversed type;
        ValueError (one line) for anything else. Bounds are the gate's."""
        try:
            if self.kind == "float":
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise TypeError
                return float(value)
            if not (isinstance(value, list) and len(value) == 3 and
                    all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)):
                raise TypeError
            value = [float(x) for x in value]
        except (TypeError, OverflowError):
            what = "a number" if self.kind == "float" else "a list of three numbers"
            raise ValueError(f"'{self.key}' must be {what}, got {str(value)[:80]}") from None
        if self.kind == "camera":  # the camera's origin, looking at its target
            return mi.AffineTransform4f(mi.ScalarTransform4f().look_at(
                origin=value, target=camera["target"], up=camera["up"]))
        return type(params[self.key])(value)

    def describe(self, params) -> dict:
        value = params[self.key]
        if self.kind == "camera":
            shown = np.array(value.matrix)[:3, 3, 0].tolist()
        else:
            shown = np.array(value).ravel().tolist()
        return {"key": self.key, "kind": self.kind, "value": shown[0] if self.kind == "float" else shown,
                **self.layout}


class Session:
    """The scene ``path`` (``defines``: ``-D`` values) as the viewer shows it;
    saves go into ``output`` (a folder), PNG previews and frames by
    ``display``."""

    def __init__(self, path: str, defines: dict[str, str], display, output: str):
        self.path, self.display, self.output = os.path.abspath(path), display, output
        self.root = read_scene_xml(self.path, dict(defines))
        if self.root is None:
            raise ValueError(f"scene '{path}' is not well-formed XML")
        counts = {}
        for element in self.root:
            if element.tag in NAMED and not element.get("id"):
                counts[element.tag] = counts.get(element.tag, -1) + 1
                element.set("id", f"{element.tag}_{counts[element.tag]}")
        folder = os.path.dirname(self.path)
        if folder not in [str(p) for p in mi.file_resolver()]:
            mi.file_resolver().prepend(folder)  # the scene's meshes and textures
        self.view, self.split, self.split_root, self.split_scene = "colour", None, None, None
        self.saved = []  # the scene files of the views saved so far
        self.renderers = {}  # scene -> its frozen render
        self.term_integrators = {}  # (the view's scene?, term) -> the integrator with that AOV
        self._controls = None  # derived when first asked
        self.scene = self.load(self.root)
        self.orbit = self.camera()  # kept while the camera moves
        self.restart()

    # ---------------------------------------------------------------- the scene

    def load(self, root) -> mi.Scene:
        """The scene of an XML tree, checked as the command line checks it."""
        scene = mi.load_string(ElementTree.tostring(root, encoding="unicode"))
        check_loaded(scene)
        return scene

    def element(self, key: str, root=None):
        """(the XML element holding traverse key ``key``'s plugin, the name of
        its leaf) or (None, None) where the key's plugin is not in the file
        (an ``<include>``'s)."""
        parts = key.split(".")
        if parts[-1] == "value" and len(parts) > 2:
            parts = parts[:-1]  # a texture's value: the texture element itself
        element = next((e for e in (root or self.root).iter()
                        if e.get("id") == parts[0] and e.tag != "ref"), None)
        for part in parts[1:-1]:
            element = None if element is None else _child(element, part)
        return (element, parts[-1]) if element is not None else (None, None)

    def controls(self) -> dict[str, Control]:
        """The controls a user would move, by traverse key: the BSDFs' numbers
        and colours, the emitters' colours, the point lights' positions, the
        camera (its origin, orbiting its target) and its field of view."""
        if self._controls is None:
            self._controls = self.derive_controls()
        return self._controls

    def derive_controls(self) -> dict[str, Control]:
        params = mi.traverse(self.scene)
        controls = {}
        for key in params.keys():
            element, leaf = self.element(key)
            if element is None:
                continue
            value, tag = params[key], element.tag
            inside_bsdf = tag in ("bsdf", "texture")
            if tag == "sensor" and key == f"{element.get('id')}.to_world" and \
                    element is self.root.find("sensor"):
                controls[key] = Control(key, "camera", **self.orbit)
            elif tag == "sensor" and leaf == "x_fov":
                controls[key] = Control(key, "float", minimum=1.0, maximum=179.0, log=False)
            elif isinstance(value, mi.Color3f) and (inside_bsdf or tag == "emitter"):
                scale = max(1.0, float(dr.max(value)[0]))  # a light brighter than 1: its colour × scale
                controls[key] = Control(key, "colour", scale=scale)
            elif isinstance(value, mi.Point3f) and tag == "emitter" and leaf == "position":
                controls[key] = Control(key, "position")
            elif isinstance(value, mi.Float) and dr.width(value) == 1 and inside_bsdf:
                controls[key] = Control(key, "float", **self.float_range(key, leaf, float(value[0])))
        return controls

    def float_range(self, key, leaf, value) -> dict:
        """A slider's range: the model's bounds, capped to where a slider is
        useful (up to 4× the starting value); shininess on a log scale from 1
        to 4096 (the number field takes any value the gate allows)."""
        if leaf == "shininess":
            return {"minimum": 1.0, "maximum": max(4096.0, value), "log": True}
        low, high = 0.0, max(1.0, 4 * value)
        model = next((bsdf.m_name for prefix, bsdf in self.bsdfs().items()
                      if key.startswith(prefix + ".")), None)
        if model in base.MODELS and leaf in base.MODELS[model].parameters:
            bounds = base.bounds_of(base.MODELS[model], leaf)
            low, high = max(bounds[0], 0.0), min(bounds[1], high)
        return {"minimum": low, "maximum": max(high, low), "log": False}

    def bsdfs(self) -> dict:
        """The scene's shading-model BSDFs by the prefix of their traverse keys
        (``sphere.bsdf``, or a referenced BSDF's id)."""
        found = {}
        for shape in self.scene.shapes():
            bsdf = shape.bsdf()
            element = next((e for e in self.root.iter("shape") if e.get("id") == shape.id()), None)
            if isinstance(bsdf, ShadingModelBSDF) and element is not None:
                found[f"{shape.id()}.bsdf" if element.find("bsdf") is not None else bsdf.id()] = bsdf
        return found

    def camera(self) -> dict:
        """The first sensor's target (the point on its axis nearest the world's
        origin, at least a unit ahead) and up vector, which orbits keep."""
        matrix = np.array(mi.traverse(self.scene.sensors()[0])["to_world"].matrix)[..., 0]
        origin, up, forward = matrix[:3, 3], matrix[:3, 1], matrix[:3, 2]
        target = origin + forward * max(float(np.dot(-origin, forward)), 1.0)
        return {"target": target.tolist(), "up": up.tolist()}

    def switches(self) -> dict[str, dict]:
        """The choices that change the kernel, by name (``PREFIX.OPTION``):
        each shading model's options, the model of a ``shading_model``, and
        the options the integrator's class declares (``options``: name →
        choices, the current one its ``option(name)``)."""
        found = {}
        for prefix, bsdf in self.bsdfs().items():
            if bsdf.m_plugin == "shading_model":
                found[f"{prefix}.model"] = {"choices": sorted(base.MODELS), "value": bsdf.m_name}
            for option, choices in base.MODELS[bsdf.m_name].options.items():
                found[f"{prefix}.{option}"] = {"choices": list(choices), "value": bsdf.m_options[option]}
        integrator = self.scene.integrator()
        for option, choices in getattr(type(integrator), "options", {}).items():
            found[f"integrator.{option}"] = {"choices": list(choices), "value": integrator.option(option)}
        return found

    def views(self) -> list[str]:
        return ["colour", *TERMS] if isinstance(self.scene.integrator(), CourseIntegrator) else ["colour"]

    def state(self) -> dict:
        """What the page draws: controls with their values, switches, views."""
        params = mi.traverse(self.scene)
        return {"controls": [c.describe(params) for c in self.controls().values()],
                "switches": self.switches(), "views": self.views(), "view": self.view,
                "split": self.split}

    # ---------------------------------------------------------------- changes

    def set(self, values: dict) -> list[tuple[str, str]]:
        """Give each traverse key its value (through the validation gate; a
        refused value leaves the previous one). Returns the refusals, as
        (key, message) pairs."""
        controls, params, errors = self.controls(), mi.traverse(self.scene), []
        other = mi.traverse(self.split_scene) if self.split_scene is not None else None
        for key, value in values.items():
            if key not in controls:
                errors.append((key, f"unknown parameter '{key}'; the scene's parameters: "
                                    f"{', '.join(controls)}"))
                continue
            previous = type(params[key])(params[key])
            try:
                params[key] = controls[key].convert(value, params, self.orbit)
                params.update()
                # Mitsuba's own lights and sensor: only those the key belongs to
                objects = checked_objects(self.scene, [params.properties[key][2]])
                if objects:
                    validate.check_scene(self.scene, only=objects)
                # opaque: a literal would be baked into the frozen render's recording
                dr.make_opaque(params[key])
            except ValueError as error:
                params[key] = previous
                params.update()
                errors.append((key, str(error)))
                continue
            if other is not None and key in other.keys():
                other[key] = params[key]
        if other is not None:
            other.update()
        self.restart()
        return errors

    def write_values(self, root) -> None:
        """The current values of the controls into the XML tree ``root``."""
        params = mi.traverse(self.scene)
        for key, control in self.controls().items():
            element, leaf = self.element(key, root)
            value = params[key]
            if leaf == "x_fov":  # traversed as x_fov, written as fov along x
                leaf = "fov"
                _set_string(element, "fov_axis", "x")
            old = _child(element, leaf)
            if control.kind == "camera":
                new = ElementTree.Element("transform", name=leaf)
                matrix = np.array(value.matrix)[..., 0].ravel()
                ElementTree.SubElement(new, "matrix", value=" ".join(map(_number, matrix)))
            else:
                numbers = np.array(value).ravel()
                new = ElementTree.Element(_TAGS[type(value)], name=leaf,
                                          value=", ".join(map(_number, numbers)))
            if old is None:
                element.append(new)
            else:
                element[list(element).index(old)] = new

    def switched(self, name: str, choice: str):
        """A copy of the XML tree, current values written in, with the switch
        ``name`` set to ``choice``; ValueError names the allowed choices."""
        switches = self.switches()
        if name not in switches:
            raise ValueError(f"unknown switch '{name}'; the scene's switches: {', '.join(switches)}")
        if choice not in switches[name]["choices"]:
            raise ValueError(f"switch '{name}' must be one of {', '.join(switches[name]['choices'])}, "
                             f"got {str(choice)[:80]!r}")
        root = copy.deepcopy(self.root)
        self.write_values(root)
        prefix, option = name.rsplit(".", 1)
        element = root.find("integrator") if prefix == "integrator" else self.element(f"{prefix}.x", root)[0]
        if option == "model":  # only what the new model takes stays
            keep = {"diffuse_reflectance", "specular_reflectance", *base.MODELS[choice].parameters}
            for child in list(element):
                if child.get("name") and child.get("name") not in keep:
                    element.remove(child)
        _set_string(element, option, choice)
        return root

    def switch(self, name: str, choice: str) -> None:
        """Set a switch: the scene is loaded again (the split view's too)."""
        root = self.switched(name, choice)
        try:
            scene = self.load(root)
            check = getattr(scene.integrator(), "check", None)  # what the integrator refuses
            if check is not None:
                check(scene)
        except (RuntimeError, ValueError) as error:
            raise ValueError(f"switch '{name}' = '{choice}': {error}") from None
        self.root, self.scene = root, scene
        self._controls = None  # derived again when asked
        self.term_integrators = {}  # the integrator's options may have changed
        self.set_split(self.split)

    def set_view(self, view: str) -> None:
        if view not in self.views():
            raise ValueError(f"view must be one of {', '.join(self.views())}, got {str(view)[:80]!r}")
        self.view = view
        self.restart()

    def set_split(self, split) -> None:
        """Split view: the right half with switch ``split["switch"]`` set to
        ``split["choice"]``; None: off."""
        if split is not None:
            if not (isinstance(split, dict) and set(split) == {"switch", "choice"}
                    and all(isinstance(v, str) for v in split.values())):
                raise ValueError('split must be null or {"switch": NAME, "choice": CHOICE}')
            self.split_root = self.switched(split["switch"], split["choice"])
            self.split_scene = self.load(self.split_root)
        else:
            self.split_root = self.split_scene = None
        self.term_integrators = {k: v for k, v in self.term_integrators.items() if k[0]}  # the split's go
        self.split = split
        self.restart()

    # ---------------------------------------------------------------- frames

    def restart(self) -> None:
        """Start accumulating again (something changed)."""
        self.image, self.samples = None, 0

    @property
    def target_spp(self) -> int:
        return self.scene.sensors()[0].sampler().sample_count()

    def term_integrator(self, scene, term: str):
        """The integrator of ``scene`` (the view's or the split's) with the AOV
        ``term``, its other options kept; loaded once per scene and term."""
        key = (scene is self.scene, term)
        if key not in self.term_integrators:
            root = self.root if scene is self.scene else self.split_root
            element = copy.deepcopy(root.find("integrator"))
            _set_string(element, "aovs", term)
            element.set("version", root.get("version", "3.0.0"))
            self.term_integrators[key] = mi.load_string(ElementTree.tostring(element, encoding="unicode"))
        return self.term_integrators[key]

    def render_pass(self, scene, spp: int, seed: int):
        """The one place a frame is rendered, by a frozen ``mi.render`` (see
        :func:`mitsuba_phong.sweep.frozen_render`; a scene it cannot record
        renders plainly): the current view's RGB pixels."""
        sampler = scene.sensors()[0].sampler()
        count = sampler.sample_count()
        integrator = None if self.view == "colour" else self.term_integrator(scene, self.view)
        try:
            if scene not in self.renderers:
                # one per scene (a reload records anew); those of scenes no longer shown go
                self.renderers = {s: r for s, r in self.renderers.items()
                                  if s is self.scene or s is self.split_scene}
                self.renderers[scene] = frozen_render()
            renderer = self.renderers[scene]
            try:
                if renderer is None:
                    raise RuntimeError("not recordable")
                image = renderer(scene, spp, seed, integrator)
            except RuntimeError:
                self.renderers[scene] = None  # not recordable: plain renders from here on
                image = mi.render(scene, integrator=integrator, spp=spp, seed=seed)
        finally:
            sampler.set_sample_count(count)
        base_channels = scene.sensors()[0].film().base_channels_count()
        channels = image[..., :3] if integrator is None else image[..., base_channels:base_channels + 3]
        return 0.5 * (channels + 1.0) if self.view == "normal" else channels

    def advance(self) -> bytes | None:
        """Render the next pass (1 spp after a change, then doubling up to the
        scene's count) into the running mean; its frame as JPEG bytes, or None
        once the scene's count is reached."""
        if self.samples >= self.target_spp:
            return None
        spp = min(max(self.samples, 1), self.target_spp - self.samples)
        seed = rendering.pass_seed(0, self.samples)
        image = self.render_pass(self.scene, spp, seed)
        columns = dr.arange(mi.UInt32, image.shape[1])
        if self.split_scene is not None:
            right = mi.TensorXf(dr.select(columns >= image.shape[1] // 2, 1.0, 0.0), shape=(1, image.shape[1], 1))
            image = image * (1.0 - right) + self.render_pass(self.split_scene, spp, seed) * right
        total = self.samples + spp
        self.image = image if self.image is None else self.image * (self.samples / total) + image * (spp / total)
        self.samples = total
        dr.eval(self.image)  # not a growing expression of every pass
        shown = self.image
        if self.split_scene is not None:  # the dividing line
            line = mi.TensorXf(dr.select(columns == image.shape[1] // 2, 1.0, 0.0), shape=(1, image.shape[1], 1))
            shown = shown * (1.0 - line) + line
        stream = mi.MemoryStream()
        self.display.encode(mi.Bitmap(shown)).write(stream, mi.Bitmap.FileFormat.JPEG, JPEG_QUALITY)
        return bytes(stream.raw_buffer())

    # ---------------------------------------------------------------- saving

    def saved_xml(self):
        """The XML tree of the current view: values written in, file names
        absolute, the term view's AOV asked of the integrator."""
        root = copy.deepcopy(self.root)
        self.write_values(root)
        folder = os.path.dirname(self.path)
        for element in root.iter():
            for attribute in ("filename", "value"):
                if attribute == "value" and element.get("name") != "filename":
                    continue
                name = element.get(attribute)
                if name and not os.path.isabs(name) and os.path.exists(os.path.join(folder, name)):
                    element.set(attribute, os.path.join(folder, name))
        if self.view != "colour":
            _set_string(root.find("integrator"), "aovs", self.view)
        return root

    def save(self) -> list[str]:
        """Write STEM_viewN.xml, the current view as a scene, and the EXR + PNG
        pair that ``mitsuba-phong render`` makes of it (seed 0, the scene's
        spp), into the output folder. Returns the paths written."""
        stem = os.path.splitext(os.path.basename(self.path))[0]
        number = 1
        while any(os.path.lexists(os.path.join(self.output, f"{stem}_view{number}{ext}"))
                  for ext in (".xml", ".exr", ".png")):
            number += 1
        path = os.path.join(self.output, f"{stem}_view{number}")
        text = ElementTree.tostring(self.saved_xml(), encoding="unicode")
        scene = self.load(ElementTree.fromstring(text))  # the scene the file describes
        image = rendering.render(scene, seed=0)
        io.write_bytes(path + ".xml", text.encode())
        film = scene.sensors()[0].film()
        written = [path + ".xml", *io.write_images(image, path + ".exr", scene.integrator().aov_names(),
                                                   io.pixel_format(film), self.display)]
        self.saved.append(path + ".xml")
        return written
