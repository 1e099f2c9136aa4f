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


class ExactPower:
    """x^s by :func:`power`: drjit's ``exp`` and ``log`` (about 73 of the
    highlight's 80 operations), within a few float32 ulps of x^s."""

    name = "exact"

    def __call__(self, versine, s):
        return power(versine, s)


class FastPower:
    """x^s = 2^(s·log2 x) by two polynomials, about half the operations of
    :class:`ExactPower`, within :meth:`bound` of x^s for every s in [0, 1e6].

    log2 x: where x = 1 − v >= √½, log2(1 + r) = r·P(r) at r = −v itself (no
    rounding of 1 − v: the sharp lobes' angles survive); below, x = m·2^e
    with m in [√½, √2) from its bits, log2 x = e + r·P(r) at r = m − 1
    (exact). P: degree 7 in r on [√½ − 1, √2 − 1], fitted to log2(1 + r)/r
    near minimax (relative least squares on Chebyshev nodes, reweighted by
    Lawson's iteration), float32 coefficients.
    2^y, y <= 0: y = n + f with n = floor(y), 2^f = 1 + f·Q(f) with Q of
    degree 4 fitted so to (2^f − 1)/f on [0, 1) (exact at f = 0: the
    mirror direction gives 1), times 2^n put into the exponent bits
    (0 below 2^-126, where drjit flushes anyway).
    The limits are :func:`power`'s: x^0 = 1, 0^s = 0 for s > 0."""

    name = "fast"
    #: log2(1 + r)/r on [√½ − 1, √2 − 1], lowest degree first.
    LOG2 = (1.442694902420044, -0.7213528156280518, 0.48092323541641235, -0.3602396249771118,
            0.28709882497787476, -0.2488771378993988, 0.23404155671596527, -0.14580978453159332)
    #: (2^f − 1)/f on [0, 1), lowest degree first.
    EXP2 = (0.6931475400924683, 0.24020883440971375, 0.05564865842461586, 0.009213076904416084,
            0.0017814316088333726)
    #: Largest relative errors of the float32 evaluation of log2 x and of 2^f
    #: (measured densely against float64 over their whole intervals, including
    #: Horner's roundings: tests/test_lobes.py measures them again).
    LOG2_ERROR = 6.0e-7
    EXP2_ERROR = 4.0e-7

    def __call__(self, versine, s):
        positive = versine < 1.0
        x = 1.0 - versine
        near = versine <= 1.0 - 0.7071067811865476  # x >= √½: r = −v exactly
        bits = dr.reinterpret_array(mi.UInt32, x)
        e = mi.Int32(bits >> 23) - 127
        m = dr.reinterpret_array(mi.Float, (bits & 0x007FFFFF) | 0x3F800000)  # in [1, 2)
        high = m > 1.4142135623730951
        m = dr.select(high, 0.5 * m, m)
        e = dr.select(high, e + 1, e)
        r = dr.select(near, -versine, m - 1.0)
        log2_x = dr.select(near, 0.0, mi.Float(e)) + r * _horner(r, self.LOG2)
        y = dr.maximum(s * log2_x, -127.0)
        n = dr.floor(y)
        f = y - n
        two_f = 1.0 + f * _horner(f, self.EXP2)
        two_n = dr.reinterpret_array(mi.Float, mi.UInt32(dr.maximum(mi.Int32(n) + 127, 0)) << 23)
        return dr.select(s == 0.0, 1.0, dr.select(positive, two_f * two_n, 0.0))

    def bound(self, value) -> float:
        """The relative error bound of a result ``value`` (float64 arrays
        welcome): the polynomials' errors, the error of log2 x amplified s
        times in y = s·log2 x (|y| = −log2 value), and the rounding of y."""
        import numpy as np

        magnitude = -np.log2(np.maximum(np.asarray(value, dtype=np.float64), 2.0 ** -149))
        u = 2.0 ** -24
        return self.EXP2_ERROR + np.log(2.0) * magnitude * (self.LOG2_ERROR + u) + u


def _horner(x, coefficients):
    result = mi.Float(coefficients[-1])
    for c in reversed(coefficients[:-1]):
        result = dr.fma(result, x, c)
    return result


#: The highlight's powers by their property value (course_phong's ``highlight``).
POWERS = {p.name: p for p in (ExactPower(), FastPower())}


# ---------------------------------------------------------------- x^s with fewer operations

#: Cephes' float32 log(1 + r) = r − r²/2 + r³·P(r) and e^t = 1 + t + t²·Q(t), the
#: polynomials of drjit's own ``log`` and ``exp``, lowest degree first.
_LOG1P = (3.3333331174e-1, -2.4999993993e-1, 2.0000714765e-1, -1.6668057665e-1, 1.4249322787e-1,
          -1.2420140846e-1, 1.1676998740e-1, -1.1514610310e-1, 7.0376836292e-2)
_EXP = (5.0000001201e-1, 1.6666665459e-1, 4.1665795894e-2, 8.3334519073e-3, 1.3981999507e-3,
        1.9875691500e-4)


def _estrin(x, coefficients):
    """The polynomial by Estrin's scheme, in drjit's order of operations."""
    c = list(coefficients)
    while len(c) > 1:
        pairs = [dr.fma(x, c[2 * i + 1], c[2 * i]) for i in range(len(c) // 2)]
        c, x = pairs + c[len(pairs) * 2:], dr.square(x)
    return c[0]


def log1m(v):
    """log(1 − v) for v in [0, 1) (anything at v >= 1: mask it), by the
    polynomial of drjit's ``log`` without its special cases (no zero,
    negative, infinite or NaN arguments here): at r = −v itself where
    1 − v >= √½ (no rounding of 1 − v), else at r = x·2^−k − 1 with
    x = 1 − v = (1 + r)·2^k, 1 + r in [√½, √2) (a product: derivatives pass)."""
    x = 1.0 - v
    near = v <= 1.0 - 0.7071067811865476
    bits = dr.reinterpret_array(mi.UInt32, x)
    k = mi.Int32(bits >> 23) - dr.select((bits & 0x007FFFFF) >= 0x003504F3, 126, 127)  # 1.m >= √2: one up
    r = dr.select(near, -v, dr.fma(x, dr.reinterpret_array(mi.Float, mi.UInt32(127 - k) << 23), -1.0))
    e = dr.select(near, 0.0, mi.Float(k))
    z = dr.square(r)
    y = dr.fma(e, -2.121944400546905827679e-4, _estrin(r, _LOG1P) * (r * z))
    return dr.fma(e, 0.693359375, r + dr.fma(-0.5, z, y))


def exp_nonpositive(y):
    """e^y for y <= 0: drjit's ``exp`` (the same operations and bits) without
    its overflow branch; 0 below −88.38."""
    n = dr.floor(dr.fma(1.4426950408889634, y, 0.5))
    t = dr.fma(n, 2.12194440e-4, dr.fma(n, -0.693359375, y))
    z = dr.fma(_estrin(t, _EXP), dr.square(t), t + 1.0)
    return dr.select(y < -88.3762588501, 0.0, z * dr.reinterpret_array(mi.Float, mi.UInt32(mi.Int32(n) + 127) << 23))


def lean_power(versine, s):
    """:func:`power` in fewer operations (96 against 115 in a kernel of its
    own): exp(s·log1m(versine)) by :func:`log1m` and :func:`exp_nonpositive`,
    within about 3 float32 ulps of x^s relative to 1 + |s·log x| (as
    :func:`power`); the same limits. Where derivatives are asked for
    (``dr.grad_enabled``) it is :func:`power`, whose derivatives are drjit's."""
    if dr.grad_enabled(versine) or dr.grad_enabled(s):
        return power(versine, s)
    return dr.select(versine < 1.0, exp_nonpositive(s * log1m(versine)), dr.select(s == 0.0, 1.0, 0.0))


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

    def versine_world(self, d):
        """:meth:`versine` from world-space directions (``d``: a
        :class:`~mitsuba_phong.models.base.WorldDirections`): R = 2(N·L)N − L,
        ½‖R − V‖², no shading frame."""
        return 0.5 * dr.squared_norm(dr.fma(2.0 * d.cos_o, d.n, -d.wo) - d.wi)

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
        """1 − N·H, formed as (H.x² + H.y²)/(1 + H.z) where N·H > 0 for the
        reason of :meth:`PhongLobe.versine`, and 1 − H.z (>= 1: no
        highlight) elsewhere; 1 where V + L = 0 (an eye below the horizon,
        opposite the light: no half vector)."""
        h = wi + wo
        length2 = dr.squared_norm(h)
        H = h * dr.rsqrt(dr.select(length2 > 0.0, length2, 1.0))
        up = H.z > 0.0
        versine = dr.select(up, (dr.square(H.x) + dr.square(H.y)) / (1.0 + dr.maximum(H.z, 0.0)), 1.0 - H.z)
        return dr.select(length2 > 0.0, versine, 1.0)

    def versine_world(self, d):
        """:meth:`versine` from world-space directions: H's part across N,
        H − (N·H)N, in place of (H.x, H.y)."""
        h = d.wi + d.wo
        length2 = dr.squared_norm(h)
        H = h * dr.rsqrt(dr.select(length2 > 0.0, length2, 1.0))
        c = dr.dot(d.n, H)
        across = dr.squared_norm(dr.fma(-c, d.n, H))
        versine = dr.select(c > 0.0, across / (1.0 + dr.maximum(c, 0.0)), 1.0 - c)
        return dr.select(length2 > 0.0, versine, 1.0)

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
