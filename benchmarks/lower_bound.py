"""Lower bounds for the kernel budget: what an integrator written in Python
pays before any shading model runs. The ``lower_bound`` integrator does one
stage of the course integrator's work and no more:

* ``stage="hit"``: the primary intersection (no surface data asked for) and a
  constant colour where it hits: what any Python ``SamplingIntegrator``
  pays for writing colour to the film;
* ``stage="inputs"``: the inputs of a ``bsdf.eval`` call, with no BSDF called:
  the shading frame, V = ``si.wi`` and L = ``to_local(normalize(l − p))`` for
  each point light, their sum as the colour (else the code would be
  removed as dead);
* ``stage="rays"``: the primary ray and a shadow ray to each point light
  from every hit, a constant colour where the light is seen: the rays
  ``course`` with shadows and ``direct`` both trace (neither skips the
  points that face away from the light, 4 % of the hits on the sphere on
  a plane).

``coherent``: how the primary rays go to Embree: ``"auto"`` (default) as
the course integrator sends them (one by one in a scene of
``course.ONE_BY_ONE`` shapes alone, else as coherent packets:
``course.coherent_primary_rays``), ``"true"``
as coherent packets, ``"false"`` one by one (``traversal.py``).

Bounds for integrators that shade through Mitsuba's BSDF interface and
trace with Mitsuba. The images are meaningless; only the time counts.
Benchmarks only: not part of the package.
"""

import drjit as dr

STAGES = ("hit", "inputs", "rays")
COHERENT = ("auto", "true", "false")


def register(mi):
    """Register ``lower_bound`` for the variant in force."""
    from mitsuba_phong.plugins.course import coherent_primary_rays

    class LowerBound(mi.SamplingIntegrator):
        def __init__(self, props):
            mi.SamplingIntegrator.__init__(self, props)
            self.stage = props.get("stage", "hit")
            if self.stage not in STAGES:
                raise ValueError(f"lower_bound: 'stage' must be one of {', '.join(STAGES)}, "
                                 f"got \"{self.stage}\"")
            self.coherent = props.get("coherent", "auto")
            if self.coherent not in COHERENT:
                raise ValueError(f"lower_bound: 'coherent' must be one of {', '.join(COHERENT)}, "
                                 f"got \"{self.coherent}\"")

        def sample(self, scene, sampler, ray, medium=None, active=True):
            flags = mi.RayFlags.ShadingFrame if self.stage == "inputs" else mi.RayFlags.Minimal
            # "auto": as the course integrator traces its primary rays
            coherent = coherent_primary_rays(scene) if self.coherent == "auto" else self.coherent == "true"
            si = scene.ray_intersect(mi.Ray3f(ray), ray_flags=flags, coherent=coherent, active=active)
            hit = active & si.is_valid()
            colour = mi.Color3f(0.5)
            if self.stage != "hit":  # the lights' positions, read once per trace
                lights = [mi.traverse(e)["position"] for e in scene.emitters()
                          if e.class_name() == "PointLight"]
            if self.stage == "inputs":
                colour = mi.Color3f(si.wi)
                for l in lights:
                    colour += mi.Color3f(si.to_local(dr.normalize(mi.Point3f(l) - si.p)))
            elif self.stage == "rays":
                for l in lights:
                    seen = ~scene.ray_test(si.spawn_ray_to(mi.Point3f(l)), hit)
                    colour = dr.select(seen, colour, 0.0)
            return dr.select(hit, colour, 0.0), hit, []

        def aov_names(self):
            return []

        def to_string(self):
            return f"LowerBound[stage = \"{self.stage}\", coherent = \"{self.coherent}\"]"

    mi.register_integrator("lower_bound", lambda props: LowerBound(props))
