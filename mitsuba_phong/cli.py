"""Command line: ``mitsuba-phong render SCENE.xml -o OUT.exr [options]``,
``mitsuba-phong sweep SCENE.xml --param P --values A,B,... -o DIR``,
``mitsuba-phong llvm`` (the libLLVM drjit will use).

Follows the ``mitsuba`` command's conventions (``-D name=value`` substitutes
``$name`` in the XML). Every error is one line on stderr and exit status 1.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import signal
import sys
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
    command.add_argument("scene", help="Mitsuba XML scene file")
    command.add_argument("--spp", type=int, help="samples per pixel (default: the scene's sampler)")
    command.add_argument("--seed", type=int, default=0,
                         help="sampler seed: the same seed gives the same image, bit for bit "
                              "(default: 0)")
    command.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE",
                         help="substitute $NAME in the scene file (repeatable)")
    command.add_argument("--variant",
                         help="Mitsuba variant (default: $MITSUBA_PHONG_VARIANT or llvm_ad_rgb)")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mitsuba-phong", description=__doc__.splitlines()[0])
    commands = p.add_subparsers(dest="command", required=True)
    r = commands.add_parser("render", help="render a Mitsuba XML scene to EXR and a PNG preview")
    add_scene_options(r)
    r.add_argument("-o", "--output", help="output EXR (default: SCENE name in the working folder)")
    r.add_argument("--pixel-centers", action="store_true",
                   help="one sample at each pixel centre, box filter (rasterizer parity)")
    w = commands.add_parser("sweep", help="render one scene for several values of a parameter, "
                                          "one EXR and PNG each and a contact sheet")
    add_scene_options(w)
    w.add_argument("--param", required=True,
                   help="traverse key, or a name that ends keys (shininess: every BSDF's)")
    w.add_argument("--values", required=True,
                   help="comma-separated numbers, e.g. 1,4,16,64, or vectors: '0 4 5,2 4 5'")
    w.add_argument("-o", "--output", default=".", help="output folder (default: the working folder)")
    g = commands.add_parser("gallery", help="render the lecture's figures into a folder, with a "
                                            "labelled contact sheet gallery.png")
    g.add_argument("output", help="output folder")
    g.add_argument("--res", type=int, default=256, help="image size in pixels (default: 256)")
    g.add_argument("--spp", type=int, default=16, help="samples per pixel (default: 16)")
    g.add_argument("--variant", help="Mitsuba variant (default: $MITSUBA_PHONG_VARIANT or llvm_ad_rgb)")
    commands.add_parser("llvm", help="print the libLLVM drjit will use, or what to install")
    return p


def check_scene(scene: str) -> None:
    if not os.path.isfile(scene):
        raise CLIError(f"scene file '{scene}' does not exist")
    if not os.access(scene, os.R_OK):
        raise CLIError(f"scene file '{scene}' is not readable")


def check_folder(folder: str) -> None:
    if not os.path.isdir(folder):
        raise CLIError(f"output folder '{folder}' does not exist")
    if not os.access(folder, os.W_OK):
        raise CLIError(f"output folder '{folder}' is not writable")


def check_output(output: str) -> None:
    if os.path.isdir(output):
        raise CLIError(f"output '{output}' is a folder; give a file name ending in .exr")
    if not output.endswith(".exr"):
        raise CLIError(f"output '{output}' must end in .exr (a PNG preview is written beside it)")
    check_folder(os.path.dirname(os.path.abspath(output)))


def check_scene_files(scene: str, defines: dict) -> None:
    """Refuse what Mitsuba's loaders misreport or crash on, read from the XML
    before Mitsuba loads it: a film width or height < 1 (a perspective sensor
    reports it as a bad field of view), a sample count < 1 (SIGFPE) and
    broken OBJ and PLY files (see scenes.check_mesh_file). Malformed XML is
    left to Mitsuba to report."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(scene).getroot()
    except ET.ParseError:
        return
    values = {e.get("name"): e.get("value", "") for e in root.iter("default")} | defines

    def value(element):
        return re.sub(r"\$(\w+)", lambda m: values.get(m[1], m[0]), element.get("value", ""))

    positive = {"film": ("width", "height", "crop_width", "crop_height"),
                "sampler": ("sample_count",)}
    for tag, names in positive.items():
        for element in root.iter(tag):
            for child in element.iter("integer"):
                if child.get("name") in names and re.fullmatch(r"-?\d+", value(child)) \
                        and int(value(child)) < 1:
                    raise CLIError(f"{scene}: the {tag}'s '{child.get('name')}' must be an "
                                   f"integer >= 1, got {value(child)}")
    from mitsuba_phong.scenes import check_mesh_file

    for shape in root.iter("shape"):
        for child in shape.findall("string[@name='filename']"):
            # Mitsuba resolves a relative name against the scene's folder
            path = os.path.join(os.path.dirname(scene), value(child))
            if shape.get("type") in ("obj", "ply") and os.path.isfile(path):
                try:
                    check_mesh_file(path)
                except ValueError as error:
                    raise CLIError(str(error)) from None


def init_variant(variant):
    """mitsuba_phong.init(variant), its errors as one-line CLIErrors."""
    import mitsuba_phong
    from mitsuba_phong.llvm import LLVMError
    try:
        return mitsuba_phong.init(variant)
    except (LLVMError, RuntimeError, ValueError) as error:
        raise CLIError(str(error).removeprefix("mitsuba_phong: ")) from None


def load_scene(args):
    """Check the shared options, set the variant, load and repair the scene."""
    check_scene(args.scene)
    if args.spp is not None and args.spp < 1:
        raise CLIError(f"--spp must be a positive integer, got {args.spp}")
    if not 0 <= args.seed < 2 ** 32:
        raise CLIError(f"--seed must be an integer from 0 to 2^32 - 1, got {args.seed}")
    defines = dict(parse_define(d) for d in args.defines)

    check_scene_files(args.scene, defines)

    mi = init_variant(args.variant)
    from mitsuba_phong.meshes import repair_normals
    from mitsuba_phong.scenes import check_faces

    with plugin_errors():
        scene = mi.load_file(args.scene, **defines)
        for shape in scene.shapes():
            params = mi.traverse(shape) if shape.is_mesh() else {}
            if "faces" in params:  # not a rectangle's: it has no face buffer
                # a shape without id: its file name, from its description
                name = shape.id() or re.search(r'name = "(.*)"', str(shape))[1]
                check_faces(params["faces"], shape.vertex_count(), name)
    for mesh, count in repair_normals(scene).items():
        print(f"mesh '{mesh}': replaced {count} zero or NaN vertex normals by their faces' normal")
    return mi, scene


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


def render_command(args) -> None:
    output = args.output or os.path.splitext(os.path.basename(args.scene))[0] + ".exr"
    check_output(output)
    mi, scene = load_scene(args)
    from mitsuba_phong import rendering

    pixel_format = "rgb"  # of --pixel-centers renders
    with plugin_errors():  # a film the EXR writer cannot name: refused before the render
        if not args.pixel_centers and scene.sensors():
            pixel_format = rendering.pixel_format(scene.sensors()[0].film())
    print(f"rendering {args.scene}", flush=True)
    with plugin_errors():
        image = rendering.render(scene, spp=args.spp, pixel_centers=args.pixel_centers,
                                 seed=args.seed, progress=True)
    aovs = [] if args.pixel_centers else scene.integrator().aov_names()
    write(rendering.write_images, image, output, aovs, pixel_format)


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
    mi, scene = load_scene(args)
    from mitsuba_phong import rendering
    from mitsuba_phong.sweep import contact_sheet, sweep

    stem = os.path.join(args.output, f"{os.path.splitext(os.path.basename(args.scene))[0]}_{args.param}")
    images = []
    with plugin_errors():
        try:
            pixel_format = rendering.pixel_format(scene.sensors()[0].film())
            frames = sweep(scene, args.param, values, spp=args.spp, seed=args.seed, progress=True)
            for name, (_, image) in zip(names, frames):
                write(rendering.write_images, image, f"{stem}_{name.replace(' ', '_')}.exr", (),
                      pixel_format)
                images.append(image)
        except ValueError as error:  # an unknown parameter name
            raise CLIError(str(error)) from None
    sheet = f"{stem}_sheet.png"
    write(contact_sheet, images, sheet, [f"{args.param} = {name}" for name in names])
    print(sheet)


def gallery_command(args) -> None:
    check_folder(os.path.abspath(args.output))
    if args.res < 1 or args.spp < 1:
        raise CLIError(f"--res and --spp must be positive integers, got {args.res} and {args.spp}")
    init_variant(args.variant)
    from mitsuba_phong.gallery import gallery

    with plugin_errors():
        write(lambda *_: gallery(args.output, args.res, args.spp), None, args.output)


def write(writer, *args) -> None:
    if _interrupted.is_set():
        raise KeyboardInterrupt
    try:
        paths = writer(*args)
    except OSError as error:
        raise CLIError(f"cannot write '{args[1]}': {error.strerror or error}") from None
    for path in paths or []:
        print(path)


def llvm_command(args) -> None:
    from mitsuba_phong.llvm import LLVMError, configure
    try:
        print(configure())
    except LLVMError as error:
        raise CLIError(str(error).removeprefix("mitsuba_phong: ")) from None


_interrupted = threading.Event()


def _on_sigint(signum, frame):
    # remember it: a Ctrl-C that lands while drjit runs a kernel may not come
    # back as KeyboardInterrupt, and then must still keep the outputs unwritten
    _interrupted.set()
    raise KeyboardInterrupt


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _on_sigint)
    try:
        {"render": render_command, "sweep": sweep_command, "gallery": gallery_command,
         "llvm": llvm_command}[args.command](args)
    except CLIError as error:
        print(f"mitsuba-phong: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("mitsuba-phong: interrupted; no output written", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
