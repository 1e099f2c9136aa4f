"""The scene file: :class:`SceneFile` (see :mod:`mitsuba_phong.scene`)."""

from __future__ import annotations

import copy
import os
import re
import xml.etree.ElementTree as ElementTree
from collections.abc import Mapping

from .. import bundled, samplers
from ..plugins.protocol import LabEmitter, LabIntegrator, provides
from . import edits
from .edits import text as _text
from .limits import Budget, check_ids, not_a_file

#: Top-level plugins that get an id where the file gives none.
NAMED = ("shape", "emitter", "sensor")
#: Integers that Mitsuba misreports or crashes on below 1 (SIGFPE at sample_count 0).
COUNTS = {"film": ("width", "height", "crop_width", "crop_height"), "sampler": ("sample_count",)}
#: Mesh types whose files are checked before Mitsuba's loaders read them.
MESH_TYPES = ("obj", "ply")
#: The defines that keep the image's aspect: res, and the sides that follow it.
RES, SIDES = "res", ("width", "height")
#: A -D name, from Python or the command line alike: ASCII letters, digits
#: and '_', not a digit first.
DEFINE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_PARAMETER = re.compile(r"\$(\w+)")


def _utf8(text: str) -> bool:
    """Whether ``text`` is UTF-8 text (a command line's bytes that are not
    arrive as surrogates)."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _file_names(element):
    """(attribute, value) of each file name ``element`` holds: a ``filename``
    attribute (an include, a spectrum) or ``<string name="filename">``."""
    if element.get("filename") is not None:
        yield "filename", element.get("filename")
    if element.tag == "string" and element.get("name") == "filename" and element.get("value"):
        yield "value", element.get("value")


class SceneFile:
    """The scene file ``source`` (a path, or a bundled scene's name) with the
    ``defines`` (``-D`` values, name -> value) and, where given, the shading
    ``model`` on every BSDF and the ``sampler`` (a Mitsuba sampler's type) in
    every sensor: parsed, substituted and checked here (see the module's
    description); :meth:`load` makes a Mitsuba scene of it."""

    def __init__(self, source: str, defines: Mapping[str, object] | None = None,
                 model: str | None = None, sampler: str | None = None):
        self.name = bundled.resolve(source)  # ValueError: neither a file nor a bundled scene
        self.path = os.path.abspath(self.name)
        if not os.access(self.path, os.R_OK):
            raise ValueError(f"scene file '{self.name}' is not readable")
        self.defines = {name: _text(value) for name, value in (defines or {}).items()}
        for name, value in self.defines.items():
            if not DEFINE_NAME.fullmatch(name):
                raise ValueError(f"-D '{name}': a parameter name is letters, digits and '_' "
                                 f"(ASCII, not a digit first)")
            if not value.strip():
                raise ValueError(f"-D {name}= has an empty value (Mitsuba would read it as 0); "
                                 f"give a value or leave the -D out")
            if "$" in value:
                raise ValueError(f"-D {name}={value}: a value may not hold '$' (Mitsuba would read "
                                 f"it as a parameter again)")
            if not _utf8(value):
                raise ValueError(f"-D {name}=…: the value is not valid UTF-8 text")
        self.inputs: list[str] = []  # the files read, in order: set by _parse
        self.repaired: dict[str, int] = {}  # by load(): mesh -> vertex normals replaced
        self.notes: list[str] = []  # what is allowed, but likely not meant; and what was rounded
        self._budget = Budget(self.name)  # what the files read, and where each id is
        # where a relative file name is looked for, as Mitsuba's resolver does: each
        # <path> (the last first), the scene file's folder, the working folder
        self._search = [os.path.dirname(self.path), os.getcwd()]
        self._beside = {}  # element -> the folder of the included file that names its file
        self.root = self._expand(self.path, dict(self.defines), set(), 0)
        for element in self.root.iter():  # once every <path> is known, as Mitsuba resolves them
            for attribute, name in _file_names(element):
                element.set(attribute, self._resolved(name, beside=self._beside.get(element)))
        self.parameters = sorted(self.parameters)
        unused = {k: v for k, v in self.defines.items() if k not in self._used}
        if unused:
            listed = ", ".join(f"${k}={v}" for k, v in unused.items())
            uses = ", ".join(f"${name}" for name in sorted(self._used - set(self._derived))) or "no parameter"
            raise ValueError(f"unused parameters: {listed} (scene '{self.name}' uses {uses})")
        check_ids(self.root, self._budget.lines, self.name)
        self._name_plugins()
        if self.root.find("integrator") is None:  # Mitsuba would load it without one, then fail to render
            self.root.insert(0, ElementTree.Element("integrator", type="path"))
            self.notes.append(f"scene '{self.name}' has no <integrator>: it renders with Mitsuba's path tracer "
                              f"(<integrator type=\"path\"/>)")
        if model is not None:
            edits.put_model(self.root, model, self.notes)
        if sampler is not None:
            edits.put_sampler(self.root, samplers.named(sampler))
        self._check_before_loading()
        edits.round_sample_counts(self.root, self.notes)

    # ---------------------------------------------------------------- parsing

    def _parse(self, path: str):
        """The root element of ``path``, read once within the scene's bounds
        (:meth:`mitsuba_phong.scene.limits.Budget.tree`)."""
        root = self._budget.tree(path)
        if path not in self.inputs:  # an include is one already, by its name
            self.inputs.append(path)
        return root

    def _expand(self, path: str, params: dict, chain: set, depth: int):
        """The tree of ``path`` with its defaults applied, each ``$name``
        substituted, its ``<path>`` folders added to the search and includes
        inlined (found as Mitsuba finds them: :meth:`_resolved`)."""
        if path in chain:
            raise ValueError(f"scene '{self.name}': <include> of '{path}' runs in a circle")
        if depth:
            self._budget.include(path, depth)
        root = self._parse(path)
        if root.tag != "scene":
            raise ValueError(f"scene file '{path}' must have <scene> as its root element, not <{root.tag}>")
        defaults = {}
        for default in root.iter("default"):  # the first of a name, as Mitsuba takes it
            defaults.setdefault(default.get("name"), default.get("value", ""))
        if None in defaults:
            raise ValueError(f"scene '{path}': a <default> needs a name (and a value)")
        if depth == 0:
            self.parameters, self._used, self._derived = set(defaults), set(), []
            self._keep_aspect(params, defaults)
        for name, value in defaults.items():
            params.setdefault(name, value)
        for parent in list(root.iter()):
            for child in list(parent):
                if child.tag == "default":
                    parent.remove(child)
        for element in root.iter():
            for key, text in element.attrib.items():
                value = self._substitute(text, params, path)
                if "$" in value:  # "$$x", "${x}": Mitsuba would substitute again
                    raise ValueError(f"scene '{path}': '{text}' holds a '$' that is not a parameter "
                                     f"($name, name letters, digits and '_')")
                element.set(key, value)
            if depth and any(_file_names(element)):
                self._beside[element] = os.path.dirname(path)
        for parent in list(root.iter()):
            for child in list(parent):
                if child.tag == "path":  # a folder to search, itself found by the search
                    folder = self._resolved(child.get("value", ""), folder=True)
                    self._search.insert(0, os.path.abspath(folder))
                    parent.remove(child)
        for parent in list(root.iter()):
            for child in list(parent):
                if child.tag == "include":
                    included_path = self._resolved(child.get("filename", ""), include=True)
                    if not os.path.isfile(included_path):
                        what = not_a_file(included_path)
                        raise ValueError(f"scene '{path}': <include> of '{included_path}': " + (
                            f"{what}, not a scene file" if what else
                            "no such file (a name is looked for in the <path> folders, the scene "
                            "file's folder and the working folder)"))
                    included = self._expand(included_path, params, chain | {path}, depth + 1)
                    position = list(parent).index(child)
                    parent.remove(child)
                    for offset, element in enumerate(included):
                        parent.insert(position + offset, element)
        return root

    def _keep_aspect(self, params: dict, defaults: dict) -> None:
        """``res`` given alone scales the sides the file declares with it."""
        if RES not in params or RES not in defaults:
            return
        try:
            res, default_res = int(params[RES]), int(defaults[RES])
        except ValueError:
            return
        for side in SIDES:
            if side in defaults and side not in params and re.fullmatch(r"\d+", defaults[side]):
                params[side] = str(max(1, round(res * int(defaults[side]) / max(default_res, 1))))
                self._derived.append(side)

    def _substitute(self, text: str, params: dict, path: str) -> str:
        def value(match):
            name = match[1]
            if name not in params:
                raise ValueError(f"scene '{path}': undefined parameter: ${name} (give it with "
                                 f"-D {name}=VALUE, or a <default name=\"{name}\" value=…/>)")
            self._used.add(name)
            return params[name]
        return _PARAMETER.sub(value, text)

    def _resolved(self, name: str, folder: bool = False, beside: str | None = None, include: bool = False) -> str:
        """``name`` as an absolute path where such a file (or ``folder``)
        exists, looked for as Mitsuba's resolver looks: in each ``<path>``
        folder (the last first), the scene file's folder, the working folder;
        then ``beside`` (an included file's folder, where Mitsuba does not
        look: noted); else as it is (for Mitsuba's message if it is
        missing). An existing file is an input; one that is no regular file
        (a FIFO Mitsuba would wait on for ever) is refused, but for an
        ``include``, which says so itself."""
        if not name:
            return name
        found = self._resolved_in(name, folder, self._search, refuse=not (folder or include))
        if found is None and beside is not None:
            found = self._resolved_in(name, folder, [beside], refuse=not folder)
            if found is not None:
                self.notes.append(f"'{name}' is found beside the file that includes it only ({found}): "
                                  f"Mitsuba itself looks in its <path> folders, the scene file's folder "
                                  f"and the working folder, and would not load this scene")
        return name if found is None else found

    def _resolved_in(self, name: str, folder: bool, bases, refuse: bool) -> str | None:
        for base in dict.fromkeys(bases):
            candidate = os.path.join(base, name)
            what = not_a_file(candidate) if refuse else None
            if what:  # Mitsuba would open it, and wait on a FIFO for ever
                raise ValueError(f"scene '{self.name}': '{name}' is {what}, not a file")
            if os.path.isdir(candidate) if folder else os.path.isfile(candidate):
                candidate = os.path.abspath(candidate)
                if not folder and candidate not in self.inputs:
                    self.inputs.append(candidate)
                return candidate
        return None

    def _name_plugins(self) -> None:
        """An id for each top-level shape, emitter and sensor without one."""
        taken = {e.get("id") for e in self.root.iter() if e.get("id")}
        counts = dict.fromkeys(NAMED, 0)
        for element in self.root:
            if element.tag in NAMED and not element.get("id"):
                while f"{element.tag}_{counts[element.tag]}" in taken:
                    counts[element.tag] += 1
                element.set("id", f"{element.tag}_{counts[element.tag]}")
                taken.add(element.get("id"))

    # ---------------------------------------------------------------- edits

    def copy(self) -> SceneFile:
        """This file with a copy of its tree, which edits leave this one's
        as it is (a viewer's switch and saves, a study's settings): the same
        name, inputs and parameters, the notes so far."""
        other = copy.copy(self)
        other.root = copy.deepcopy(self.root)
        other.notes, other.repaired = list(self.notes), dict(self.repaired)
        return other

    def set_sampler(self, sampler: str) -> None:
        """The sampler ``sampler`` (a Mitsuba sampler's type) in every
        sensor, its sample counts rounded as it takes them (noted)."""
        edits.put_sampler(self.root, samplers.named(sampler))
        edits.round_sample_counts(self.root, self.notes)

    def option_holders(self, option: str) -> int:
        """How many BSDFs of the scene have the model option ``option``."""
        return sum(1 for _ in edits.model_bsdfs(self.root, option))

    def set_option(self, option: str, value: str) -> None:
        """The model option ``option`` set to ``value`` on every BSDF whose
        model has it (the model checks the value when the scene loads)."""
        edits.set_option(self.root, option, value)

    def set_integrator_property(self, tag: str, name: str, value) -> None:
        """The integrator's property ``name`` (an XML ``tag``: integer,
        float, string) set to ``value``; the integrator checks it."""
        edits.set_integrator_property(self.root, self.name, tag, name, value)

    def holder(self, key: str) -> tuple[str, str] | None:
        """(the XML tag of the plugin that holds traverse key ``key``:
        sensor, bsdf, texture, emitter, …; the key's leaf), or None where
        the tree has no such plugin (:func:`mitsuba_phong.scene.edits.holder`)."""
        element, leaf = edits.holder(self.root, key)
        return None if element is None else (element.tag, leaf)

    def sensor_id(self) -> str | None:
        """The id of the first sensor (every top-level one has one), or None."""
        sensor = self.root.find("sensor")
        return None if sensor is None else sensor.get("id")

    def bsdf_prefix(self, shape_id: str, bsdf_id: str) -> str | None:
        """The prefix of shape ``shape_id``'s BSDF's traverse keys
        (:func:`mitsuba_phong.scene.edits.bsdf_prefix`)."""
        return edits.bsdf_prefix(self.root, shape_id, bsdf_id)

    def set_property(self, key: str, tag: str, value, name: str | None = None) -> None:
        """A property of the plugin holding traverse key ``key``
        (:func:`mitsuba_phong.scene.edits.set_property`): a control's value,
        for Save."""
        edits.set_property(self.root, key, tag, value, name)

    def set_choice(self, prefix: str, option: str, choice: str) -> None:
        """One plugin's string ``option`` set to ``choice`` (a switch:
        :func:`mitsuba_phong.scene.edits.set_choice`)."""
        edits.set_choice(self.root, prefix, option, choice)

    # ---------------------------------------------------------------- checks

    def _check_before_loading(self) -> None:
        """Refuse what Mitsuba's loaders misreport or crash on: a film side or a
        sample count < 1 (a perspective sensor reports a zero width as a bad
        field of view; SIGFPE at 0 samples) and broken OBJ and PLY files."""
        from ..arguments import check_count_text
        from ..meshes import check_mesh_file

        for tag, names in COUNTS.items():
            for element in self.root.iter(tag):
                for child in element.iter("integer"):
                    if child.get("name") in names and re.fullmatch(r"-?\d+", child.get("value", "")):
                        check_count_text(f"{self.name}: the {tag}", child.get("name"), child.get("value"))
        for shape in self.root.iter("shape"):
            for child in shape.findall("string[@name='filename']"):
                path = child.get("value", "")
                if shape.get("type") in MESH_TYPES and os.path.isabs(path) and os.path.isfile(path):
                    check_mesh_file(path)

    def check_loaded(self, scene) -> None:
        """What a loaded scene must pass, whichever integrator renders it: the
        gate's checks of Mitsuba's own plugins and every mesh's face indices;
        then broken vertex normals are repaired (:attr:`repaired`)."""
        import mitsuba as mi

        from .. import validate
        from ..meshes import check_faces, repair_normals
        from ..meshes import notes as mesh_notes

        validate.check_scene(scene)
        hemispheres = [e for e in scene.emitters() if provides(e, LabEmitter)]
        if hemispheres and scene.integrator().class_name() == "ParticleTracerIntegrator":
            raise ValueError("hemisphere: light tracing (ptracer) is not supported: Mitsuba gives a Python "
                             "emitter no scene bounds to start rays from; render with path or direct")
        dark = f"scene '{self.name}' has no emitter (no point light, no environment): its image is black"
        if not scene.emitters() and dark not in self.notes:  # once, however often it loads
            self.notes.append(dark)
        for shape in scene.shapes():
            params = mi.traverse(shape) if shape.is_mesh() else {}
            if "faces" in params:  # not a rectangle's: it has no face buffer
                # named by its file, from its description, where it has one
                file = re.search(r'name = "(.*)"', str(shape))
                check_faces(params["faces"], shape.vertex_count(), file[1] if file else shape.id())
        self.repaired = repair_normals(scene)
        integrator = scene.integrator()  # course's notes: lights written for 1/d²
        for note in [*mesh_notes(scene), *(integrator.notes(scene) if provides(integrator, LabIntegrator) else [])]:
            if note not in self.notes:
                self.notes.append(note)

    # ---------------------------------------------------------------- loading

    def xml(self) -> str:
        """The tree as the text of a scene file that stands alone: values
        substituted, file names absolute."""
        text = ElementTree.tostring(self.root, encoding="unicode")
        if not _utf8(text):  # a file name of bytes that are no UTF-8: Mitsuba reads UTF-8 only
            raise ValueError(f"scene '{self.name}': a value or a file name in it is not valid UTF-8 text")
        return text

    def load(self):
        """The Mitsuba scene of the tree, checked and repaired
        (:meth:`check_loaded`). Mitsuba's errors as one line, without
        the position in a text that is not the file."""
        import mitsuba as mi

        from ..validate import one_line

        try:
            scene = mi.load_string(self.xml())
        except RuntimeError as error:
            message = re.sub(r"(?:Error while loading string|At string) \(line \d+, col \d+\):\s*", "",
                             str(error))
            raise ValueError(f"{self.name}: {one_line(message)}") from None
        self.check_loaded(scene)
        return scene


    def load_integrator(self, **strings):
        """The integrator alone, as Mitsuba loads it, with the string
        properties ``strings`` set (a term view's ``aovs``); the tree stays
        as it is."""
        import mitsuba as mi

        return mi.load_string(ElementTree.tostring(edits.integrator_alone(self.root, strings), encoding="unicode"))
