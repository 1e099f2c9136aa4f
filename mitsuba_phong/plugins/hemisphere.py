from __future__ import annotations

import drjit as dr
import mitsuba as mi

from .. import ambient, validate
from ._plugin import require_variant
from .protocol import LabEmitter, implements

require_variant(__name__)

#: Distance at which sampled directions place their point: Mitsuba 3.9 does not
#: call set_scene() on Python emitters, so the scene's bounding sphere is
#: unknown. Shadow rays see geometry up to this far from the shading point.
FAR = 1e6


@implements(LabEmitter)
class Hemisphere(mi.Emitter):
    r"""
    .. _emitter-hemisphere:

    Two-tone hemisphere environment (:monosp:`hemisphere`)
    ------------------------------------------------------

    .. pluginparameters::

     * - sky
       - |rgb|
       - Radiance of directions d with d·up > 0; channels in [0, 1e9]. (Default: 1.0)
       - |exposed|, |differentiable|

     * - ground
       - |rgb|
       - Radiance of the other directions; channels in [0, 1e9]. (Default: 0.0)
       - |exposed|, |differentiable|

     * - up
       - |vector|
       - Direction separating sky from ground; normalized. (Default: (0, 1, 0))
       - |exposed|

    An infinitely distant environment usable by Mitsuba's ``path`` and
    ``direct`` integrators. The ``course`` integrator reads it as the course's
    ambient term mix(ground, sky, 0.5·(N·up + 1)), which is the exact
    irradiance/π this environment gives an unoccluded surface.
    Directions are importance-sampled: uniformly within the sky or the ground
    hemisphere, chosen by their share of luminance, so the density follows the
    radiance. Light tracing (``ptracer``) is not supported: Mitsuba does not
    give a Python emitter the scene bounds.
    """

    def __init__(self, props: mi.Properties):
        mi.Emitter.__init__(self, props)
        # checked, with up, by the gate that parameters_changed() runs
        self.m_sky = mi.Color3f(mi.ScalarColor3f(props.get("sky", 1.0)))
        self.m_ground = mi.Color3f(mi.ScalarColor3f(props.get("ground", 0.0)))
        up = mi.ScalarVector3f(props.get("up", mi.ScalarVector3f(0, 1, 0)))
        self.m_up = mi.Vector3f(up)
        self.m_gate = validate.Gate("hemisphere", {"sky": validate.RADIANCE,
                                                   "ground": validate.RADIANCE, "up": validate.UP})
        self.m_flags = mi.EmitterFlags.Infinite | mi.EmitterFlags.SpatiallyVarying
        self.parameters_changed()

    def parameters_changed(self, keys=()):
        self.m_gate.check(self, keys)  # params.update() passes the same checks as the XML
        # Derived state: the unit up vector and the share of sky samples
        # scaled first by the power of two nearest its largest component: the
        # squared length of 1e20 or 1e-20 over- or underflows float32, and
        # dividing by 1e38 itself goes through a reciprocal that flushes to 0
        exponent = dr.clip(dr.floor(dr.log2(dr.max(dr.abs(self.m_up)))), -126.0, 126.0)
        scale = dr.exp2(-exponent)
        self.m_up_unit = dr.normalize(self.m_up * scale)
        self.m_sky_weight = ambient.sky_sampling_weight(self.m_sky, self.m_ground)
        dr.make_opaque(self.m_sky, self.m_ground, self.m_up_unit, self.m_sky_weight)

    def traverse(self, callback: mi.TraversalCallback):
        callback.put("sky", self.m_sky, +mi.ParamFlags.Differentiable)
        callback.put("ground", self.m_ground, +mi.ParamFlags.Differentiable)
        callback.put("up", self.m_up, +mi.ParamFlags.NonDifferentiable)

    # ---------------------------------------------------------------- radiance

    def radiance(self, d):
        """Radiance arriving from world direction ``d``."""
        return dr.select(dr.dot(d, self.m_up_unit) > 0.0, self.m_sky, self.m_ground)

    def ambient(self, N):
        """The course's ambient for world normals ``N``."""
        return ambient.hemisphere_ambient(N, self.m_up_unit, self.m_sky, self.m_ground)

    def eval(self, si, active=True):
        # si.wi points away from the environment
        return dr.select(active, self.radiance(-si.wi), 0.0)

    # ---------------------------------------------------------------- sampling

    def sample_direction(self, it, sample, active=True):
        d = ambient.hemisphere_environment_sample(sample, self.m_up_unit, self.m_sky_weight)
        pdf = self.pdf(d)
        ds = mi.DirectionSample3f(
            p=it.p + d * FAR, n=-d, uv=sample, time=it.time, pdf=pdf,
            delta=mi.Bool(False), d=d, dist=mi.Float(FAR), emitter=mi.EmitterPtr(self))
        valid = active & (pdf > 0.0)
        return ds, dr.select(valid, self.radiance(d) / dr.select(valid, pdf, 1.0), 0.0)

    def pdf(self, d):
        """Density of sampled world directions ``d``."""
        return ambient.hemisphere_environment_pdf(d, self.m_up_unit, self.m_sky_weight)

    def pdf_direction(self, it, ds, active=True):
        return dr.select(active, self.pdf(ds.d), 0.0)

    def eval_direction(self, it, ds, active=True):
        return dr.select(active, self.radiance(ds.d), 0.0)

    def to_string(self):
        return (f"Hemisphere[\n  sky = {self.m_sky},\n  ground = {self.m_ground},\n"
                f"  up = {self.m_up}\n]")


def register():
    """Register ``hemisphere`` for the variant in force."""
    mi.register_emitter("hemisphere", lambda props: Hemisphere(props))
