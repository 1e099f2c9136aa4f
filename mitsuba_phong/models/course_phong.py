"""The lecture's model: Lambert diffuse tex·max(N·L, 0)/π and a Phong (or
Blinn-Phong) highlight, white ("plastic") or tinted by the object colour
("metal"), normalized as the course has it (π·eval is the course formula, not
energy conserving) or for energy (Lafortune & Willems).

π·eval at the light direction is the course's tex·diffusePct + tint·specPct
with diffusePct = max(N·L, 0), specPct = max(V·R, 0)^s and 0 wherever
diffusePct = 0 (the plugin zeroes both terms below the horizon).
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi

from .. import validate
from .base import ShadingModel, mixture_pdf, mixture_sample
from .lobes import LOBES, POWERS, lean_power
from .parameters import Float


class Plastic:
    """A white highlight added on top: spec."""

    name = "plastic"

    def tint(self, p):
        return p.specular_reflectance


class Metal:
    """The highlight tinted by the object colour: tex·spec."""

    name = "metal"

    def tint(self, p):
        return p.specular_reflectance * p.diffuse_reflectance


class CourseNormalization:
    """k = 1/π, no cos θo: π·eval is the course's specPct."""

    name = "course"

    def factor(self, lobe, s, cos_theta_o):
        return dr.inv_pi

    def highlight_albedo(self, lobe, s):
        return lobe.course_albedo(s)


class EnergyNormalization:
    """k = the lobe's energy normalization (albedo 1 at normal incidence)."""

    name = "energy"

    def factor(self, lobe, s, cos_theta_o):
        return lobe.energy_normalization(s, cos_theta_o)

    def highlight_albedo(self, lobe, s):
        return 1.0


SPECULAR_MODES = {mode.name: mode for mode in (Plastic(), Metal())}
NORMALIZATIONS = {n.name: n for n in (CourseNormalization(), EnergyNormalization())}
#: Least share of cosine-weighted samples, also when the diffuse term is off:
#: that lobe covers every direction in which eval can be non-zero (at s = 0 the
#: highlight is x^0 = 1 on the whole lit hemisphere, beyond the Phong lobe).
MIN_COSINE_SHARE = 0.01


class CoursePhong(ShadingModel):
    """The course model; options ``specular_mode`` (plastic, metal), ``lobe``
    (phong, blinn_phong), ``normalization`` (course, energy), ``sampling``
    (mixture: cosine-weighted directions or the highlight's lobe, picked by
    what each term reflects; cosine: cosine-weighted only) and ``highlight``
    (exact: x^s by exp and log; fast: by two polynomials, half the
    operations, within :meth:`FastPower.bound`: see ``lobes.POWERS``)."""

    parameters = {"shininess": Float(16.0, bounds=(0.0, validate.MAX_SHININESS), soft=(1.0, 4096.0), log=True)}
    options = {"specular_mode": tuple(SPECULAR_MODES), "lobe": tuple(LOBES),
               "normalization": tuple(NORMALIZATIONS), "sampling": ("mixture", "cosine"),
               "highlight": tuple(POWERS)}
    shades_turned_away = True  # V·R and N·H hold for any eye, as in the lecture's shader
    #: x^0 = 1 also where x <= 0 (the whole lit hemisphere), x^s = 0 there for
    #: every s > 0: eval jumps at s = 0, whose gradient is the one from above
    discontinuities = {"shininess": (0.0,)}

    def __init__(self, specular_mode="plastic", lobe="phong", normalization="course",
                 sampling="mixture", highlight="exact"):
        super().__init__()
        self.mode, self.lobe, self.power = SPECULAR_MODES[specular_mode], LOBES[lobe], POWERS[highlight]
        self.normalization = NORMALIZATIONS[normalization]
        self.lobe_sampling = sampling == "mixture"
        # the energy normalization is symmetric in wi and wo, and reflects at
        # most what arrives when diffuse + specular reflectance <= 1
        self.reciprocal = self.energy_conserving = normalization == "energy"

    # ---------------------------------------------------------------- eval

    def diffuse(self, wi, wo, p):
        """Lambert: tex/π · max(N·L, 0)."""
        return p.diffuse_reflectance * (dr.inv_pi * wo.z)

    def specular(self, wi, wo, p):
        """tint · k · max(1 − versine, 0)^s."""
        s = p.shininess
        highlight = self.power(self.lobe.versine(wi, wo), s) * self.normalization.factor(self.lobe, s, wo.z)
        return self.mode.tint(p) * highlight

    def diffuse_world(self, d, p):
        """:meth:`diffuse` from world-space directions (N·L = ``d.cos_o``)."""
        return p.diffuse_reflectance * (dr.inv_pi * d.cos_o)

    def specular_world(self, d, p):
        """:meth:`specular` from world-space directions, the lobe's versine
        by ``versine_world``; ``highlight="exact"`` by
        :func:`~.lobes.lean_power` (the same x^s in fewer operations)."""
        s = p.shininess
        power = lean_power if self.power is POWERS["exact"] else self.power
        highlight = power(self.lobe.versine_world(d), s) * self.normalization.factor(self.lobe, s, d.cos_o)
        return self.mode.tint(p) * highlight

    # ---------------------------------------------------------------- sampling

    def highlight_share(self, p, diffuse: bool, specular: bool):
        """Probability of sampling the highlight's lobe rather than cosine-weighted
        directions, from what each term reflects at normal incidence:
        luminance(tex) for the diffuse term, luminance(tint) times the
        highlight's albedo, at most 1 − MIN_COSINE_SHARE."""
        if not (specular and self.lobe_sampling):
            return mi.Float(0.0)
        # A sampling heuristic: detached, so that gradients treat the choice of
        # lobe as fixed (and 1e-30 colours cannot overflow d(a/(a + b)))
        s = dr.detach(p.shininess)
        a_diffuse = mi.luminance(dr.detach(p.diffuse_reflectance)) if diffuse else 0.0
        a_specular = mi.luminance(dr.detach(self.mode.tint(p))) \
            * self.normalization.highlight_albedo(self.lobe, s)
        total = a_diffuse + a_specular
        weight = dr.select(total > 0.0, a_specular / dr.select(total > 0.0, total, 1.0),
                           0.0 if diffuse else 1.0)
        return dr.minimum(weight, 1.0 - MIN_COSINE_SHARE)

    def pdf(self, wi, wo, p, diffuse: bool, specular: bool):
        """The mixture (1 − q)·cos θo/π + q·(lobe density)."""
        lobe = specular and self.lobe_sampling
        return mixture_pdf(wo, self.highlight_share(p, diffuse, specular),
                           self.lobe.pdf(wi, wo, p.shininess) if lobe else None)

    def sample(self, wi, sample1, sample2, p, diffuse: bool, specular: bool):
        """``sample1`` picks the lobe, ``sample2`` the direction; directions
        below the horizon are returned as drawn (the plugin gives them zero
        weight)."""
        lobe = specular and self.lobe_sampling
        return mixture_sample(sample1, sample2, self.highlight_share(p, diffuse, specular),
                              self.lobe.sample(wi, sample2, p.shininess) if lobe else None)
