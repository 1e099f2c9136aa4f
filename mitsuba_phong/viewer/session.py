"""The viewer's scene: its controls (:mod:`.controls`, derived from
``mi.traverse``), its switches (the choices the plugins offer), its frames
(progressive, term views, a split view), and saving. Not thread-safe: the
server calls it from one thread.

The scene is a :class:`mitsuba_phong.scene.SceneFile` (parsed, substituted,
checked; its plugins named, so that traverse keys stay the same across
reloads). A switch (a choice that changes the kernel: a shading model's
options, the model of a ``shading_model``, the integrator's options) is
set in a copy of the file (:meth:`~mitsuba_phong.scene.SceneFile.copy`),
which is loaded again with the current values; the session edits the
tree only through the scene layer's methods, by traverse key. Moving a
control is a ``params.update()``, through the validation gate."""

from __future__ import annotations

import os

import drjit as dr
import mitsuba as mi
import numpy as np

from .. import frozen, io, rendering, samplers, validate
from ..plugins.protocol import LabBSDF, LabIntegrator, provides, require
from .controls import KINDS, Control

#: Encoded frames: JPEG is faster to encode than PNG at 512² (quality 90).
JPEG_QUALITY = 90


class Session:
    """The scene file ``file`` as the viewer shows it; saves go into
    ``output`` (a folder), PNG previews and frames by ``display``."""

    def __init__(self, file, display, output: str):
        self.file, self.display, self.output = file, display, output
        self.tree = file  # the scene file of what is shown: a switch replaces it by a copy
        self.view, self.split, self.split_tree, self.split_scene = "colour", None, None, None
        self.saved = []  # the scene files of the views saved so far
        self.renderers = {}  # scene -> its frozen render
        self.term_integrators = {}  # (the view's scene?, term) -> the integrator with that AOV
        self._controls = None  # derived when first asked
        self._key_checks = (None, {})  # (the scene, its KeyChecks by key)
        self.scene = self.tree.load()
        self.orbit = self.camera()  # kept while the camera moves
        self.restart()

    # ---------------------------------------------------------------- the scene

    def controls(self) -> dict[str, Control]:
        """The controls a user would move, by traverse key: the first of
        :data:`~.controls.KINDS` that takes each key."""
        if self._controls is None:
            params, self._controls = mi.traverse(self.scene), {}
            for key in params.keys():
                held = self.tree.holder(key)
                if held is None:
                    continue
                for kind in KINDS:
                    control = kind.match(self, key, params[key], *held)
                    if control is not None:
                        self._controls[key] = control
                        break
        return self._controls

    def declared_parameter(self, key: str, leaf: str):
        """The parameter a shading model declares for ``key``, or None."""
        for prefix, bsdf in self.bsdfs().items():
            if key.startswith(prefix + "."):
                return bsdf.declared_parameters().get(leaf)
        return None

    def bsdfs(self) -> dict:
        """The scene's shading-model BSDFs by the prefix of their traverse keys
        (``sphere.bsdf``, or a referenced BSDF's id)."""
        found = {}
        for shape in self.scene.shapes():
            bsdf = shape.bsdf()
            prefix = self.tree.bsdf_prefix(shape.id(), bsdf.id())
            if provides(bsdf, LabBSDF) and prefix is not None:
                found[prefix] = bsdf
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
        what each shading-model BSDF and the integrator offer (``switches()``:
        name -> (choices, the current one))."""
        offers = [(prefix, bsdf) for prefix, bsdf in self.bsdfs().items()]
        integrator = self.scene.integrator()
        if provides(integrator, LabIntegrator):
            offers.append(("integrator", integrator))
        return {f"{prefix}.{option}": {"choices": list(choices), "value": value}
                for prefix, plugin in offers for option, (choices, value) in plugin.switches().items()}

    def views(self) -> list[str]:
        """The colour, and the terms the integrator can show one by one."""
        integrator = self.scene.integrator()
        return ["colour", *integrator.term_aovs()] if provides(integrator, LabIntegrator) else ["colour"]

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
                params[key] = controls[key].convert(value, params)
                params.update()
                self.key_checks(key).check()  # the gate's, or Mitsuba's own plugins'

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

    def key_checks(self, key: str) -> validate.KeyChecks:
        """The checks of ``key`` in the shown scene, made once per loaded
        scene (its plugins are fixed; the checks read the values as they are
        when they run): 0.2 ms a move less, measured in one process."""
        if self._key_checks[0] is not self.scene:
            self._key_checks = (self.scene, {})
        checks = self._key_checks[1]
        if key not in checks:
            checks[key] = validate.KeyChecks(self.scene, [key])
        return checks[key]

    def with_values(self):
        """A copy of the shown scene file with the controls' current values
        written in."""
        tree, params = self.tree.copy(), mi.traverse(self.scene)
        for key, control in self.controls().items():
            control.write(tree, key, params[key])
        return tree

    def switched(self, name: str, choice: str):
        """A copy of the shown scene file, current values written in, with the
        switch ``name`` set to ``choice``; ValueError names the allowed
        choices."""
        switches = self.switches()
        if name not in switches:
            raise ValueError(f"unknown switch '{name}'; the scene's switches: {', '.join(switches)}")
        if choice not in switches[name]["choices"]:
            raise ValueError(f"switch '{name}' must be one of {', '.join(switches[name]['choices'])}, "
                             f"got {str(choice)[:80]!r}")
        tree = self.with_values()
        tree.set_choice(*name.rsplit(".", 1), choice)
        return tree

    def load_checked(self, tree):
        """The scene of a scene file, with the checks of the command line and
        what its integrator refuses (vertex shading without meshes): a
        switch's and the split view's alike."""
        scene = tree.load()
        for plugin in [scene.integrator(), *scene.emitters(), *(shape.bsdf() for shape in scene.shapes())]:
            require(plugin)  # one that declares a protocol and lacks a piece is told, not skipped
        if provides(scene.integrator(), LabIntegrator):
            scene.integrator().check(scene)
        return scene

    def switch(self, name: str, choice: str) -> None:
        """Set a switch: the scene is loaded again, and the split view's with
        it; a refusal of either leaves everything as it was."""
        kept = (self.tree, self.scene, self._controls, self.term_integrators, self.split, self.split_tree,
                self.split_scene)
        tree = self.switched(name, choice)  # its refusals name the switch already
        try:
            self.tree, self.scene = tree, self.load_checked(tree)
            self._controls = None  # derived again when asked
            self.term_integrators = {}  # the integrator's options may have changed
            self.set_split(self.split)
        except (RuntimeError, ValueError) as error:
            (self.tree, self.scene, self._controls, self.term_integrators, self.split, self.split_tree,
             self.split_scene) = kept
            self.restart()
            raise ValueError(f"switch '{name}' = '{choice}': {error}") from None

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
            tree = self.switched(split["switch"], split["choice"])
            self.split_tree, self.split_scene = tree, self.load_checked(tree)
        else:
            self.split_tree = self.split_scene = None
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
            tree = self.tree if scene is self.scene else self.split_tree
            self.term_integrators[key] = tree.load_integrator(aovs=term)
        return self.term_integrators[key]

    def render_pass(self, scene, spp: int, seed: int):
        """The one place a frame is rendered, by the scene's frozen renderer
        (:class:`mitsuba_phong.frozen.FrozenRenderer`): the current
        view's RGB pixels."""
        integrator = None if self.view == "colour" else self.term_integrator(scene, self.view)
        if scene not in self.renderers:
            # one per scene (a reload records anew); those of scenes no longer shown go
            self.renderers = {s: r for s, r in self.renderers.items()
                              if s is self.scene or s is self.split_scene}
            self.renderers[scene] = frozen.FrozenRenderer()
        image = self.renderers[scene](scene, spp, seed, integrator)
        base_channels = scene.sensors()[0].film().base_channels_count()
        channels = image[..., :3] if integrator is None else image[..., base_channels:base_channels + 3]
        return 0.5 * (channels + 1.0) if self.view == "normal" else channels

    def advance(self) -> bytes | None:
        """Render the next pass (1 spp after a change, then doubling up to the
        scene's count, each a count the sampler takes) into the running mean; its frame as JPEG bytes, or None
        once the scene's count is reached."""
        if self.samples >= self.target_spp:
            return None
        spp = min(max(self.samples, 1), self.target_spp - self.samples)
        spp = samplers.of(self.scene.sensors()[0].sampler()).rounded(spp)  # as Mitsuba would, unwarned
        seed = samplers.pass_seed(0, self.samples)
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

    def saved_file(self):
        """The scene file of the current view: values written in (file names
        are absolute already), the term view's AOV asked of the integrator."""
        tree = self.with_values()
        if self.view != "colour":
            tree.set_integrator_property("string", "aovs", self.view)
        return tree

    def save(self) -> list[str]:
        """Write STEM_viewN.xml, the current view as a scene, and the EXR + PNG
        pair that ``mitsuba-phong render`` makes of it (seed 0, the scene's
        spp), into the output folder. Returns the paths written."""
        stem = os.path.splitext(os.path.basename(self.file.path))[0]
        number = 1
        while any(os.path.lexists(os.path.join(self.output, f"{stem}_view{number}{ext}"))
                  for ext in (".xml", ".exr", ".png")):
            number += 1
        path = os.path.join(self.output, f"{stem}_view{number}")
        tree = self.saved_file()
        text = tree.xml()
        scene = tree.load()  # the scene the file describes
        image = rendering.render(scene, seed=0)
        film = scene.sensors()[0].film()
        # the checks of `mitsuba-phong render`: bad pixels are written for inspection only
        pair = io.write_checked(image, path + ".exr", scene.integrator().aov_names(), io.pixel_format(film),
                                self.display)
        io.write_bytes(path + ".xml", text.encode())
        self.saved.append(path + ".xml")
        return [path + ".xml", *pair]

    def summary(self) -> str:
        """What was saved, for a closing line: every view's path up to two,
        else how many, where, and the first and last names."""
        if not self.saved:
            return "no view saved"
        if len(self.saved) <= 2:
            return (f"saved {len(self.saved)} view{'s' if len(self.saved) > 1 else ''} "
                    f"({', '.join(self.saved)}, each with its .exr and .png)")
        folders = {os.path.dirname(path) for path in self.saved}
        where = f"into {folders.pop()}" if len(folders) == 1 else f"into {len(folders)} folders"
        return (f"saved {len(self.saved)} views {where} ({os.path.basename(self.saved[0])} … "
                f"{os.path.basename(self.saved[-1])}, each with its .exr and .png)")
