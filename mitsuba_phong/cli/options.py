"""The option groups the commands share (each a parent parser: a command
names the groups it takes) and what their values mean before a scene
loads: --spp and --seed checked, -D split into names and values (the scene
layer checks them), --spp rounded for the sampler."""

from __future__ import annotations

import argparse

from .errors import CLIError
from .outputs import note


def lab_options() -> argparse.ArgumentParser:
    """--variant and --models: every command that uses the plugins."""
    options = argparse.ArgumentParser(add_help=False)
    options.add_argument("--variant", help="Mitsuba variant (default: $MITSUBA_PHONG_VARIANT or llvm_ad_rgb)")
    options.add_argument("--models", action="append", default=[], metavar="FILE.py|MODULE",
                         help="a Python file or module that registers shading models "
                              "(register_model), before the scene loads (repeatable)")
    return options


def scene_options() -> argparse.ArgumentParser:
    """SCENE, -D and --model: every command that loads a scene."""
    options = argparse.ArgumentParser(add_help=False)
    options.add_argument("scene", help="Mitsuba XML scene file, or the name of a bundled scene "
                                       "(see `mitsuba-phong scenes`)")
    options.add_argument("-D", dest="defines", action="append", default=[], metavar="NAME=VALUE",
                         help="substitute $NAME in the scene file (repeatable; res=N scales the "
                              "whole image of a bundled scene)")
    options.add_argument("--model", help="put this shading model on every BSDF of the scene "
                                         "(see `mitsuba-phong models`)")
    return options


def sampling_options() -> argparse.ArgumentParser:
    """--spp, --sampler and --seed: every command that renders a scene file."""
    from mitsuba_phong.samplers import SAMPLERS

    options = argparse.ArgumentParser(add_help=False)
    options.add_argument("--spp", type=int, help="samples per pixel (default: the scene's sampler's; "
                                                 "rounded up to a count the sampler takes)")
    options.add_argument("--sampler", choices=list(SAMPLERS),
                         help="put this Mitsuba sampler in the scene's sensors (default: the scene's)")
    options.add_argument("--seed", type=int, default=0,
                         help="sampler seed: the same seed gives the same image, bit for bit "
                              "(renders split by time, passes of over 2^20 samples and 0.5 s: up to noise; "
                              "default: 0)")
    return options


def display_option(name: str):
    """The display transform named by --display (argparse's type)."""
    from mitsuba_phong.display import named

    try:
        return named(name)
    except ValueError as error:  # argparse shows only this kind's message
        raise argparse.ArgumentTypeError(str(error)) from None


def display_options() -> argparse.ArgumentParser:
    from mitsuba_phong.display import DISPLAYS, SRGB

    options = argparse.ArgumentParser(add_help=False)
    options.add_argument("--display", type=display_option, default=SRGB.name,
                         metavar="{" + ",".join(DISPLAYS) + "}",
                         help="how the PNG previews are made 8-bit: srgb, the sRGB encoding a "
                              "viewer expects, or shader, the value itself as the lecture's GL "
                              "shader writes it (default: srgb; the EXR stays linear)")
    return options


def check_sampling(args) -> None:
    """--spp and --seed through the library's gate, before anything loads."""
    from mitsuba_phong.arguments import check_sample_count, check_seed

    try:
        if args.spp is not None:
            check_sample_count(args.spp, "--spp")
        check_seed(args.seed, "--seed")
    except ValueError as error:
        raise CLIError(str(error)) from None


def sample_count(args, loaded) -> int | None:
    """--spp rounded up to a count the scene's sampler takes, saying so."""
    from mitsuba_phong import samplers

    if args.spp is None or not loaded.sensors():
        return args.spp
    kind = samplers.of(loaded.sensors()[0].sampler())
    if kind.note(args.spp):
        note(f"note: {kind.note(args.spp)}")
    return kind.rounded(args.spp)


def defines_of(args) -> dict[str, str]:
    """The -D values, name -> value: each split at its first '='. What a
    name and a value may be is the scene layer's rule, the same from Python
    (:class:`mitsuba_phong.scene.SceneFile`)."""
    defines = {}
    for text in args.defines:
        name, sep, value = text.partition("=")
        if not sep:
            raise CLIError(f"-D expects name=value, got '{text}'")
        defines[name] = value
    return defines
