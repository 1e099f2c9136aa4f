"""Command line: ``mitsuba-phong render SCENE.xml -o OUT.exr [options]``,
``mitsuba-phong llvm`` (the libLLVM drjit will use).

Follows the ``mitsuba`` command's conventions (``-D name=value`` substitutes
``$name`` in the XML). Every error is one line on stderr and exit status 1.
"""

from __future__ import annotations

import argparse
import os
import re
import sys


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


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mitsuba-phong", description=__doc__.splitlines()[0])
    commands = p.add_subparsers(dest="command", required=True)
    r = commands.add_parser("render", help="render a Mitsuba XML scene to EXR and a PNG preview")
    r.add_argument("scene", help="Mitsuba XML scene file")
    r.add_argument("-o", "--output", help="output EXR (default: SCENE name in the working folder)")
    r.add_argument("--spp", type=int, help="samples per pixel (default: the scene's sampler)")
    r.add_argument("--seed", type=int, default=0,
                   help="sampler seed: the same seed gives the same image, bit for bit (default: 0)")
    r.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE",
                   help="substitute $NAME in the scene file (repeatable)")
    r.add_argument("--variant", help="Mitsuba variant (default: $MITSUBA_PHONG_VARIANT or llvm_ad_rgb)")
    r.add_argument("--pixel-centers", action="store_true",
                   help="one sample at each pixel centre, box filter (rasterizer parity)")
    commands.add_parser("llvm", help="print the libLLVM drjit will use, or what to install")
    return p


def check_paths(scene: str, output: str) -> None:
    if not os.path.isfile(scene):
        raise CLIError(f"scene file '{scene}' does not exist")
    if not os.access(scene, os.R_OK):
        raise CLIError(f"scene file '{scene}' is not readable")
    if os.path.isdir(output):
        raise CLIError(f"output '{output}' is a folder; give a file name ending in .exr")
    if not output.endswith(".exr"):
        raise CLIError(f"output '{output}' must end in .exr (a PNG preview is written beside it)")
    folder = os.path.dirname(os.path.abspath(output))
    if not os.path.isdir(folder):
        raise CLIError(f"output folder '{folder}' does not exist")
    if not os.access(folder, os.W_OK):
        raise CLIError(f"output folder '{folder}' is not writable")


def render_command(args) -> None:
    output = args.output or os.path.splitext(os.path.basename(args.scene))[0] + ".exr"
    check_paths(args.scene, output)
    if args.spp is not None and args.spp < 1:
        raise CLIError(f"--spp must be a positive integer, got {args.spp}")
    if not 0 <= args.seed < 2 ** 32:
        raise CLIError(f"--seed must be an integer from 0 to 2^32 - 1, got {args.seed}")
    defines = dict(parse_define(d) for d in args.defines)

    import mitsuba_phong
    from mitsuba_phong.llvm import LLVMError
    try:
        mi = mitsuba_phong.init(args.variant)
    except (LLVMError, RuntimeError, ValueError) as error:
        raise CLIError(str(error).removeprefix("mitsuba_phong: ")) from None
    from mitsuba_phong import rendering

    from mitsuba_phong.meshes import repair_normals

    try:
        scene = mi.load_file(args.scene, **defines)
        for mesh, count in repair_normals(scene).items():
            print(f"mesh '{mesh}': replaced {count} zero or NaN vertex normals by their faces' normal")
        print(f"rendering {args.scene}", flush=True)
        image = rendering.render(scene, spp=args.spp, pixel_centers=args.pixel_centers,
                                 seed=args.seed)
    except (RuntimeError, ValueError) as error:
        cause = error.__cause__ or error  # errors raised inside a plugin during the render
        if isinstance(cause, KeyboardInterrupt):  # Ctrl-C while Mitsuba ran a Python plugin
            raise cause from None
        raise CLIError(one_line(str(cause))) from None
    try:
        paths = rendering.write_images(image, output)
    except OSError as error:
        raise CLIError(f"cannot write '{output}': {error.strerror or error}") from None
    for path in paths:
        print(path)


def llvm_command(args) -> None:
    from mitsuba_phong.llvm import LLVMError, configure
    try:
        print(configure())
    except LLVMError as error:
        raise CLIError(str(error).removeprefix("mitsuba_phong: ")) from None


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        {"render": render_command, "llvm": llvm_command}[args.command](args)
    except CLIError as error:
        print(f"mitsuba-phong: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("mitsuba-phong: interrupted; no output written", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
