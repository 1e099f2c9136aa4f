"""Oren–Nayar's qualitative rough diffuse model, roughness σ in radians."""

from __future__ import annotations

import drjit as dr

from .base import ShadingModel


class OrenNayar(ShadingModel):
    """tex/π·(A + B·max(0, cos(φi − φo))·sin α·tan β)·cos θo with α = max(θi, θo),
    β = min(θi, θo), A = 1 − σ²/(2(σ² + 0.33)), B = 0.45σ²/(σ² + 0.09).
    Reciprocal. Not energy conserving: near grazing incidence the B term
    adds about B/2 while A loses less (σ = 0.11 at 80°: albedo 1.0057 with
    tex = 1, found by check_model's sweep of σ), so it makes no such claim."""

    parameters = {"roughness": 0.5}
    bounds = {"roughness": (0.0, 1.6)}
    reciprocal = True

    def diffuse(self, wi, wo, p):
        s2 = dr.square(p.roughness)
        a, b = 1.0 - 0.5 * s2 / (s2 + 0.33), 0.45 * s2 / (s2 + 0.09)
        sin_i = dr.safe_sqrt(1 - dr.square(wi.z))
        sin_o = dr.safe_sqrt(1 - dr.square(wo.z))
        # cos(φi − φo) from the projected directions (0 where one is the normal)
        cos_phi = dr.select((sin_i > 1e-6) & (sin_o > 1e-6),
                            (wi.x * wo.x + wi.y * wo.y) / dr.maximum(sin_i * sin_o, 1e-12), 0.0)
        # sin α · tan β with α = max(θi, θo), β = min(θi, θo)
        i_larger = wi.z < wo.z
        sin_alpha = dr.select(i_larger, sin_i, sin_o)
        tan_beta = dr.select(i_larger, sin_o / dr.maximum(wo.z, 1e-6), sin_i / dr.maximum(wi.z, 1e-6))
        return p.diffuse_reflectance * dr.inv_pi * (a + b * dr.maximum(cos_phi, 0.0) * sin_alpha * tan_beta) * wo.z
