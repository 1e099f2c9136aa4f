"""The highlight's lobes as objects (pbrt-v4's BxDF style): each knows its
versine 1 − cos α, its power max(cos α, 0)^s, its sampling density and
sampler, its energy normalization and its albedo at normal incidence.

Local shading-frame vectors (N = (0, 0, 1)); ``wi`` points to the eye (V),
``wo`` to the light (L), as in Mitsuba's BSDF interface. Pure drjit maths of
the variant in force: closed-form tests call it directly.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi

# ---------------------------------------------------------------- float32 care


def log1p(y):
    """log(1 + y), accurate for small y (Goldberg: y·log(u)/(u − 1), u = 1 + y)."""
    u = 1.0 + y
    return dr.select(u == 1.0, y, dr.log(u) * y / (u - 1.0))


def expm1(x):
    """exp(x) − 1, accurate for small x (Kahan: (u − 1)·x/log(u), u = exp(x))."""
    u = dr.exp(x)
    return dr.select(u == 1.0, x, dr.select(u == 0.0, -1.0, (u - 1.0) * x / dr.log(u)))


def power(versine, s):
    """max(1 − versine, 0)^s, accurate for sharp lobes and with the lab's limits.

    x^s = exp(s·log1p(−versine)): log1p keeps the versine that rounding x to
    float32 would lose. Limits: x^0 = 1 (also at x <= 0, so s = 0 is uniform
    wherever N·L > 0), and 0^s = 0 for s > 0 with a finite derivative in s
    (no log(0) in the graph)."""
    positive = versine < 1.0
    log_x = log1p(-dr.select(positive, versine, 0.0))
    return dr.select(positive, dr.exp(s * log_x), dr.select(s == 0.0, 1.0, 0.0))


# ---------------------------------------------------------------- cos^s about an axis

def cosine_power_versine(u, s):
    """1 − cos θ of a direction drawn with density (s+1)/(2π)·cos^s θ about an
    axis: cos θ = u^(1/(s+1)), as −expm1(log(u)/(s+1)) so that sharp lobes keep
    their small angles in float32."""
    return -expm1(dr.log(u) / (s + 1.0))


def about_axis(axis, versine, phi):
    """The world direction at angle θ (1 − cos θ = ``versine``), azimuth φ about ``axis``."""
    cos_theta = 1.0 - versine
    # safe_sqrt: finite derivative at the axis itself (versine = 0)
    sin_theta = dr.safe_sqrt(versine * (2.0 - versine))
    sin_phi, cos_phi = dr.sincos(phi)
    local = mi.Vector3f(sin_theta * cos_phi, sin_theta * sin_phi, cos_theta)
    return mi.Frame3f(axis).to_world(local)


def cosine_power_pdf(versine, s):
    """(s+1)/(2π)·cos^s θ for 1 − cos θ = ``versine``; 0 beyond 90° (the
    sampler never goes there, even for s = 0)."""
    return dr.select(versine < 1.0, (s + 1.0) * (0.5 * dr.inv_pi) * power(versine, s), 0.0)


# ---------------------------------------------------------------- the lobes

class PhongLobe:
    """max(V·R, 0)^s with R = reflect(−L, N)."""

    name = "phong"

    def versine(self, wi, wo):
        """1 − V·R, R = (−L.x, −L.y, L.z) in the local frame, formed as ½‖R − V‖²:
        equal for unit vectors, without the cancellation of 1 − dot(V, R) (near
        the peak that difference is far below float32's spacing at 1, and a
        sharp lobe amplifies it s times)."""
        R = mi.Vector3f(-wo.x, -wo.y, wo.z)
        return 0.5 * dr.squared_norm(R - wi)

    def energy_normalization(self, s, cos_theta_o):
        """(s+2)/(2π)·cos θo (Lafortune & Willems 1994): albedo 1 at normal
        incidence, below 1 elsewhere."""
        return (s + 2.0) * (0.5 * dr.inv_pi) * cos_theta_o

    def course_albedo(self, s):
        """Albedo at normal incidence of cos^s θ/π: ∫ cos^s θ/π dω = 2/(s+1)."""
        return 2.0 / (s + 1.0)

    def sample(self, wi, sample, s):
        """wo with density (s+1)/(2π)·max(V·R, 0)^s about R = reflect(−V, N)
        (V·R(L) = L·R(V): the lobe is symmetric). May fall below the horizon."""
        R = mi.Vector3f(-wi.x, -wi.y, wi.z)
        return about_axis(R, cosine_power_versine(sample.x, s), dr.two_pi * sample.y)

    def pdf(self, wi, wo, s):
        return cosine_power_pdf(self.versine(wi, wo), s)


class BlinnPhongLobe:
    """max(N·H, 0)^s with H = normalize(V + L)."""

    name = "blinn_phong"

    def versine(self, wi, wo):
        """1 − N·H, formed as (H.x² + H.y²)/(1 + H.z) for the reason of
        :meth:`PhongLobe.versine` (NaN where V + L = 0, in lanes the callers mask)."""
        H = dr.normalize(wi + wo)
        return (dr.square(H.x) + dr.square(H.y)) / (1.0 + H.z)

    def energy_normalization(self, s, cos_theta_o):
        """(s+2)(s+4) / (8π(2^(−s/2) + s))·cos θo, the factor that makes the
        albedo 1 at normal incidence (F. Giesen, 2009)."""
        # (s+4)/(2^(-s/2) + s) first: (s+2)(s+4) alone overflows float32 for s > 1.8e19
        return (s + 2.0) * ((s + 4.0) / (dr.exp2(-0.5 * s) + s)) * (0.125 * dr.inv_pi) * cos_theta_o

    def course_albedo(self, s):
        """Albedo at normal incidence of (N·H)^s/π, whose N·H is cos(θ/2) there:
        8(1 − 2^(−(s+2)/2))/(s+2)."""
        return 8.0 * (1.0 - dr.exp2(-0.5 * (s + 2.0))) / (s + 2.0)

    def sample(self, wi, sample, s):
        """wo = reflect(−V, H) with H drawn with density (s+1)/(2π)·(N·H)^s."""
        H = about_axis(mi.Vector3f(0, 0, 1), cosine_power_versine(sample.x, s), dr.two_pi * sample.y)
        return 2.0 * dr.dot(wi, H) * H - wi

    def pdf(self, wi, wo, s):
        """The half-vector density times the Jacobian 1/(4·|wo·H|)."""
        H = dr.normalize(wi + wo)
        return cosine_power_pdf(self.versine(wi, wo), s) / (4.0 * dr.abs(dr.dot(wo, H)))


#: The lobes by their property value.
LOBES = {lobe.name: lobe for lobe in (PhongLobe(), BlinnPhongLobe())}
