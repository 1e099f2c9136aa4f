from __future__ import annotations

import drjit as dr
import mitsuba as mi

from . import models, validate
from ._plugin import require_variant

require_variant(__name__)

_RESERVED = ("model", "diffuse_reflectance", "specular_reflectance")


class ShadingModelBSDF(mi.BSDF):
    r"""
    .. _bsdf-shading_model:

    A registered shading model (:monosp:`shading_model`)
    ----------------------------------------------------

    .. pluginparameters::

     * - model
       - |string|
       - Name given to :func:`mitsuba_phong.models.register_model` (built in:
         ``"toon"``, ``"oren_nayar"``). (Required)

     * - diffuse_reflectance
       - |spectrum| or |texture|
       - tex. (Default: 0.5)
       - |exposed|, |differentiable|

     * - specular_reflectance
       - |spectrum| or |texture|
       - spec. (Default: 1.0)
       - |exposed|, |differentiable|

     * - (any other float)
       - |float|
       - passed to the model's constructor (e.g. ``roughness``, ``bands``)

    Evaluation, sampling and pdf come from the model (cosine-weighted sampling
    unless it overrides it); zero below either horizon.
    """

    def __init__(self, props: mi.Properties):
        mi.BSDF.__init__(self, props)
        name = props.get("model", "")
        if name not in models.MODELS:
            raise ValueError(f"shading_model: 'model' must be one of "
                             f"{', '.join(sorted(models.MODELS))}, got \"{name}\"")
        self.m_name = name
        self.m_diffuse_reflectance = validate.texture("shading_model", props, "diffuse_reflectance", 0.5)
        self.m_specular_reflectance = validate.texture("shading_model", props, "specular_reflectance", 1.0)
        extra = {key: validate.number("shading_model", props, key, 0.0, validate.FINITE)
                 for key in props.keys() if key not in _RESERVED}
        self.m_model = models.MODELS[name](**extra)
        flags = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
        self.m_components = [flags]
        self.m_flags = flags
        self.m_gate = validate.Gate("shading_model", {"diffuse_reflectance": validate.REFLECTANCE,
                                                      "specular_reflectance": validate.REFLECTANCE})

    def parameters_changed(self, keys=[]):
        self.m_gate.check(self, keys)  # params.update() passes the same checks as the XML

    def traverse(self, callback: mi.TraversalCallback):
        callback.put("diffuse_reflectance", self.m_diffuse_reflectance, +mi.ParamFlags.Differentiable)
        callback.put("specular_reflectance", self.m_specular_reflectance, +mi.ParamFlags.Differentiable)

    def _eval_pdf(self, si, wo, active, tex, spec):
        valid = active & (si.wi.z > 0.0) & (wo.z > 0.0)
        return (dr.select(valid, self.m_model.eval(si.wi, wo, tex, spec), 0.0),
                dr.select(valid, self.m_model.pdf(si.wi, wo, tex, spec), 0.0))

    def _colours(self, si, active):
        return (self.m_diffuse_reflectance.eval(si, active),
                self.m_specular_reflectance.eval(si, active))

    def eval(self, ctx, si, wo, active=True):
        return self.eval_pdf(ctx, si, wo, active)[0]

    def pdf(self, ctx, si, wo, active=True):
        return self.eval_pdf(ctx, si, wo, active)[1]

    def eval_pdf(self, ctx, si, wo, active=True):
        return self._eval_pdf(si, wo, active, *self._colours(si, active))

    def sample(self, ctx, si, sample1, sample2, active=True):
        tex, spec = self._colours(si, active)
        wo = self.m_model.sample(si.wi, sample1, sample2, tex, spec)
        value, pdf = self._eval_pdf(si, wo, active, tex, spec)  # the colours once
        bs = mi.BSDFSample3f()
        bs.wo = wo
        bs.pdf = pdf
        bs.eta = 1.0
        bs.sampled_type = mi.UInt32(+mi.BSDFFlags.DiffuseReflection)
        bs.sampled_component = mi.UInt32(0)
        valid = active & (pdf > 0.0)
        return bs, dr.select(valid, value / dr.select(valid, pdf, 1.0), 0.0)

    def eval_diffuse_reflectance(self, si, active=True):
        return self.m_diffuse_reflectance.eval(si, active)

    def to_string(self):
        return f"ShadingModel[model = \"{self.m_name}\"]"
