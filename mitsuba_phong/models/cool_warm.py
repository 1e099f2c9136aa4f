"""Gooch et al.'s cool-to-warm tone shading (SIGGRAPH 1998), with the
strength of the temperature shift as a parameter, ``warmth``, that a texture
can drive (``scenes/textured.xml`` checkers it). Registered as
``cool_warm``.

    k_cool = w·(0, 0, 1) + a·tex,   k_warm = w·(1, 1, 0) + b·tex
    π·eval = t·k_warm + (1 − t)·k_cool,   t = (1 + N·L)/2

with w = ``warmth`` (the paper's b = y), a = 0.2 and b = 0.6 (the paper's α
and β). w = 0 is a plain luminance ramp of tex; w = 1 adds a full blue at the
shadow side and yellow towards the light. The tone runs over the whole
surface the eye sees, t from 0 facing away from the light to 1 facing it:
the model shades past the terminator (``shades_past_terminator``), so
there is no hard edge at N·L = 0. Not energy conserving (the tone does not
fall to 0 at the terminator) and not reciprocal (t depends on the light
direction only).
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi

from .base import ShadingModel


class CoolWarm(ShadingModel):
    """π·eval = t·(w·yellow + 0.6·tex) + (1 − t)·(w·blue + 0.2·tex), t = (1 + N·L)/2."""

    parameters = {"warmth": 0.4}
    bounds = {"warmth": (0.0, 1.0)}
    shades_past_terminator = True  # t = (1 + N·L)/2 is defined on the whole sphere
    shades_turned_away = True  # and does not depend on the eye
    #: Gooch et al.'s α and β: the share of tex in the cool and warm tones.
    cool_share, warm_share = 0.2, 0.6

    def diffuse(self, wi, wo, p):
        t = 0.5 * (1.0 + wo.z)
        w, tex = p.warmth, p.diffuse_reflectance
        warm = mi.Color3f(w, w, 0.0) + self.warm_share * tex
        cool = mi.Color3f(0.0, 0.0, w) + self.cool_share * tex
        return (t * warm + (1.0 - t) * cool) * dr.inv_pi
