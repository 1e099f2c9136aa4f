"""Helpers shared by the plugin modules: the variant guard, black textures,
the lecture's view of a BSDF. (Property validation: :mod:`mitsuba_phong.validate`.)"""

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


#: The BSDF context flag of the lecture's view: the ``course`` integrator's
#: contexts carry it (no default context does: Mitsuba's is 0x1ff), and a
#: shading model that ``shades_turned_away`` is then evaluated also where the
#: interpolated normal turns away from the eye (wi.z <= 0), as the lecture's
#: fragment shader colours every covered pixel. Mitsuba's own BSDFs ignore it
#: (they stay one-sided), as do Mitsuba's integrators, which never set it.
LECTURE_VIEW = mi.BSDFFlags.BackSide


def lecture_view(ctx: mi.BSDFContext) -> mi.BSDFContext:
    """``ctx`` with the lecture's view (:data:`LECTURE_VIEW`)."""
    ctx.type_mask = ctx.type_mask | +LECTURE_VIEW
    return ctx


def in_lecture_view(ctx: mi.BSDFContext) -> bool:
    """Whether ``ctx`` asks for the lecture's view (decided in Python when the
    kernel is traced)."""
    return bool(ctx.type_mask & +LECTURE_VIEW)
