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
SAMPLINGS = ("mixture", "cosine")


# ---------------------------------------------------------------- the hemisphere environment

def hemisphere_ambient(N, up, sky, ground):
    """Two-tone hemisphere ambient mix(ground, sky, 0.5·(N·up + 1)) for a world
    normal ``N`` and a unit ``up``. It is also the exact irradiance / π that an
    environment of radiance ``sky`` above and ``ground`` below gives a surface
    of normal N (unoccluded), so tex·ambient is the Lambertian radiance."""
    t = 0.5 * (dr.dot(N, up) + 1.0)
    return dr.lerp(ground, sky, t)


def sky_sampling_weight(sky, ground):
    """Share of environment samples drawn from the sky hemisphere: its part of
    the luminance (½ when both are black), so the density follows the radiance."""
    total = mi.luminance(sky) + mi.luminance(ground)
    return dr.select(total > 0.0, mi.luminance(sky) / dr.select(total > 0.0, total, 1.0), 0.5)


def hemisphere_environment_sample(sample, up, p_sky):
    """A world direction drawn uniformly from the sky hemisphere (d·up > 0)
    with probability ``p_sky``, else from the ground one."""
    sky = sample.x < p_sky
    # Reuse the part of sample.x that picked the hemisphere
    u = dr.select(sky, sample.x / p_sky, (sample.x - p_sky) / (1.0 - p_sky))
    local = mi.warp.square_to_uniform_hemisphere(mi.Point2f(dr.clip(u, 0.0, 1.0), sample.y))
    local.z = dr.select(sky, local.z, -local.z)
    return mi.Frame3f(up).to_world(local)


def hemisphere_environment_pdf(d, up, p_sky):
    """Density of :func:`hemisphere_environment_sample`: p_sky/2π above, (1 − p_sky)/2π below."""
    return dr.select(dr.dot(d, up) > 0.0, p_sky, 1.0 - p_sky) * (0.5 * dr.inv_pi)


# ---------------------------------------------------------------- float32 care

def log1p(y):
    """log(1 + y), accurate for small y (Goldberg: y·log(u)/(u − 1), u = 1 + y)."""
    u = 1.0 + y
    return dr.select(u == 1.0, y, dr.log(u) * y / (u - 1.0))


def expm1(x):
    """exp(x) − 1, accurate for small x (Kahan: (u − 1)·x/log(u), u = exp(x))."""
    u = dr.exp(x)
    return dr.select(u == 1.0, x, dr.select(u == 0.0, -1.0, (u - 1.0) * x / dr.log(u)))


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
    the same reason as :func:`phong_versine` (NaN where V + L = 0, in lanes
    that the callers mask)."""
    H = dr.normalize(wi + wo)
    return (dr.square(H.x) + dr.square(H.y)) / (1.0 + H.z)


def specular_versine(lobe: str, wi, wo):
    """1 − the lobe's cosine: 1 − V·R for "phong", 1 − N·H for "blinn_phong"."""
    return phong_versine(wi, wo) if lobe == "phong" else blinn_phong_versine(wi, wo)


def lobe_power(versine, s):
    """max(1 − versine, 0)^s, accurate for sharp lobes and with the lab's limits.

    x^s = exp(s·log1p(−versine)): log1p keeps the versine that rounding x to
    float32 would lose. Limits: x^0 = 1 (also at x <= 0, so s = 0 is uniform
    wherever N·L > 0), and 0^s = 0 for s > 0 with a finite derivative in s
    (no log(0) in the graph)."""
    positive = versine < 1.0
    log_x = log1p(-dr.select(positive, versine, 0.0))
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
    # (s+4)/(2^(-s/2) + s) first: (s+2)(s+4) alone overflows float32 for s > 1.8e19
    return (s + 2.0) * ((s + 4.0) / (dr.exp2(-0.5 * s) + s)) * (0.125 * dr.inv_pi) * cos_theta_o


def course_highlight_albedo(lobe: str, s):
    """Albedo at normal incidence of the course-normalized highlight with
    spec = 1: ∫ cos^s θ/π dω = 2/(s+1) for Phong, and for Blinn-Phong, whose
    N·H is cos(θ/2) there, 8(1 − 2^(−(s+2)/2))/(s+2)."""
    if lobe == "phong":
        return 2.0 / (s + 1.0)
    return 8.0 * (1.0 - dr.exp2(-0.5 * (s + 2.0))) / (s + 2.0)


# ---------------------------------------------------------------- lobe sampling

def _cosine_power_versine(u, s):
    """1 − cos θ of a direction drawn with density (s+1)/(2π)·cos^s θ about an
    axis: cos θ = u^(1/(s+1)), as −expm1(log(u)/(s+1)) so that sharp lobes keep
    their small angles in float32."""
    return -expm1(dr.log(u) / (s + 1.0))


def _about_axis(axis, versine, phi):
    cos_theta = 1.0 - versine
    # safe_sqrt: finite derivative at the axis itself (versine = 0)
    sin_theta = dr.safe_sqrt(versine * (2.0 - versine))
    sin_phi, cos_phi = dr.sincos(phi)
    local = mi.Vector3f(sin_theta * cos_phi, sin_theta * sin_phi, cos_theta)
    return mi.Frame3f(axis).to_world(local)


def cosine_power_pdf(versine, s):
    """(s+1)/(2π)·cos^s θ for 1 − cos θ = ``versine``; 0 beyond 90° (the
    sampler never goes there, even for s = 0)."""
    return dr.select(versine < 1.0, (s + 1.0) * (0.5 * dr.inv_pi) * lobe_power(versine, s), 0.0)


def phong_lobe_sample(wi, sample, s):
    """wo drawn with density (s+1)/(2π)·max(V·R, 0)^s about R = reflect(−V, N)
    (V·R(L) = L·R(V): the lobe is symmetric). May fall below the horizon."""
    R = mi.Vector3f(-wi.x, -wi.y, wi.z)
    return _about_axis(R, _cosine_power_versine(sample.x, s), dr.two_pi * sample.y)


def phong_lobe_pdf(wi, wo, s):
    return cosine_power_pdf(phong_versine(wi, wo), s)


def blinn_phong_lobe_sample(wi, sample, s):
    """wo = reflect(−V, H) with H drawn with density (s+1)/(2π)·(N·H)^s."""
    H = _about_axis(mi.Vector3f(0, 0, 1), _cosine_power_versine(sample.x, s),
                    dr.two_pi * sample.y)
    return 2.0 * dr.dot(wi, H) * H - wi


def blinn_phong_lobe_pdf(wi, wo, s):
    """The half-vector density times the Jacobian 1/(4·|wo·H|)."""
    H = dr.normalize(wi + wo)
    return cosine_power_pdf(blinn_phong_versine(wi, wo), s) / (4.0 * dr.abs(dr.dot(wo, H)))


def specular_lobe_sample(lobe: str, wi, sample, s):
    return (phong_lobe_sample if lobe == "phong" else blinn_phong_lobe_sample)(wi, sample, s)


def specular_lobe_pdf(lobe: str, wi, wo, s):
    return (phong_lobe_pdf if lobe == "phong" else blinn_phong_lobe_pdf)(wi, wo, s)


#: Least share of cosine-weighted samples, also when the diffuse term is off:
#: that lobe covers every direction in which eval can be non-zero (at s = 0 the
#: highlight is x^0 = 1 on the whole lit hemisphere, beyond the Phong lobe).
MIN_COSINE_SHARE = 0.01


def specular_sampling_weight(tex, tint, s, normalization: str, lobe: str, diffuse=True,
                             specular=True):
    """Probability of sampling the highlight's lobe rather than cosine-weighted
    directions, from what each term reflects at normal incidence: luminance(tex)
    for the diffuse term, luminance(tint) times the highlight's albedo
    (:func:`course_highlight_albedo` under the course normalization, 1 under
    the energy one), at most 1 − MIN_COSINE_SHARE."""
    if not specular:
        return mi.Float(0.0)
    # A sampling heuristic: detached, so that gradients treat the choice of
    # lobe as fixed (and 1e-30 colours cannot overflow d(a/(a + b)))
    tex, tint, s = dr.detach(tex), dr.detach(tint), dr.detach(s)
    a_diffuse = mi.luminance(tex) if diffuse else 0.0
    a_specular = mi.luminance(tint)
    if normalization == "course":
        a_specular *= course_highlight_albedo(lobe, s)
    total = a_diffuse + a_specular
    weight = dr.select(total > 0.0, a_specular / dr.select(total > 0.0, total, 1.0),
                       0.0 if diffuse else 1.0)
    return dr.minimum(weight, 1.0 - MIN_COSINE_SHARE)


# ---------------------------------------------------------------- the BSDF

def specular_tint(specular_mode: str, tex, spec):
    """The highlight's colour: spec ("plastic") or tex·spec ("metal")."""
    return spec * tex if specular_mode == "metal" else spec


def course_phong_eval(wi, wo, tex, spec, s, *, specular_mode="plastic", lobe="phong",
                      normalization="course", diffuse=True, specular=True, sampling=None):
    """BSDF × cos θo of the course model in the local frame.

    ``tex`` and ``spec`` are the diffuse and specular reflectances at the point,
    ``s`` the shininess. ``diffuse``/``specular`` (Python bools, decided when
    the kernel is traced) leave a term out of the kernel entirely; ``sampling``
    does not change the value (accepted so that all three functions take the
    same options). Zero where
    the eye or the light is below the surface (diffusePct = 0 ⇒ specPct = 0).
    """
    cos_theta_i, cos_theta_o = wi.z, wo.z
    lit = (cos_theta_i > 0.0) & (cos_theta_o > 0.0)
    value = dr.zeros(mi.Spectrum)

    # ------------------------------- Lambert: tex/π · max(N·L, 0)
    if diffuse:
        value += tex * (dr.inv_pi * cos_theta_o)

    # ------------------------------- highlight: tint · k · max(1 − versine, 0)^s
    if specular:
        highlight = (lobe_power(specular_versine(lobe, wi, wo), s)
                     * specular_normalization(lobe, normalization, s, cos_theta_o))
        value += specular_tint(specular_mode, tex, spec) * highlight

    return dr.select(lit, value, 0.0)


def _highlight_share(tex, spec, s, specular_mode, lobe, normalization, diffuse, specular, sampling):
    if sampling == "cosine":
        return mi.Float(0.0)
    return specular_sampling_weight(tex, specular_tint(specular_mode, tex, spec), s,
                                    normalization, lobe, diffuse, specular)


def course_phong_pdf(wi, wo, tex, spec, s, *, specular_mode="plastic", lobe="phong",
                     normalization="course", diffuse=True, specular=True, sampling="mixture"):
    """Density of :func:`course_phong_sample`'s accepted directions: the
    mixture (1 − p)·cos θo/π + p·(lobe density), p from
    :func:`specular_sampling_weight` ("mixture") or 0 ("cosine"); 0 below
    either horizon."""
    if not (diffuse or specular):
        return dr.zeros(mi.Float, dr.width(wo))
    p = _highlight_share(tex, spec, s, specular_mode, lobe, normalization, diffuse, specular, sampling)
    pdf = (1.0 - p) * (wo.z * dr.inv_pi)
    if specular and sampling == "mixture":
        pdf += p * specular_lobe_pdf(lobe, wi, wo, s)
    return dr.select((wi.z > 0.0) & (wo.z > 0.0), pdf, 0.0)


def course_phong_sample(wi, sample1, sample2, tex, spec, s, *, specular_mode="plastic",
                        lobe="phong", normalization="course", diffuse=True, specular=True,
                        sampling="mixture"):
    """(wo, picked the highlight) from the mixture of :func:`course_phong_pdf`:
    ``sample1`` picks the lobe, ``sample2`` the direction. Directions below the
    horizon are returned as drawn; the caller gives them zero weight."""
    p = _highlight_share(tex, spec, s, specular_mode, lobe, normalization, diffuse, specular, sampling)
    highlight = sample1 < p
    wo = mi.warp.square_to_cosine_hemisphere(sample2)
    if specular and sampling == "mixture":
        wo = dr.select(highlight, specular_lobe_sample(lobe, wi, sample2, s), wo)
    return wo, highlight
