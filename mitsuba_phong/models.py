"""Pluggable shading models: a user's model in a few lines, selected by name.

    from mitsuba_phong.models import ShadingModel, register_model

    class HalfLambert(ShadingModel):
        def eval(self, wi, wo, tex, spec):
            return tex * dr.inv_pi * dr.square(0.5 * wo.z + 0.5)

    register_model("half_lambert", HalfLambert)
    bsdf = mi.load_dict({"type": "shading_model", "model": "half_lambert"})

Directions are local (N = (0, 0, 1)), ``wi`` to the eye, ``wo`` to the light;
``eval`` returns BSDF × cos θo, as Mitsuba's BSDFs do (π·eval is the course's
"colour per unit light"). Sampling defaults to cosine-weighted directions;
override ``sample``/``pdf`` together. Extra float properties of the
``shading_model`` plugin arrive as keyword arguments of the constructor.
Check a model with :mod:`mitsuba_phong.testing`.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi

#: name -> ShadingModel subclass
MODELS: dict[str, type] = {}


def register_model(name: str, model=None, *, diffuse=None, specular=None) -> None:
    """Make a model available as ``"model": name``. Either ``model``: a
    ShadingModel subclass, or a function eval(wi, wo, tex, spec) for a whole
    model; or terms: ``diffuse(wi, wo, tex)`` and/or ``specular(wi, wo, spec)``
    (each BSDF × cos θo), the missing one being the course's (Lambert, or the
    course Phong highlight with the ``shininess`` property, default 16)."""
    if model is None:
        if diffuse is None and specular is None:
            raise TypeError(f"register_model: '{name}' needs a model, or diffuse= and/or specular=")
        model = _from_terms(diffuse, specular)
    elif not isinstance(model, type) and callable(model):
        model = _from_function(model)
    if not (isinstance(model, type) and issubclass(model, ShadingModel)):
        raise TypeError(f"register_model: '{name}' must be a ShadingModel subclass or a function, "
                        f"got {model!r}")
    MODELS[name] = model


class ShadingModel:
    """Base class of a shading model; ``eval`` is the one method to write."""

    #: Set True if the model claims to reflect at most what it receives (the
    #: harness's white furnace then holds it to that).
    energy_conserving = False

    def __init__(self, **params):
        if params:
            raise ValueError(f"{type(self).__name__}: unknown parameters {sorted(params)}")

    def eval(self, wi, wo, tex, spec):
        raise NotImplementedError

    def sample(self, wi, sample1, sample2, tex, spec):
        return mi.warp.square_to_cosine_hemisphere(sample2)

    def pdf(self, wi, wo, tex, spec):
        return dr.select(wo.z > 0.0, wo.z * dr.inv_pi, 0.0)


def _from_function(eval_function):
    class FunctionModel(ShadingModel):
        def eval(self, wi, wo, tex, spec):
            return eval_function(wi, wo, tex, spec)

    return FunctionModel


def _from_terms(diffuse, specular):
    from . import model as course

    class TermsModel(ShadingModel):
        def __init__(self, shininess=16.0, **params):
            super().__init__(**params)
            self.shininess = float(shininess)

        def eval(self, wi, wo, tex, spec):
            d = diffuse(wi, wo, tex) if diffuse else tex * dr.inv_pi * wo.z
            if specular:
                return d + specular(wi, wo, spec)
            return d + course.course_phong_eval(wi, wo, tex, spec, self.shininess, diffuse=False)

    return TermsModel


class Toon(ShadingModel):
    """Cel shading: Lambert quantized to ``bands`` levels, and a flat highlight
    of spec where V·R exceeds ``threshold``. Not energy conserving."""

    def __init__(self, bands=3.0, threshold=0.95, **params):
        super().__init__(**params)
        if not bands >= 1:
            raise ValueError(f"toon: 'bands' must be >= 1, got {bands}")
        self.bands, self.threshold = float(bands), float(threshold)

    def eval(self, wi, wo, tex, spec):
        level = dr.ceil(wo.z * self.bands) / self.bands
        R = mi.Vector3f(-wo.x, -wo.y, wo.z)
        highlight = dr.select(dr.dot(R, wi) > self.threshold, spec, 0.0)
        return (tex * level + highlight) * dr.inv_pi


class OrenNayar(ShadingModel):
    """Oren–Nayar's qualitative rough diffuse model, roughness σ (radians):
    tex/π·(A + B·max(0, cos(φi − φo))·sin α·tan β)·cos θo."""

    energy_conserving = True

    def __init__(self, roughness=0.5, **params):
        super().__init__(**params)
        if not 0 <= roughness <= 1.6:
            raise ValueError(f"oren_nayar: 'roughness' must be in [0, 1.6] radians, got {roughness}")
        s2 = float(roughness) ** 2
        self.a, self.b = 1 - 0.5 * s2 / (s2 + 0.33), 0.45 * s2 / (s2 + 0.09)

    def eval(self, wi, wo, tex, spec):
        sin_i = dr.safe_sqrt(1 - dr.square(wi.z))
        sin_o = dr.safe_sqrt(1 - dr.square(wo.z))
        # cos(φi − φo) from the projected directions (0 where one is the normal)
        cos_phi = dr.select((sin_i > 1e-6) & (sin_o > 1e-6),
                            (wi.x * wo.x + wi.y * wo.y) / dr.maximum(sin_i * sin_o, 1e-12), 0.0)
        # sin α · tan β with α = max(θi, θo), β = min(θi, θo)
        i_larger = wi.z < wo.z
        sin_alpha = dr.select(i_larger, sin_i, sin_o)
        tan_beta = dr.select(i_larger, sin_o / dr.maximum(wo.z, 1e-6), sin_i / dr.maximum(wi.z, 1e-6))
        return tex * dr.inv_pi * (self.a + self.b * dr.maximum(cos_phi, 0.0) * sin_alpha * tan_beta) * wo.z


register_model("toon", Toon)
register_model("oren_nayar", OrenNayar)
