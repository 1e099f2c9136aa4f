"""Command line: ``mitsuba-phong render SCENE [-o OUT.exr] [options]``,
``mitsuba-phong sweep SCENE --param P --values A,B,... -o DIR``,
``mitsuba-phong gallery DIR``, ``mitsuba-phong scenes`` (the bundled scenes),
``mitsuba-phong models`` (the registered shading models, with what they
declare), ``mitsuba-phong llvm`` (the libLLVM drjit will use). SCENE is a
scene file or, where no such file exists, a bundled scene's name.

Follows the ``mitsuba`` command's conventions (``-D name=value`` substitutes
``$name`` in the XML; the image is written beside the scene file). Output
folders that do not exist are created. Every error is one line on stderr and
exit status 1; a usage error (an unknown option) is exit status 2.
Ctrl-C, SIGTERM and SIGHUP, at any moment from the start of ``main`` (so
while mitsuba and drjit load too), remove temporary files and end with one
line saying what was written, exit status 128 + the signal's number (130 for
Ctrl-C).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import signal
import sys
import tempfile
import threading


class CLIError(Exception):
    """A user error, printed as one line."""


def one_line(message: str) -> str:
    """Mitsuba's multi-line error text as one readable line: no "[file.cpp:N]"
    tags, no embedded Python traceback, list items joined with '; '."""
    message = re.sub(r"\[[\w.]+\.(?:cpp|h):\d+\]\s*", "", message)
    message = re.sub(r"Traceback \(most recent call last\):.*?\n(?=\w)", "", message, flags=re.S)
    lines = [line.strip().lstrip("- ").strip() for line in message.splitlines()]
    return "; ".join(line for line in lines if line).replace(":;", ":")


def parse_define(text: str) -> tuple[str, str]:
    name, sep, value = text.partition("=")
    if not sep or not re.fullmatch(r"[A-Za-z_]\w*", name):
        raise CLIError(f"-D expects name=value, got '{text}'")
    return name, value


def add_scene_options(command) -> None:
    command.add_argument("scene", help="Mitsuba XML scene file, or the name of a bundled scene "
                                       "(see `mitsuba-phong scenes`)")
    command.add_argument("--spp", type=int, help="samples per pixel (default: the scene's sampler)")
    command.add_argument("--seed", type=int, default=0,
                         help="sampler seed: the same seed gives the same image, bit for bit "
                              "(renders split by time, passes over 0.5 s: up to noise; "
                              "default: 0)")
    command.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE",
                         help="substitute $NAME in the scene file (repeatable)")
    command.add_argument("--variant",
                         help="Mitsuba variant (default: $MITSUBA_PHONG_VARIANT or llvm_ad_rgb)")


def display_option(name: str):
    """The display transform named by --display (argparse's type)."""
    from mitsuba_phong.display import named

    try:
        return named(name)
    except ValueError as error:  # argparse shows only this kind's message
        raise argparse.ArgumentTypeError(str(error)) from None


def add_display_option(command) -> None:
    from mitsuba_phong.display import DISPLAYS, SRGB

    command.add_argument("--display", type=display_option, default=SRGB.name,
                         metavar="{" + ",".join(DISPLAYS) + "}",
                         help="how the PNG previews are made 8-bit: srgb, the sRGB encoding a "
                              "viewer expects, or shader, the value itself as the lecture's GL "
                              "shader writes it (default: srgb; the EXR stays linear)")


def parser() -> argparse.ArgumentParser:
    from mitsuba_phong import __version__

    p = argparse.ArgumentParser(
        prog="mitsuba-phong",
        description="The classic course lighting model (two-tone ambient, Lambert, Phong) as "
                    "Mitsuba 3 plugins: render scenes, sweep a parameter, draw the lecture's "
                    "figures, list the bundled scenes and the shading models.",
        epilog="exit status: 0 success, 1 error, 2 usage, 130 interrupted (128 + the signal)")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = p.add_subparsers(dest="command", required=True)
    r = commands.add_parser("render", help="render a Mitsuba XML scene to EXR and a PNG preview")
    add_scene_options(r)
    r.add_argument("-o", "--output", help="output EXR (default: SCENE.exr beside the scene file; "
                                          "a bundled scene's in the working folder)")
    r.add_argument("--pixel-centers", action="store_true",
                   help="one sample at each pixel centre, box filter (rasterizer parity)")
    add_display_option(r)
    w = commands.add_parser("sweep", help="render one scene for several values of a parameter, "
                                          "one EXR and PNG each and a contact sheet")
    add_scene_options(w)
    w.add_argument("--param", required=True,
                   help="traverse key, or a name that ends keys (shininess: every BSDF's)")
    w.add_argument("--values", required=True,
                   help="comma-separated numbers, e.g. 1,4,16,64, or vectors: '0 4 5,2 4 5'")
    w.add_argument("-o", "--output", default=".", help="output folder (default: the working folder)")
    add_display_option(w)
    g = commands.add_parser("gallery", help="render the lecture's figures into a folder, with a "
                                            "labelled contact sheet gallery.png")
    g.add_argument("output", help="output folder")
    g.add_argument("--res", type=int, default=256, help="image size in pixels (default: 256)")
    g.add_argument("--spp", type=int, default=16, help="samples per pixel (default: 16)")
    add_display_option(g)
    g.add_argument("--variant", help="Mitsuba variant (default: $MITSUBA_PHONG_VARIANT or llvm_ad_rgb)")
    commands.add_parser("scenes", help="list the bundled scenes, which SCENE may name")
    m = commands.add_parser("models", help="list the registered shading models (built-in and "
                                           "installed packages'): parameters, defaults, bounds, "
                                           "options, components, claims")
    m.add_argument("--variant", help="Mitsuba variant (default: $MITSUBA_PHONG_VARIANT or llvm_ad_rgb)")
    commands.add_parser("llvm", help="print the libLLVM drjit will use, or what to install")
    v = commands.add_parser("view", help="show a scene live in the browser: its parameters as "
                                         "controls, switches, term views, a split view, save")
    v.add_argument("scene", help="Mitsuba XML scene file, or the name of a bundled scene")
    v.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE",
                   help="substitute $NAME in the scene file (repeatable)")
    v.add_argument("--variant", help="Mitsuba variant (default: $MITSUBA_PHONG_VARIANT or llvm_ad_rgb)")
    v.add_argument("--port", type=int, default=8000, help="port to listen on (0: a free one; default: 8000)")
    v.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default: 127.0.0.1, this machine only)")
    v.add_argument("--no-browser", action="store_true", help="print the URL without opening a browser")
    v.add_argument("-o", "--output", default=".",
                   help="folder that Save writes into (default: the working folder)")
    add_display_option(v)
    v.set_defaults(spp=None, seed=0)
    return p


def resolve_scene(args) -> None:
    """``args.scene``: a scene file, or a bundled scene's name (its file)."""
    from mitsuba_phong import bundled

    try:
        args.scene = bundled.resolve(args.scene)
    except ValueError as error:
        raise CLIError(str(error)) from None
    if not os.path.isfile(args.scene):
        raise CLIError(f"scene '{args.scene}' is not a file")
    if not os.access(args.scene, os.R_OK):
        raise CLIError(f"scene file '{args.scene}' is not readable")


def check_folder(folder: str) -> None:
    """A folder the command may write into: one that exists and is writable,
    or one that :func:`make_folder` can create (its nearest existing parent a
    writable folder)."""
    existing = os.path.abspath(folder)
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise CLIError(f"output folder '{folder}': '{existing}' is a file, not a folder")
    not_writable = f"output folder '{folder}' is not writable" + (
        f" ('{existing}' is not)" if existing != os.path.abspath(folder) else "")
    if not os.access(existing, os.W_OK):
        raise CLIError(not_writable)
    try:  # a file made and removed there: permissions alone miss /proc, read-only mounts
        fd, probe = tempfile.mkstemp(prefix=".mitsuba-phong.", dir=existing)
        os.close(fd)
        os.unlink(probe)
    except OSError as error:
        raise CLIError(f"{not_writable}: {error.strerror or error}") from None


def make_folder(folder: str) -> None:
    """Create the output folder (and its parents) once the inputs are checked."""
    try:
        os.makedirs(folder or ".", exist_ok=True)
    except OSError as error:
        raise CLIError(f"cannot create the output folder '{folder}': "
                       f"{error.strerror or error}") from None


def check_output(output: str) -> None:
    if os.path.isdir(output):
        raise CLIError(f"output '{output}' is a folder; give a file name ending in .exr")
    if not output.endswith(".exr"):
        raise CLIError(f"output '{output}' must end in .exr (a PNG preview is written beside it)")
    check_folder(os.path.dirname(output) or ".")


def read_scene_xml(path: str, params: dict[str, str]):
    """The root element of a scene file with ``$name`` substituted from
    ``params`` (``-D`` values), to which its ``<default>``s are added; None for
    malformed XML (left to Mitsuba to report)."""
    import xml.etree.ElementTree as ElementTree

    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, OSError):
        return None
    for default in root.iter("default"):
        params.setdefault(default.get("name"), default.get("value", ""))
    for element in root.iter():
        for key, text in element.attrib.items():
            element.set(key, re.sub(r"\$(\w+)", lambda m: params.get(m[1], m[0]), text))
    return root


def scene_inputs(scene: str, defines: dict[str, str]) -> list[str]:
    """The files a scene file reads: itself, its ``<include>``s (recursively)
    and every file a ``filename`` names (meshes, bitmaps, spectra), ``$name``
    substituted from ``defines`` and the ``<default>``s. A relative name
    counts in each folder Mitsuba may resolve it in (the naming file's, the
    scene's, the working folder) where such a file exists."""
    scene = os.path.abspath(scene)
    params, inputs, pending = dict(defines), [], [scene]
    while pending:
        path = pending.pop()
        if path in inputs:
            continue
        inputs.append(path)
        root = read_scene_xml(path, params)
        if root is None:
            continue  # Mitsuba has read it; its references go unchecked
        for element in root.iter():
            name = element.get("filename") or (
                element.get("value") if element.get("name") == "filename" else None)
            if not name:
                continue
            for folder in dict.fromkeys([os.path.dirname(path), os.path.dirname(scene), os.getcwd()]):
                candidate = os.path.join(folder, name)
                if os.path.isfile(candidate):
                    pending.append(candidate)
    return inputs


def check_not_inputs(outputs, inputs) -> None:
    """Refuse, before rendering, an output that is (the same file as) an input."""
    for output in outputs:
        for source in inputs:
            if os.path.exists(output) and os.path.samefile(output, source):
                raise CLIError(f"output '{output}' would overwrite '{source}', an input of the "
                               f"render; choose another output name")


def _identity(path: str):
    """What tells a file at ``path`` from the one a rename puts there."""
    try:
        status = os.stat(path)
    except OSError:
        return None
    return status.st_dev, status.st_ino, status.st_mtime_ns


class Outputs:
    """A command's output files, to say which were written when a signal
    ends it: those that are new files since the command started (a signal
    can land right after a rename, before the writer returns)."""

    def __init__(self, exrs, unit: str, sheet: str | None = None):
        self.exrs, self.unit, self.sheet = list(exrs), unit, sheet
        self.before = {path: _identity(path) for path in [*self.exrs, sheet] if path}

    def _written(self, path) -> bool:
        return _identity(path) != self.before[path]

    def summary(self) -> str:
        written = [path for path in self.exrs if self._written(path)]
        if not written:
            return "no output written"
        listed = ", ".join(written) if len(written) <= 2 else f"{written[0]} … {written[-1]}"
        text = (f"wrote {len(written)} of {len(self.exrs)} {self.unit} ({listed}, "
                f"{'each ' if len(written) > 1 else ''}with its .png preview)")
        if self.sheet:
            text += (f"; and the contact sheet {self.sheet}" if self._written(self.sheet)
                     else f"; the contact sheet {self.sheet} was not written")
        return text


class Saves:
    """The viewer's saves, for the line a signal ends it with."""

    def __init__(self, session):
        self.session = session

    def summary(self) -> str:
        saved = self.session.saved
        if not saved:
            return "no view saved"
        return (f"saved {len(saved)} view{'s' if len(saved) > 1 else ''} "
                f"({', '.join(saved)}, each with its .exr and .png)")


def check_scene_files(scene: str, defines: dict) -> None:
    """Refuse what Mitsuba's loaders misreport or crash on, read from the XML
    before Mitsuba loads it: a film width or height < 1 (a perspective sensor
    reports it as a bad field of view), a sample count < 1 (SIGFPE) and
    broken OBJ and PLY files (see meshes.check_mesh_file)."""
    from mitsuba_phong import validate
    from mitsuba_phong.meshes import check_mesh_file

    root = read_scene_xml(scene, dict(defines))
    if root is None:
        return
    counts = {"film": ("width", "height", "crop_width", "crop_height"), "sampler": ("sample_count",)}
    try:
        for tag, names in counts.items():
            for element in root.iter(tag):
                for child in element.iter("integer"):
                    if child.get("name") in names and re.fullmatch(r"-?\d+", child.get("value", "")):
                        validate.COUNT.check(f"{scene}: the {tag}", child.get("name"),
                                             int(child.get("value")))
        for shape in root.iter("shape"):
            for child in shape.findall("string[@name='filename']"):
                # Mitsuba resolves a relative name against the scene's folder
                path = os.path.join(os.path.dirname(scene), child.get("value", ""))
                if shape.get("type") in ("obj", "ply") and os.path.isfile(path):
                    check_mesh_file(path)
    except ValueError as error:
        raise CLIError(str(error)) from None


def init_variant(variant):
    """mitsuba_phong.init(variant), its errors as one-line CLIErrors (also an
    installed package's broken model entry point: a module that fails to
    import, or a class that is no ShadingModel)."""
    import mitsuba_phong
    from mitsuba_phong.llvm import LLVMError
    try:
        return mitsuba_phong.init(variant)
    except (LLVMError, RuntimeError, ValueError, ImportError) as error:
        raise CLIError(one_line(str(error).removeprefix("mitsuba_phong: "))) from None
    except TypeError as error:
        if not str(error).startswith("register_model:"):
            raise
        raise CLIError(f"a model entry point (group mitsuba_phong.models) was refused: "
                       f"{one_line(str(error))}") from None


def prepare_scene(args):
    """Check the shared options and the scene file, set the variant; returns
    (mitsuba, the ``-D`` values)."""
    resolve_scene(args)
    if args.spp is not None and args.spp < 1:
        raise CLIError(f"--spp must be a positive integer, got {args.spp}")
    if not 0 <= args.seed < 2 ** 32:
        raise CLIError(f"--seed must be an integer from 0 to 2^32 - 1, got {args.seed}")
    defines = dict(parse_define(d) for d in args.defines)
    mi = init_variant(args.variant)  # first: it refuses a libLLVM that would abort
    check_scene_files(args.scene, defines)
    return mi, defines


def check_loaded(scene) -> dict:
    """What a loaded scene must pass, whichever integrator renders it (also the
    viewer's): Mitsuba's own plugins' values and every mesh's face indices;
    then broken vertex normals are repaired. Returns {mesh: normals replaced}."""
    import mitsuba as mi

    from mitsuba_phong import validate
    from mitsuba_phong.meshes import check_faces, repair_normals

    validate.check_scene(scene)
    for shape in scene.shapes():
        params = mi.traverse(shape) if shape.is_mesh() else {}
        if "faces" in params:  # not a rectangle's: it has no face buffer
            # a shape without id: its file name, from its description
            name = shape.id() or re.search(r'name = "(.*)"', str(shape))[1]
            check_faces(params["faces"], shape.vertex_count(), name)
    return repair_normals(scene)


def load_scene(args):
    """Check the shared options, set the variant, load, check and repair the scene."""
    mi, defines = prepare_scene(args)
    with plugin_errors():
        scene = mi.load_file(args.scene, **defines)
        repaired = check_loaded(scene)
    for mesh, count in repaired.items():
        print(f"mesh '{mesh}': replaced {count} zero or NaN vertex normals by their faces' normal")
    return mi, scene, scene_inputs(args.scene, defines)


@contextlib.contextmanager
def plugin_errors():
    """Mitsuba's and the plugins' errors as one-line CLIErrors."""
    try:
        yield
    except (RuntimeError, ValueError) as error:
        cause = error.__cause__ or error  # errors raised inside a plugin during the render
        if isinstance(cause, KeyboardInterrupt):  # Ctrl-C while Mitsuba ran a Python plugin
            raise cause from None
        raise CLIError(one_line(str(cause))) from None


def default_output(scene: str) -> str:
    """SCENE.exr beside the scene file, as Mitsuba's ``mitsuba`` writes it; a
    bundled scene's in the working folder (not inside the installed package)."""
    from mitsuba_phong import bundled

    output = os.path.splitext(scene)[0] + ".exr"
    if os.path.realpath(os.path.dirname(scene)) == os.path.realpath(bundled.SCENES):
        return os.path.basename(output)
    return output


def render_command(args) -> None:
    resolve_scene(args)
    output = args.output or default_output(args.scene)
    check_output(output)
    mi, scene, inputs = load_scene(args)
    from mitsuba_phong import io, rendering

    check_not_inputs(outputs_of(output), inputs)
    make_folder(os.path.dirname(output))
    global _outputs
    _outputs = Outputs([output], "image")

    pixel_format = "rgb"  # of --pixel-centers renders
    with plugin_errors():  # a film the EXR writer cannot name: refused before the render
        if not args.pixel_centers and scene.sensors():
            pixel_format = io.pixel_format(scene.sensors()[0].film())
    print(f"rendering {args.scene}", flush=True)
    with plugin_errors():
        image = rendering.render(scene, spp=args.spp, pixel_centers=args.pixel_centers,
                                 seed=args.seed, progress=True)
    aovs = [] if args.pixel_centers else scene.integrator().aov_names()
    write_finite(image, output, aovs, pixel_format, display=args.display)


def nonfinite_path(output: str) -> str:
    """Where :func:`write_finite` puts a render with NaN or infinite pixels."""
    return os.path.splitext(output)[0] + ".nonfinite.exr"


def outputs_of(output: str) -> list[str]:
    """Every file a render to ``output`` may write: the EXR and its preview,
    or the pair for inspection of a non-finite render."""
    from mitsuba_phong import io

    return [path for exr in (output, nonfinite_path(output)) for path in (exr, io.preview_path(exr))]


def write_finite(image, output: str, aovs=(), pixel_format: str = "rgb", *, display) -> None:
    """Write the EXR/PNG pair of a render at ``output``, the PNG by the display
    transform ``display`` — unless a pixel is NaN or infinite: then the pair
    goes to ``STEM.nonfinite.exr`` for inspection, ``output`` is left as it
    was, and a CLIError says how many pixels are bad and where the first one
    is."""
    import numpy as np

    from mitsuba_phong import io

    bad = ~np.all(np.isfinite(np.asarray(image)), axis=-1)
    if not bad.any():
        write(io.write_images, image, output, aovs, pixel_format, display)
        return
    inspect = nonfinite_path(output)
    write(io.write_images, image, inspect, aovs, pixel_format, display)
    y, x = np.argwhere(bad)[0]
    raise CLIError(f"{int(bad.sum())} of {bad.size} pixels are not finite (NaN or infinite), the "
                   f"first at x={x}, y={y}; written to {inspect} for inspection, {output} left as it was")


def sweep_command(args) -> None:
    check_folder(os.path.abspath(args.output))
    try:  # "1,4,16" or vectors "0 4 5,1 4 5"
        values = [[float(x) for x in v.split()] for v in args.values.split(",")]
    except ValueError:
        raise CLIError(f"--values expects comma-separated numbers (or space-separated vectors), "
                       f"got '{args.values}'") from None
    values = [v[0] if len(v) == 1 else v for v in values]
    names = [" ".join(f"{x:.10g}" for x in (v if isinstance(v, list) else [v])) for v in values]
    if len(set(names)) != len(names) or not all(names):
        raise CLIError(f"--values must be distinct and non-empty, got '{args.values}'")
    mi, scene, inputs = load_scene(args)
    from mitsuba_phong import io
    from mitsuba_phong.sweep import sweep

    stem = os.path.join(args.output, f"{os.path.splitext(os.path.basename(args.scene))[0]}_{args.param}")
    exrs = [f"{stem}_{name.replace(' ', '_')}.exr" for name in names]
    sheet = f"{stem}_sheet.png"
    check_not_inputs([*(path for exr in exrs for path in outputs_of(exr)), sheet], inputs)
    make_folder(args.output)
    global _outputs
    _outputs = Outputs(exrs, "frames", sheet)
    images = []
    with plugin_errors():
        try:
            pixel_format = io.pixel_format(scene.sensors()[0].film())
            # closing: on an error or a signal, the scene's values come back and
            # the progress bar ends its line before the message
            with contextlib.closing(sweep(scene, args.param, values, spp=args.spp, seed=args.seed,
                                          progress=True)) as frames:
                # frames first: zip then asks the sweep for one more, which ends
                # it there (its progress at n/n, the scene's values back)
                for (_, image), exr in zip(frames, exrs):
                    write_finite(image, exr, (), pixel_format, display=args.display)
                    images.append(image)
        except ValueError as error:  # an unknown parameter name
            raise CLIError(str(error)) from None
    write(lambda *a: io.contact_sheet(*a, display=args.display), images, sheet,
          [f"{args.param} = {name}" for name in names])
    print(sheet)


def gallery_command(args) -> None:
    check_folder(os.path.abspath(args.output))
    if args.res < 1 or args.spp < 1:
        raise CLIError(f"--res and --spp must be positive integers, got {args.res} and {args.spp}")
    init_variant(args.variant)
    from mitsuba_phong import io
    from mitsuba_phong.bundled import scene_path
    from mitsuba_phong.gallery import figures, gallery

    exrs = [os.path.join(args.output, f"{stem}.exr") for _, stem, _ in figures(args.res)]
    sheet = os.path.join(args.output, "gallery.png")
    check_not_inputs([*exrs, *map(io.preview_path, exrs), sheet],
                     scene_inputs(scene_path("ambient"), {}))
    make_folder(args.output)
    global _outputs
    _outputs = Outputs(exrs, "figures", sheet)
    with plugin_errors():
        write(lambda *_: gallery(args.output, args.res, args.spp, display=args.display), None,
              args.output)


def write(writer, *args) -> None:
    """``writer(*args)`` (``args[1]``: the path), unless a signal came (drjit
    may have swallowed its KeyboardInterrupt); OSErrors as one line."""
    if _signals_caught:
        raise KeyboardInterrupt
    try:
        paths = writer(*args)
    except OSError as error:
        raise CLIError(f"cannot write '{error.filename or args[1]}': "
                       f"{error.strerror or error}") from None
    for path in paths or []:
        print(path)


def _number(x) -> str:
    return f"{x:g}"


def _default(value) -> str:
    if isinstance(value, (int, float)):
        return _number(value)
    return "(" + ", ".join(_number(x) for x in value) + ")"


def _bounds(model, key) -> str:
    import math

    from mitsuba_phong.models.base import bounds_of

    low, high = bounds_of(model, key)
    if not (math.isfinite(low) or math.isfinite(high)):
        text = "any finite value"
    else:
        text = f"[{_number(low)}, {_number(high)}]"
    return text if isinstance(model.parameters[key], (int, float)) else f"each channel {text}"


def claim(model, attribute: str) -> str:
    """Whether ``model`` claims ``attribute`` (energy_conserving, reciprocal):
    "yes", "no", "with OPTION=CHOICE[|CHOICE]" where one option decides it
    (the instances of every combination of options are asked: CoursePhong
    sets its claims from its normalization), or "depends on the options"."""
    import itertools

    keys = list(model.options)
    combinations = list(itertools.islice(
        itertools.product(*(model.options[k] for k in keys)), 4096))
    claims = {}
    try:
        for values in combinations:
            claims[values] = bool(getattr(model(**dict(zip(keys, values))), attribute))
    except Exception:  # a constructor that wants more than its options: the class's claim
        return "yes" if getattr(model, attribute) else "no"
    if all(claims.values()):
        return "yes"
    if not any(claims.values()):
        return "no"
    for index, key in enumerate(keys):
        decided = {}
        for values, holds in claims.items():
            decided.setdefault(values[index], set()).add(holds)
        if all(len(v) == 1 for v in decided.values()):
            choices = [c for c in model.options[key] if decided.get(c) == {True}]
            return f"with {key}={'|'.join(choices)}"
    return "depends on the options"


def model_source(name: str, model) -> str:
    """"built-in", or the installed package's entry point that registered it."""
    from importlib.metadata import entry_points

    from mitsuba_phong.models.base import ENTRY_POINT_GROUP

    for entry in entry_points(group=ENTRY_POINT_GROUP):
        if entry.name == name and f"{model.__module__}:{model.__qualname__}" == \
                entry.value.replace(" ", ""):
            distribution = entry.dist.name if getattr(entry, "dist", None) else "a package"
            return f"entry point of {distribution} ({entry.value})"
    if model.__module__.split(".")[0] == "mitsuba_phong":
        return f"built-in ({model.__module__}:{model.__qualname__})"
    return f"registered by {model.__module__}:{model.__qualname__}"


def table(rows, indent: str = "  ") -> list[str]:
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return [(indent + "  ".join(cell.ljust(w) for cell, w in zip(row, widths))).rstrip()
            for row in rows]


def models_listing() -> str:
    """The text ``mitsuba-phong models`` prints: for each registered model its
    source, components, claims, and tables of its parameters and options."""
    from mitsuba_phong.models import MODELS

    lines = ["Every model also takes diffuse_reflectance (default 0.5) and specular_reflectance "
             "(default 1), colours or textures; parameters take a value or a texture.", ""]
    for name in sorted(MODELS):
        model = MODELS[name]
        lines.append(f"{name}: {model_source(name, model)}")
        lines += table([["components:", ", ".join(model.components())],
                        ["energy conserving:", claim(model, "energy_conserving")],
                        ["reciprocal:", claim(model, "reciprocal")]])
        if model.parameters:
            lines += table([["parameter", "default", "bounds"]] +
                           [[key, _default(default), _bounds(model, key)]
                            for key, default in model.parameters.items()])
        else:
            lines.append("  parameters: none")
        if model.options:
            lines += table([["option", "choices (the first is the default)"]] +
                           [[key, ", ".join(choices)] for key, choices in model.options.items()])
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def view_command(args) -> None:
    import asyncio
    import importlib.util
    import webbrowser

    if importlib.util.find_spec("aiohttp") is None:
        raise CLIError("the viewer needs aiohttp; install it with pip install 'mitsuba-phong[view]'")
    if not 0 <= args.port < 65536:
        raise CLIError(f"--port must be from 0 (a free port) to 65535, got {args.port}")
    check_folder(os.path.abspath(args.output))
    _, defines = prepare_scene(args)  # the checks of the other commands
    from mitsuba_phong.viewer.server import Viewer, serve
    from mitsuba_phong.viewer.session import Session

    with plugin_errors():  # the session loads and checks the scene
        session = Session(args.scene, defines, args.display, args.output)
    make_folder(args.output)

    global _outputs
    _outputs = Saves(session)

    def ready(url):
        print(url, flush=True)
        if not args.no_browser:
            webbrowser.open(url)

    try:
        asyncio.run(serve(Viewer(session, args.host), args.port, ready))
    except OSError as error:
        raise CLIError(f"cannot listen on {args.host}:{args.port}: {error.strerror or error}") from None


def scenes_command(args) -> None:
    from mitsuba_phong import bundled

    rows = [(name, bundled.describe(name)) for name in bundled.names()]
    sys.stdout.write("\n".join(table(rows, indent="")) + "\n")
    print(f"(in {bundled.SCENES}; e.g. mitsuba-phong render sphere)")


def models_command(args) -> None:
    init_variant(args.variant)  # registers the installed packages' models too
    sys.stdout.write(models_listing())


def llvm_command(args) -> None:
    from mitsuba_phong.llvm import LLVMError, configure, find_libllvm
    try:  # none configured: find_libllvm() says what it found and what to install
        print(configure() or find_libllvm())
    except LLVMError as error:
        raise CLIError(str(error).removeprefix("mitsuba_phong: ")) from None


#: The signals that end a command as Ctrl-C does.
INTERRUPTS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: The signals that came, in order. Remembered: one that lands while drjit
#: runs a kernel or a module initializes may come back as another error, or
#: none, and must still end the command with the outputs unwritten.
_signals_caught: list[int] = []
#: The running command's outputs, once known.
_outputs: Outputs | None = None


def _on_signal(signum, frame):
    _signals_caught.append(signum)
    raise KeyboardInterrupt


def _interrupted() -> int:
    signum = _signals_caught[0] if _signals_caught else signal.SIGINT
    by = "" if signum == signal.SIGINT else f" by {signal.Signals(signum).name}"
    summary = _outputs.summary() if _outputs else "no output written"
    print(f"mitsuba-phong: interrupted{by}; {summary}", file=sys.stderr)
    return 128 + signum


def main(argv=None) -> int:
    """Run one command; returns the exit status."""
    global _outputs
    _signals_caught.clear()
    _outputs = None
    if threading.current_thread() is threading.main_thread():
        # first: a signal while mitsuba and drjit load must not print a traceback
        for signum in INTERRUPTS:
            signal.signal(signum, _on_signal)
    try:
        args = parser().parse_args(argv)
        {"render": render_command, "sweep": sweep_command, "gallery": gallery_command,
         "scenes": scenes_command,
         "models": models_command, "llvm": llvm_command, "view": view_command}[args.command](args)
    except KeyboardInterrupt:
        return _interrupted()
    except CLIError as error:
        if _signals_caught:
            return _interrupted()
        print(f"mitsuba-phong: error: {error}", file=sys.stderr)
        return 1
    except Exception:
        if _signals_caught:  # a signal surfaced as another error
            return _interrupted()
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
