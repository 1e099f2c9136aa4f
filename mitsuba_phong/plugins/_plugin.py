"""Helpers shared by the plugin modules: the variant guard, black textures.
(Property validation: :mod:`mitsuba_phong.validate`.)"""

from __future__ import annotations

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


def is_black(texture: mi.Texture) -> bool:
    """Whether ``texture`` is a constant colour of exactly 0 that nobody
    differentiates (decided in Python when a kernel is traced: a term with a
    black colour is left out of it)."""
    params = mi.traverse(texture)
    if set(params.keys()) != {"value"} or dr.grad_enabled(params["value"]):
        return False
    return not np.any(np.array(params["value"]))
