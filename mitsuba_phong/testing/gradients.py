"""AD gradients of a BSDF against central differences."""

from __future__ import annotations

from collections.abc import Sequence

import drjit as dr
import mitsuba as mi
import numpy as np

from .checks import PAIR_COUNT, _eval, _interaction, _pairs

#: Central differences: step h = GRADIENT_STEP · scale, the scale |θ| (1 at
#: θ = 0): a roughness of 0.1 varies the model on a scale of 0.1, not 1 (a
#: step of 2^-7 there was 8% of Ward's α and off by 1.5%). The error is
#: truncation h²/6 · (third derivative of Q) plus rounding: Q is a float64 mean
#: of float32 evals of relative error k·2^-24 (k ~ 100 for sharp lobes), so the
#: difference quotient carries ~k·2^-24·|Q|/h. h = 2^-7 of the scale balances
#: them: truncation ~1e-5 of the gradient times the curvature (scale² · third
#: derivative / first), rounding ~2^-17·k ≈ 1e-3 of |Q|/scale.
GRADIENT_STEP = 2.0 ** -7
#: |AD − FD| <= GRADIENT_RTOL·max(|AD|, |FD|) + GRADIENT_ATOL·|Q|/scale: 1% for
#: the truncation, with room for 1000× a quadratic's curvature, and 2^-10 of
#: the quantity per unit of relative change for the rounding above. A wrong
#: gradient — a detached term, a missing factor — is off by far more.
GRADIENT_RTOL = 1e-2
GRADIENT_ATOL = 2.0 ** -10


def float32_within(value: float, lo: float = -np.inf, hi: float = np.inf) -> float:
    """The float32 nearest ``value`` that lies in [lo, hi]: a parameter is
    stored as a float32, and the plugin's gate compares that to the bounds
    (float32(1.6) > 1.6)."""
    v = np.float32(value)
    if float(v) > hi:  # compared as float64 (numpy would compare float32 with a float in float32)
        v = np.nextafter(v, np.float32(-np.inf))
    if float(v) < lo:
        v = np.nextafter(v, np.float32(np.inf))
    return float(v)


def _scale(theta: float) -> float:
    """The scale a parameter varies the model on: its magnitude (1 at 0)."""
    return abs(theta) or 1.0


def _derivative(quantity, theta: float, bounds, jumps=()):
    """d quantity/dθ by central differences (one-sided, second order, where a
    bound leaves no room on one side); the step as in :data:`GRADIENT_STEP`.
    ``jumps``: values where the quantity is declared to jump: no stencil
    reaches across one (it counts as a bound). (At a jump itself the
    derivative is not defined: check_model does not compare it there.)"""
    lo, hi = bounds
    h = GRADIENT_STEP * _scale(theta)

    def at(t):  # the parameter is a float32: difference the values it takes
        t = float32_within(t, lo, hi)
        return t, quantity(t)

    lo = max([lo] + [j for j in jumps if j < theta])
    hi = min([hi] + [j for j in jumps if j > theta])

    if theta - h >= lo and theta + h <= hi:
        (a, qa), (b, qb) = at(theta - h), at(theta + h)
        return (qb - qa) / (b - a)
    if hi - theta >= theta - lo:  # forward: three points from θ up
        h = min(h, (hi - theta) / 2)
    else:
        h = -min(h, (theta - lo) / 2)
    (t0, q0), (_, q1), (t2, q2) = at(theta), at(theta + h), at(theta + 2 * h)
    step = (t2 - t0) / 2  # h, as the float32 values taken have it
    return (-3 * q0 + 4 * q1 - q2) / (2 * step) if step else 0.0


def check_gradients(bsdf: mi.BSDF, keys: Sequence[str], bounds: dict | None = None,
                    count: int = PAIR_COUNT, seed: int = 5, jumps: dict | None = None) -> dict:
    """For each traversed parameter in ``keys`` (a float or a constant
    colour, moved along (1, 1, 1)), the AD derivative of Q = mean over fixed
    random direction pairs of the sum of eval's channels against central
    differences (:data:`GRADIENT_STEP`, :data:`GRADIENT_RTOL`,
    :data:`GRADIENT_ATOL`). ``bounds``: key -> (min, max) the steps stay
    within; ``jumps``: key -> values where eval is declared to jump (see
    :func:`_derivative`). Returns key -> (AD, FD)."""
    bounds = bounds or {}
    params = mi.traverse(bsdf)
    wi, wo = _pairs(count, seed)
    si = _interaction(wi)
    wo_jit = mi.Vector3f(wo.T.astype(np.float32))
    results = {}
    for key in keys:
        original = type(params[key])(params[key])
        theta = float(np.array(original, dtype=np.float64).ravel()[0])

        def quantity(t):
            params[key] = type(original)(original + (t - theta))
            params.update()
            return float(_eval(bsdf, wi, wo).sum(axis=1).mean())

        try:
            q = quantity(theta)
            fd = _derivative(quantity, theta, bounds.get(key, (-np.inf, np.inf)), (jumps or {}).get(key, ()))
            value = type(original)(original)
            dr.enable_grad(value)
            params[key] = value
            params.update()
            out = bsdf.eval(mi.BSDFContext(), si, wo_jit)
            # AllowNoGrad: a parameter eval does not read (specular_reflectance of
            # a diffuse-only model) has derivative 0, which the differences confirm
            dr.backward(dr.sum(out[0] + out[1] + out[2]) / count,
                        flags=dr.ADFlag.Default | dr.ADFlag.AllowNoGrad)
            ad = float(np.sum(np.array(dr.grad(value), dtype=np.float64)))
        finally:
            params[key] = type(original)(original)  # the value, detached, again
            params.update()
        results[key] = (ad, fd)
        scale = _scale(theta)
        if not (np.isfinite(ad) and abs(ad - fd) <= GRADIENT_RTOL * max(abs(ad), abs(fd))
                + GRADIENT_ATOL * abs(q) / scale):
            raise AssertionError(f"d/d {key} of the mean of eval is {ad:.6g} by AD but {fd:.6g} by "
                                 f"central differences (at {key} = {theta:g}, mean {q:.6g})")
    return results
