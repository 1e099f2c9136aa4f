from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi

from . import model
from ._plugin import check_choice, require_variant

require_variant(__name__)


class CoursePhong(mi.BSDF):
    r"""
    .. _bsdf-course_phong:

    Course Phong (:monosp:`course_phong`)
    -------------------------------------

    .. pluginparameters::

     * - diffuse_reflectance
       - |spectrum| or |texture|
       - Diffuse colour ``tex`` of the course model. (Default: 0.5)
       - |exposed|, |differentiable|

     * - specular_reflectance
       - |spectrum| or |texture|
       - Specular colour ``spec`` of the highlight. (Default: 1.0)
       - |exposed|, |differentiable|

     * - shininess
       - |float|
       - Phong exponent s ≥ 0. Stored opaque: a new value does not compile a
         new kernel. (Default: 16)
       - |exposed|, |differentiable|

     * - specular_mode
       - |string|
       - ``"plastic"``: white highlight spec·specPct added on top;
         ``"metal"``: highlight tinted by the object colour, tex·spec·specPct.
         (Default: ``"plastic"``)

     * - lobe
       - |string|
       - ``"phong"``: max(V·R, 0)^s; ``"blinn_phong"``: max(N·H, 0)^s.
         (Default: ``"phong"``)

     * - normalization
       - |string|
       - ``"course"``: π·eval is the course formula, highlight spec·specPct with
         no cos θo (not energy conserving); ``"energy"``: spec·(s+2)/(2π)·
         max(V·R, 0)^s·cos θo (Lafortune & Willems). (Default: ``"course"``)

    ``eval`` returns BSDF × cos θo, so Mitsuba's own integrators (``path``,
    ``direct``) render it; π·eval at the light direction is the course's
    tex·diffusePct + spec·specPct. Sampling is cosine-weighted.
    """

    def __init__(self, props: mi.Properties):
        mi.BSDF.__init__(self, props)
        self.m_diffuse_reflectance = props.get_texture("diffuse_reflectance", 0.5)
        self.m_specular_reflectance = props.get_texture("specular_reflectance", 1.0)

        shininess = props.get("shininess", 16.0)
        if not (isinstance(shininess, (int, float)) and math.isfinite(shininess) and shininess >= 0):
            raise ValueError(f"course_phong: 'shininess' must be a finite number >= 0, got {shininess!r}")
        self.m_shininess = dr.opaque(mi.Float, shininess)

        self.m_specular_mode = check_choice("course_phong", props, "specular_mode", model.SPECULAR_MODES)
        self.m_lobe = check_choice("course_phong", props, "lobe", model.LOBES)
        self.m_normalization = check_choice("course_phong", props, "normalization", model.NORMALIZATIONS)

        diffuse = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
        glossy = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
        self.m_components = [diffuse, glossy]
        self.m_flags = diffuse | glossy
        self.parameters_changed()

    def parameters_changed(self, keys=[]):
        # Keep shininess a kernel input rather than a literal baked into the code
        dr.make_opaque(self.m_shininess)

    def traverse(self, callback: mi.TraversalCallback):
        flags = +mi.ParamFlags.Differentiable
        callback.put("diffuse_reflectance", self.m_diffuse_reflectance, flags)
        callback.put("specular_reflectance", self.m_specular_reflectance, flags)
        callback.put("shininess", self.m_shininess, flags)

    # ---------------------------------------------------------------- eval

    def _eval(self, ctx, si, wo, active):
        diffuse = ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, 0)
        specular = ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 1)
        tex = self.m_diffuse_reflectance.eval(si, active)
        spec = self.m_specular_reflectance.eval(si, active) if specular else 0.0
        return model.course_phong_eval(
            si.wi, wo, tex, spec, self.m_shininess,
            specular_mode=self.m_specular_mode, lobe=self.m_lobe,
            normalization=self.m_normalization, diffuse=diffuse, specular=specular)

    def eval(self, ctx, si, wo, active=True):
        return dr.select(active, self._eval(ctx, si, wo, active), 0.0)

    def pdf(self, ctx, si, wo, active=True):
        enabled = ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, 0) or \
            ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 1)
        if not enabled:
            return mi.Float(0.0)
        valid = active & (si.wi.z > 0.0)
        return dr.select(valid, model.cosine_hemisphere_pdf(wo), 0.0)

    def eval_pdf(self, ctx, si, wo, active=True):
        return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

    # ---------------------------------------------------------------- sample

    def sample(self, ctx, si, sample1, sample2, active=True):
        # Cosine-weighted directions cover both lobes (importance sampling of
        # the highlight would lower the variance of sharp lobes)
        wo = mi.warp.square_to_cosine_hemisphere(sample2)
        bs = mi.BSDFSample3f()
        bs.wo = wo
        bs.pdf = self.pdf(ctx, si, wo, active)
        bs.eta = 1.0
        bs.sampled_type = mi.UInt32(+mi.BSDFFlags.DiffuseReflection)
        bs.sampled_component = mi.UInt32(0)
        valid = active & (bs.pdf > 0.0)
        weight = self.eval(ctx, si, wo, valid) / dr.select(valid, bs.pdf, 1.0)
        return bs, dr.select(valid, weight, 0.0)

    # ---------------------------------------------------------------- queries

    def eval_diffuse_reflectance(self, si, active=True):
        return self.m_diffuse_reflectance.eval(si, active)

    def to_string(self):
        return (f"CoursePhong[\n  diffuse_reflectance = {self.m_diffuse_reflectance},\n"
                f"  specular_reflectance = {self.m_specular_reflectance},\n"
                f"  shininess = {self.m_shininess},\n  specular_mode = \"{self.m_specular_mode}\",\n"
                f"  lobe = \"{self.m_lobe}\",\n  normalization = \"{self.m_normalization}\"\n]")
