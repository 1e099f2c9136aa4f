"""The course lighting model as pure functions, apart from any plugin.

Everything here works on drjit values of the variant in force and on local
shading-frame vectors (N = (0, 0, 1)) unless said otherwise, so closed-form
tests can call it directly. ``wi`` points to the eye (V), ``wo`` to the light
(L), as in Mitsuba's BSDF interface.

The plugins are thin wrappers: ``course_phong`` evaluates textures and calls
:func:`course_phong_eval`; the ``hemisphere`` emitter and the ``course``
integrator call :func:`hemisphere_ambient`.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi

SPECULAR_MODES = ("plastic", "metal")
LOBES = ("phong", "blinn_phong")
NORMALIZATIONS = ("course", "energy")


# ---------------------------------------------------------------- ambient

def hemisphere_ambient(N, up, sky, ground):
    """Two-tone hemisphere ambient mix(ground, sky, 0.5·(N·up + 1)) for a world
    normal ``N`` and a unit ``up``. It is also the exact irradiance / π that an
    environment of radiance ``sky`` above and ``ground`` below gives a surface
    of normal N (unoccluded), so tex·ambient is the Lambertian radiance."""
    t = 0.5 * (dr.dot(N, up) + 1.0)
    return dr.lerp(ground, sky, t)


# ---------------------------------------------------------------- lobes

def phong_versine(wi, wo):
    """1 − V·R with R = reflect(−L, N) = (−L.x, −L.y, L.z) in the local frame.

    Formed as ½‖R − V‖², which equals 1 − V·R for unit vectors without the
    cancellation of 1 − dot(V, R): near the peak that difference is far below
    float32's spacing at 1 (6e-8), and a sharp lobe x^s amplifies it s times."""
    R = mi.Vector3f(-wo.x, -wo.y, wo.z)
    return 0.5 * dr.squared_norm(R - wi)


def blinn_phong_versine(wi, wo):
    """1 − N·H with H = normalize(V + L), formed as (H.x² + H.y²)/(1 + H.z) for
    the same reason as :func:`phong_versine` (valid where V + L ≠ 0)."""
    H = dr.normalize(wi + wo)
    return (dr.square(H.x) + dr.square(H.y)) / (1.0 + H.z)


def specular_versine(lobe: str, wi, wo):
    """1 − the lobe's cosine: 1 − V·R for "phong", 1 − N·H for "blinn_phong"."""
    return phong_versine(wi, wo) if lobe == "phong" else blinn_phong_versine(wi, wo)


def lobe_power(versine, s):
    """max(1 − versine, 0)^s, accurate for sharp lobes and with the lab's limits.

    x^s = exp(s·log1p(−versine)): log1p keeps the versine that rounding x to
    float32 would lose (Goldberg's log1p(y) = y·log(1+y)/((1+y) − 1)).
    Limits: x^0 = 1 (also at x = 0, so s = 0 is a uniform lobe), and 0^s = 0
    for s > 0 with a finite derivative in s (no log(0) in the graph)."""
    positive = versine < 1.0
    u = 1.0 - dr.select(positive, versine, 0.0)
    log_x = dr.select(u == 1.0, -versine, dr.log(u) * (-versine) / (u - 1.0))
    log_x = dr.select(positive, log_x, 0.0)
    return dr.select(positive, dr.exp(s * log_x), dr.select(s == 0.0, 1.0, 0.0))


def specular_normalization(lobe: str, normalization: str, s, cos_theta_o):
    """Factor k with (specular BSDF)·cos θo = spec · k · max(cos α, 0)^s.

    - "course": k = 1/π, no cos θo, so that π·eval is the course's specPct.
    - "energy", Phong: k = (s+2)/(2π)·cos θo (Lafortune & Willems 1994); the
      directional albedo is 1 at normal incidence and below 1 elsewhere.
    - "energy", Blinn-Phong: k = (s+2)(s+4) / (8π(2^(−s/2) + s))·cos θo, the
      factor that makes the albedo 1 at normal incidence (F. Giesen, 2009).
    """
    if normalization == "course":
        return dr.inv_pi
    if lobe == "phong":
        return (s + 2.0) * (0.5 * dr.inv_pi) * cos_theta_o
    return ((s + 2.0) * (s + 4.0) * (0.125 * dr.inv_pi)
            / (dr.exp2(-0.5 * s) + s)) * cos_theta_o


# ---------------------------------------------------------------- the BSDF

def course_phong_eval(wi, wo, tex, spec, s, *, specular_mode="plastic", lobe="phong",
                      normalization="course", diffuse=True, specular=True):
    """BSDF × cos θo of the course model in the local frame.

    ``tex`` and ``spec`` are the diffuse and specular reflectances at the point,
    ``s`` the shininess. ``diffuse``/``specular`` (Python bools, decided when
    the kernel is traced) leave a term out of the kernel entirely. Zero where
    the eye or the light is below the surface (diffusePct = 0 ⇒ specPct = 0).
    """
    cos_theta_i, cos_theta_o = wi.z, wo.z
    lit = (cos_theta_i > 0.0) & (cos_theta_o > 0.0)
    value = dr.zeros(mi.Spectrum)

    # ------------------------------- Lambert: tex/π · max(N·L, 0)
    if diffuse:
        value += tex * (dr.inv_pi * cos_theta_o)

    # ------------------------------- highlight: spec · k · max(1 − versine, 0)^s
    if specular:
        highlight = (lobe_power(specular_versine(lobe, wi, wo), s)
                     * specular_normalization(lobe, normalization, s, cos_theta_o))
        tint = spec * tex if specular_mode == "metal" else spec
        value += tint * highlight

    return dr.select(lit, value, 0.0)


def cosine_hemisphere_pdf(wo):
    """Density of cosine-weighted sampling, cos θo/π above the surface."""
    return dr.select(wo.z > 0.0, wo.z * dr.inv_pi, 0.0)
