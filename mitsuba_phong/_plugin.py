"""Helpers shared by the plugin modules: property validation and the variant guard."""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi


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


def _check_channels(plugin: str, key: str, channels) -> None:
    channels = [float(c) for c in channels]
    if not all(math.isfinite(c) and c >= 0 for c in channels):
        raise ValueError(f"{plugin}: '{key}' must be a colour with finite channels >= 0, "
                         f"got {channels}")


def check_color(plugin: str, key: str, value) -> mi.ScalarColor3f:
    """An RGB property as a colour, refused when any channel is negative, NaN or infinite."""
    color = mi.ScalarColor3f(value)
    _check_channels(plugin, key, color)
    return color


def get_reflectance(plugin: str, props: mi.Properties, key: str, default: float) -> mi.Texture:
    """A colour or texture property. Constant colours are refused when a channel
    is negative, NaN or infinite (Mitsuba itself refuses rgb values outside
    [0, 1] but lets NaN through); textures are taken as they are."""
    try:
        texture = props.get_texture(key, default)
    except RuntimeError as error:
        raise ValueError(f"{plugin}: '{key}': {str(error).split('] ')[-1]}") from None
    params = mi.traverse(texture)
    if set(params.keys()) == {"value"}:  # a constant: rgb, float or spectrum
        _check_channels(plugin, key, dr.ravel(params["value"]))
    return texture
