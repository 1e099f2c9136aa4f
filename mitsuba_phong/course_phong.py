from __future__ import annotations

import drjit as dr
import mitsuba as mi

from . import model, validate
from ._plugin import is_black, require_variant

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
       - Phong exponent 0 ≤ s ≤ 1e6. Stored opaque: a new value does not compile a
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

     * - sampling
       - |string|
       - ``"mixture"``: cosine-weighted directions or the highlight's lobe,
         picked by what each term reflects; ``"cosine"``: cosine-weighted only
         (for comparisons: noisy for sharp highlights). (Default: ``"mixture"``)

     * - normalization
       - |string|
       - ``"course"``: π·eval is the course formula, highlight spec·specPct with
         no cos θo (not energy conserving); ``"energy"``: spec·(s+2)/(2π)·
         max(V·R, 0)^s·cos θo (Lafortune & Willems). (Default: ``"course"``)

    ``eval`` returns BSDF × cos θo, so Mitsuba's own integrators (``path``,
    ``direct``) render it; π·eval at the light direction is the course's
    tex·diffusePct + spec·specPct. ``sample`` draws from a mixture of
    cosine-weighted directions and the highlight's lobe (Phong: cos^s about the
    mirror direction; Blinn-Phong: the half vector), chosen by the luminance of
    the two terms' reflectances; ``pdf`` is the mixture's density.
    """

    def __init__(self, props: mi.Properties):
        mi.BSDF.__init__(self, props)
        name = "course_phong"
        self.m_diffuse_reflectance = validate.texture(name, props, "diffuse_reflectance", 0.5)
        self.m_specular_reflectance = validate.texture(name, props, "specular_reflectance", 1.0)
        self.m_shininess = dr.opaque(mi.Float, validate.number(name, props, "shininess", 16.0,
                                                               validate.SHININESS))
        self.m_specular_mode = validate.choice(name, props, "specular_mode", model.SPECULAR_MODES)
        self.m_lobe = validate.choice(name, props, "lobe", model.LOBES)
        self.m_normalization = validate.choice(name, props, "normalization", model.NORMALIZATIONS)
        self.m_sampling = validate.choice(name, props, "sampling", model.SAMPLINGS)
        self.m_gate = validate.Gate(name, {"diffuse_reflectance": validate.REFLECTANCE,
                                           "specular_reflectance": validate.REFLECTANCE,
                                           "shininess": validate.SHININESS})

        diffuse = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
        glossy = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
        self.m_components = [diffuse, glossy]
        self.m_flags = diffuse | glossy
        self.parameters_changed()

    def parameters_changed(self, keys=[]):
        self.m_gate.check(self, keys)  # params.update() passes the same checks as the XML
        # Keep shininess a kernel input rather than a literal baked into the code
        dr.make_opaque(self.m_shininess)
        # A constant black specular colour leaves the highlight out of the kernel
        # (reading the colour only when it may have changed: not while a
        # frozen sweep of another parameter records)
        if not keys or any(k.startswith("specular_reflectance") for k in keys):
            self.m_has_highlight = not is_black(self.m_specular_reflectance)

    def traverse(self, callback: mi.TraversalCallback):
        flags = +mi.ParamFlags.Differentiable
        callback.put("diffuse_reflectance", self.m_diffuse_reflectance, flags)
        callback.put("specular_reflectance", self.m_specular_reflectance, flags)
        callback.put("shininess", self.m_shininess, flags)

    # ---------------------------------------------------------------- eval

    def _model_args(self, ctx, si, active):
        """The maths' arguments at ``si``: reflectances, shininess, options, and
        which terms the context enables (decided in Python: a disabled term
        has no code in the kernel)."""
        specular = self.m_has_highlight and ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 1)
        tex = self.m_diffuse_reflectance.eval(si, active)
        spec = self.m_specular_reflectance.eval(si, active) if specular else mi.Color3f(0.0)
        return (tex, spec, self.m_shininess), dict(
            specular_mode=self.m_specular_mode, lobe=self.m_lobe,
            normalization=self.m_normalization, specular=specular, sampling=self.m_sampling,
            diffuse=ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, 0))

    def eval(self, ctx, si, wo, active=True):
        args, options = self._model_args(ctx, si, active)
        return dr.select(active, model.course_phong_eval(si.wi, wo, *args, **options), 0.0)

    def pdf(self, ctx, si, wo, active=True):
        args, options = self._model_args(ctx, si, active)
        return dr.select(active, model.course_phong_pdf(si.wi, wo, *args, **options), 0.0)

    def eval_pdf(self, ctx, si, wo, active=True):
        args, options = self._model_args(ctx, si, active)
        value = model.course_phong_eval(si.wi, wo, *args, **options)
        pdf = model.course_phong_pdf(si.wi, wo, *args, **options)
        return dr.select(active, value, 0.0), dr.select(active, pdf, 0.0)

    # ---------------------------------------------------------------- sample

    def sample(self, ctx, si, sample1, sample2, active=True):
        # Mixture of cosine-weighted directions and the highlight's own lobe,
        # picked by the luminance of what each term reflects
        args, options = self._model_args(ctx, si, active)
        wo, highlight = model.course_phong_sample(si.wi, sample1, sample2, *args, **options)
        value = model.course_phong_eval(si.wi, wo, *args, **options)
        pdf = model.course_phong_pdf(si.wi, wo, *args, **options)
        valid = active & (pdf > 0.0)  # rejects wi or wo below the horizon

        bs = mi.BSDFSample3f()
        bs.wo = wo
        bs.pdf = dr.select(valid, pdf, 0.0)
        bs.eta = 1.0
        bs.sampled_type = dr.select(highlight, mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                                    mi.UInt32(+mi.BSDFFlags.DiffuseReflection))
        bs.sampled_component = dr.select(highlight, mi.UInt32(1), mi.UInt32(0))
        return bs, dr.select(valid, value / dr.select(valid, pdf, 1.0), 0.0)

    # ---------------------------------------------------------------- queries

    def eval_diffuse_reflectance(self, si, active=True):
        return self.m_diffuse_reflectance.eval(si, active)

    def to_string(self):
        return (f"CoursePhong[\n  diffuse_reflectance = {self.m_diffuse_reflectance},\n"
                f"  specular_reflectance = {self.m_specular_reflectance},\n"
                f"  shininess = {self.m_shininess},\n  specular_mode = \"{self.m_specular_mode}\",\n"
                f"  lobe = \"{self.m_lobe}\",\n  normalization = \"{self.m_normalization}\",\n"
                f"  sampling = \"{self.m_sampling}\"\n]")
