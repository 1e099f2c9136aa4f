from __future__ import annotations

import drjit as dr
import mitsuba as mi

from .. import validate
from ._plugin import require_variant

require_variant(__name__)

FALLOFFS = ("none", "inverse_square")
#: Terms the integrator can output as extra channels.
AOVS = ("ambient", "diffuse", "specular", "normal", "position", "albedo")
#: Relative distance (to 1 + |p|) below which a light counts as at the point.
NEAR = 2.0 ** -20


class CourseIntegrator(mi.SamplingIntegrator):
    r"""
    .. _integrator-course:

    Course lighting model (:monosp:`course`)
    ----------------------------------------

    .. pluginparameters::

     * - falloff
       - |string|
       - ``"none"``: a point light of intensity c gives the course's
         tex·c·max(N·L, 0) at any distance, i.e. π·eval·c; ``"inverse_square"``:
         Mitsuba's point light radiometry eval·c/|l − p|², identical to the
         ``direct`` integrator. (Default: ``"none"``)

     * - shadows
       - |bool|
       - Trace a shadow ray to each light; the course has none. (Default: |false|)

     * - aovs
       - |string|
       - Extra output channels: a comma-separated list of ``ambient`` (with
         the background), ``diffuse``, ``specular`` (colour = their sum),
         ``normal``, ``position``, ``albedo``, or ``all``. Channels not asked
         for are not computed. (Default: none)

     * - ambient_samples
       - |int|
       - 0: the analytic two-tone ambient (no rays); N > 0: Monte Carlo ambient
         occlusion with N cosine-distributed rays per sample, which sees what
         hides the environment. (Default: 0)

    Reads the scene: the ambient term comes from its ``hemisphere`` emitters
    (tex·mix(ground, sky, 0.5·(N·up + 1)) with tex the BSDF's diffuse
    reflectance; none: no ambient), the lights are its ``point`` emitters (they
    add up) and V points from the shading point to the sensor. Any BSDF works:
    the light term is π·eval (``falloff="none"``), which for ``course_phong`` is
    the course formula. Rays that miss see the environment. Other emitter types
    are refused by name.
    """

    def __init__(self, props: mi.Properties):
        mi.SamplingIntegrator.__init__(self, props)
        self.falloff = validate.choice("course", props, "falloff", FALLOFFS)
        self.shadows = props.get("shadows", False)
        if not isinstance(self.shadows, bool):
            raise ValueError(f"course: 'shadows' must be a boolean, got {self.shadows!r}")
        aovs = props.get("aovs", "")
        self.aovs = list(AOVS) if aovs == "all" else [a.strip() for a in aovs.split(",") if a.strip()]
        unknown = [a for a in self.aovs if a not in AOVS]
        if unknown:
            raise ValueError(f"course: 'aovs' must be \"all\" or a comma-separated list of "
                             f"{', '.join(AOVS)}, got \"{aovs}\"")
        self.ambient_samples = props.get("ambient_samples", 0)
        if not (isinstance(self.ambient_samples, int) and self.ambient_samples >= 0):
            raise ValueError(f"course: 'ambient_samples' must be an integer >= 0, "
                             f"got {self.ambient_samples!r}")

    def lights(self, scene: mi.Scene):
        """(hemisphere emitters, point emitters) of ``scene``; other types are refused."""
        hemispheres, points = [], []
        for emitter in scene.emitters():
            # By its ambient() method, not isinstance: each variant has its own class
            if callable(getattr(emitter, "ambient", None)):
                hemispheres.append(emitter)
            elif emitter.class_name() == "PointLight":
                points.append(emitter)
            else:
                raise ValueError(f"course: emitter '{emitter.id()}' of type "
                                 f"{emitter.class_name()} is not supported; the course "
                                 f"integrator handles 'point' and 'hemisphere' emitters")
        return hemispheres, points

    def sample(self, scene, sampler, ray, medium=None, active=True):
        # Which terms exist is decided here, in Python, once per trace: a scene
        # without ambient or lights has no code for them in the kernel.
        validate.check_scene(scene)  # Mitsuba's point lights and sensor accept NaN
        hemispheres, points = self.lights(scene)
        ray = mi.Ray3f(ray)
        # primary rays: coherent, and only what shading needs (uv, shading frame)
        si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.UV | mi.RayFlags.ShadingFrame,
                                 coherent=True, active=active)
        hit = active & si.is_valid()
        if any(shape.is_mesh() and shape.has_vertex_normals() for shape in scene.shapes()):
            # Zero or NaN vertex normals leave a mesh point without a shading
            # frame: shade it with the geometric normal (NaN fails the test)
            no_frame = hit & ~(dr.squared_norm(si.sh_frame.n) > 0.5)
            si.sh_frame = dr.select(no_frame, mi.Frame3f(si.n), si.sh_frame)
            si.wi = dr.select(no_frame, si.to_local(-ray.d), si.wi)
        front = hit & (si.wi.z > 0.0)  # one-sided, as Mitsuba's BSDFs
        bsdf = si.bsdf(ray)
        wanted = set(self.aovs)

        # ------------------------------- ambient: tex · mix(ground, sky, ½(N·up + 1))
        ambient_term = dr.zeros(mi.Spectrum)
        tex = bsdf.eval_diffuse_reflectance(si, front) if hemispheres or "albedo" in wanted else None
        if hemispheres:
            if self.ambient_samples:
                ambient = self.occluded_ambient(scene, sampler, si, front, hemispheres)
            else:
                ambient = sum(emitter.ambient(si.sh_frame.n) for emitter in hemispheres)
            ambient_term = dr.select(front, tex * ambient, 0.0)
            for emitter in hemispheres:
                ambient_term += emitter.eval(si, active & ~hit)  # background

        # ------------------------------- point lights: π·eval·c (course) or eval·c/d²
        # one evaluation, or two (diffuse, glossy components, by their flags)
        # when AOVs split them
        contexts = [mi.BSDFContext()]
        if wanted & {"diffuse", "specular"}:
            contexts = [mi.BSDFContext(), mi.BSDFContext()]
            contexts[0].type_mask = +mi.BSDFFlags.Diffuse
            contexts[1].type_mask = +mi.BSDFFlags.Glossy
        light_terms = [dr.zeros(mi.Spectrum) for _ in contexts]
        for emitter in points:
            ds, radiance = emitter.sample_direction(si, mi.Point2f(0.5), front)  # c/d²
            # A light within a few float32 ulps of the point (2^-20·(1 + |p|))
            # has no meaningful direction, and c/d² and its derivative head
            # for overflow there: such a light adds nothing at that point
            near = ds.dist <= NEAR * (1.0 + dr.max(dr.abs(si.p)))
            lit = front & (ds.pdf > 0.0) & ~near
            if self.shadows:
                lit &= ~scene.ray_test(si.spawn_ray_to(ds.p), lit)
            d = dr.select(lit, ds.d, si.n)
            if self.falloff == "none":
                # the light's colour c itself, seen from one unit away (not
                # (c/d²)·d², whose derivative overflows near the light) — or
                # from |l|/16 for a far light: a unit step from |l| = 4e9
                # rounds to nothing in float32
                far = dr.maximum(1.0, dr.max(dr.abs(ds.p)) * 0.0625)
                unit = dr.zeros(mi.Interaction3f)
                unit.p = ds.p - d * far
                unit.time = si.time
                _, c = emitter.sample_direction(unit, mi.Point2f(0.5), lit)
                scale = dr.pi * c * dr.square(far)
            else:
                scale = radiance
            for k, ctx in enumerate(contexts):
                f = bsdf.eval(ctx, si, si.to_local(d), lit)
                light_terms[k] += dr.select(lit, f * scale, 0.0)

        result = ambient_term + sum(light_terms)

        # ------------------------------- AOVs: only those asked for are computed
        channels = {"ambient": ambient_term, "normal": dr.select(hit, si.sh_frame.n, 0.0),
                    "position": dr.select(hit, si.p, 0.0)}
        if tex is not None:
            channels["albedo"] = dr.select(hit, tex, 0.0)
        if len(light_terms) == 2:
            channels["diffuse"], channels["specular"] = light_terms
        aovs = [channel for name in self.aovs for channel in channels[name]]
        return result, hit, aovs

    def aov_names(self):
        return [f"{name}.{axis}" for name in self.aovs
                for axis in ("XYZ" if name in ("normal", "position") else "RGB")]

    def occluded_ambient(self, scene, sampler, si, active, hemispheres):
        """Monte Carlo ambient occlusion: the mean of the environment's radiance
        over ``ambient_samples`` cosine-distributed directions that reach it,
        which is irradiance/π with occlusion (the analytic term without)."""
        def body(i, total, sampler):
            d = si.sh_frame.to_world(mi.warp.square_to_cosine_hemisphere(sampler.next_2d(active)))
            visible = active & ~scene.ray_test(si.spawn_ray(d), active)
            for emitter in hemispheres:
                total += dr.select(visible, emitter.radiance(d), 0.0)
            return i + 1, total, sampler

        # the sampler is loop state: each iteration draws new numbers
        _, total, _ = dr.while_loop(state=(mi.UInt32(0), dr.zeros(mi.Spectrum), sampler),
                                    cond=lambda i, total, sampler: i < self.ambient_samples,
                                    body=body)
        return total / self.ambient_samples

    def to_string(self):
        return (f"CourseIntegrator[falloff=\"{self.falloff}\", shadows={self.shadows}, "
                f"ambient_samples={self.ambient_samples}]")
