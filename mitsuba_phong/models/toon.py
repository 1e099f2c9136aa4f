"""Cel shading: Lambert quantized to ``bands`` levels, and a flat highlight of
spec where V·R exceeds ``threshold``. Not energy conserving."""

from __future__ import annotations

import drjit as dr
import mitsuba as mi

from .base import ShadingModel


class Toon(ShadingModel):
    """π·eval = tex·ceil(N·L·bands)/bands + spec·[V·R > threshold]."""

    parameters = {"bands": 3.0, "threshold": 0.95}
    bounds = {"bands": (1.0, 1024.0), "threshold": (-1.0, 1.0)}
    shades_turned_away = True  # N·L and V·R hold for any eye
    #: ceil(N·L·bands) and [V·R > threshold] are steps: no gradient to compare
    nondifferentiable = ("bands", "threshold")

    def diffuse(self, wi, wo, p):
        level = dr.ceil(wo.z * p.bands) / p.bands
        return p.diffuse_reflectance * level * dr.inv_pi

    def specular(self, wi, wo, p):
        R = mi.Vector3f(-wo.x, -wo.y, wo.z)
        return dr.select(dr.dot(R, wi) > p.threshold, p.specular_reflectance, 0.0) * dr.inv_pi
