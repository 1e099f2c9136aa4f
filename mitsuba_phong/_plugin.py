"""Helpers shared by the plugin modules: property validation and the variant guard."""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi
import numpy as np


def require_variant(module_name: str) -> None:
    """Plugin classes derive from variant classes (mi.BSDF, ...): refuse to
    define them before a variant is set, with the call that fixes it."""
    if mi.variant() is None:
        raise ImportError(f"{module_name}: no Mitsuba variant is set; call "
                          f"mitsuba_phong.init() (or mi.set_variant(...) then "
                          f"mitsuba_phong.register()) first")


def check_choice(plugin: str, props: mi.Properties, key: str, choices: tuple[str, ...]) -> str:
    """The string property ``key`` (default: the first choice), refused unless
    it is one of ``choices``."""
    value = props.get(key, choices[0])
    if value not in choices:
        allowed = ", ".join(f'"{c}"' for c in choices)
        raise ValueError(f'{plugin}: \'{key}\' must be one of {allowed}, got "{value}"')
    return value


#: Largest reflectance accepted: beyond it products with light colours and the
#: energy normalization overflow float32 (3.4e38) in sharp highlights.
MAX_REFLECTANCE = 1e6


def _check_channels(plugin: str, key: str, channels, maximum=float("inf")) -> None:
    channels = np.asarray(channels, dtype=np.float64).ravel()
    if not np.all(np.isfinite(channels) & (channels >= 0) & (channels <= maximum)):
        shown = [float(c) for c in channels[:3]] if channels.size <= 3 else "a texture"
        bound = f" and <= {maximum:g}" if np.isfinite(maximum) else ""
        raise ValueError(f"{plugin}: '{key}' must be a colour with finite channels >= 0{bound}, "
                         f"got {shown}")


def check_color(plugin: str, key: str, value) -> mi.ScalarColor3f:
    """An RGB property as a colour, refused when any channel is negative, NaN or infinite."""
    color = mi.ScalarColor3f(value)
    _check_channels(plugin, key, list(color))
    return color


def is_black(texture: mi.Texture) -> bool:
    """Whether ``texture`` is a constant colour of exactly 0 that nobody
    differentiates (decided in Python when a kernel is traced: a term with a
    black colour is left out of it)."""
    params = mi.traverse(texture)
    if set(params.keys()) != {"value"} or dr.grad_enabled(params["value"]):
        return False
    return not np.any(np.array(params["value"]))


def get_reflectance(plugin: str, props: mi.Properties, key: str, default: float) -> mi.Texture:
    """A colour or texture property, refused when a constant colour in it
    (also a checkerboard's colours) or a bitmap's data has a channel that is
    negative, NaN, infinite or above MAX_REFLECTANCE. Mitsuba itself refuses
    rgb values outside [0, 1] but lets NaN through."""
    try:
        texture = props.get_texture(key, default)
    except RuntimeError as error:
        raise ValueError(f"{plugin}: '{key}': {str(error).split('] ')[-1]}") from None
    params = mi.traverse(texture)
    for name in params.keys():
        if name.split(".")[-1] in ("value", "data"):
            _check_channels(plugin, key, np.array(params[name]), MAX_REFLECTANCE)
    return texture
