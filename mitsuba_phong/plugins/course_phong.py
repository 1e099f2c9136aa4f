from __future__ import annotations

import mitsuba as mi

from ._plugin import require_variant
from .shading_model import ShadingModelBSDF

require_variant(__name__)


class CoursePhong(ShadingModelBSDF):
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

     * - highlight
       - |string|
       - How x^s is computed: ``"exact"``: exp(s·log1p(−(1 − x))), a few float32
         ulps; ``"fast"``: 2^(s·log2 x) by two polynomials, half the operations,
         within about 4e-7 + 4.6e-7·|log2 x^s| relative for every s up to 1e6
         (``mitsuba_phong.models.lobes.FastPower``). (Default: ``"exact"``)

     * - normalization
       - |string|
       - ``"course"``: π·eval is the course formula, highlight spec·specPct with
         no cos θo (not energy conserving); ``"energy"``: spec·(s+2)/(2π)·
         max(V·R, 0)^s·cos θo (Lafortune & Willems). (Default: ``"course"``)

    The short name of ``{"type": "shading_model", "model": "course_phong"}``
    (the maths: :mod:`mitsuba_phong.models.course_phong`), with the same
    parameters and pixels. ``eval`` returns BSDF × cos θo, so Mitsuba's own integrators (``path``,
    ``direct``) render it; π·eval at the light direction is the course's
    tex·diffusePct + spec·specPct. ``sample`` draws from a mixture of
    cosine-weighted directions and the highlight's lobe (Phong: cos^s about the
    mirror direction; Blinn-Phong: the half vector), chosen by the luminance of
    the two terms' reflectances; ``pdf`` is the mixture's density.
    """

    def __init__(self, props: mi.Properties):
        ShadingModelBSDF.__init__(self, props, model="course_phong")


def register():
    """Register ``course_phong`` for the variant in force."""
    mi.register_bsdf("course_phong", lambda props: CoursePhong(props))
