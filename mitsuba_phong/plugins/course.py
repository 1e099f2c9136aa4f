from __future__ import annotations

import gc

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

    #: The choices that change the kernel, name -> choices (the first the
    #: default), each the attribute of that name: the viewer offers them as
    #: switches.
    options = {"falloff": FALLOFFS}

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
        # Python's cyclic collector, run in the middle of this trace (BSDF calls
        # are symbolic, and may be a dr.freeze recording), can free Mitsuba
        # objects of earlier renders, which drjit aborts on (seen in a sweep):
        # it waits until the trace is done
        collecting = gc.isenabled()
        gc.disable()
        try:
            return self.trace(scene, sampler, ray, active)
        finally:
            if collecting:
                gc.enable()

    def trace(self, scene, sampler, ray, active):
        """sample() while the collector waits."""
        # colour = tex·ambient + Σ_lights c·π·eval(V, L): the course formula.
        # Which terms exist is decided here, in Python, once per trace: a scene
        # without ambient or lights has no code for them in the kernel.
        validate.check_scene(scene)  # Mitsuba's point lights and sensor accept NaN
        hemispheres, points = self.lights(scene)
        si, hit = self.shading_point(scene, mi.Ray3f(ray), active)
        front = hit & (si.wi.z > 0.0)  # one-sided, as Mitsuba's BSDFs
        bsdf = si.bsdf(ray)
        wanted = set(self.aovs)
        tex = bsdf.eval_diffuse_reflectance(si, front) if hemispheres or "albedo" in wanted else None

        terms = {"ambient": self.ambient(scene, sampler, si, hit, front, active, tex, hemispheres)}
        # one light term, or two (the BSDF's diffuse and glossy components, by
        # their flags) when AOVs split them
        split = bool(wanted & {"diffuse", "specular"})
        terms.update(self.direct(scene, si, bsdf, front, points, split))
        colour = terms["ambient"] + sum(v for k, v in terms.items() if k != "ambient")

        # ------------------------------- AOVs: only those asked for are computed
        channels = {**terms, "normal": lambda: dr.select(hit, si.sh_frame.n, 0.0),
                    "position": lambda: dr.select(hit, si.p, 0.0),
                    "albedo": lambda: dr.select(hit, tex, 0.0)}
        aovs = [channel for name in self.aovs
                for channel in (channels[name]() if callable(channels[name]) else channels[name])]
        return colour, hit, aovs

    def shading_point(self, scene, ray, active):
        """The primary hit (coherent rays, and only what shading needs: uv and
        the shading frame, aligned with dp/du where a BSDF is anisotropic) and
        whether there is one."""
        flags = mi.RayFlags.UV | mi.RayFlags.ShadingFrame
        if any(shape.bsdf() is not None and mi.has_flag(shape.bsdf().flags(), mi.BSDFFlags.Anisotropic)
               for shape in scene.shapes()):
            flags |= mi.RayFlags.dPdUV  # the tangent frame follows dp/du, not just N
        si = scene.ray_intersect(ray, ray_flags=flags, coherent=True, active=active)
        hit = active & si.is_valid()
        if any(shape.is_mesh() and shape.has_vertex_normals() for shape in scene.shapes()):
            # Zero or NaN vertex normals leave a mesh point without a shading
            # frame: shade it with the geometric normal (NaN fails the test)
            no_frame = hit & ~(dr.squared_norm(si.sh_frame.n) > 0.5)
            si.sh_frame = dr.select(no_frame, mi.Frame3f(si.n), si.sh_frame)
            si.wi = dr.select(no_frame, si.to_local(-ray.d), si.wi)
        return si, hit

    def ambient(self, scene, sampler, si, hit, front, active, tex, hemispheres):
        """tex · mix(ground, sky, ½(N·up + 1)) on surfaces, the environment
        behind them (or occlusion-aware Monte Carlo ambient)."""
        term = dr.zeros(mi.Spectrum)
        if hemispheres:
            if self.ambient_samples:
                ambient = self.occluded_ambient(scene, sampler, si, front, hemispheres)
            else:
                ambient = sum(emitter.ambient(si.sh_frame.n) for emitter in hemispheres)
            term = dr.select(front, tex * ambient, 0.0)
            for emitter in hemispheres:
                term += emitter.eval(si, active & ~hit)  # background
        return term

    def direct(self, scene, si, bsdf, front, points, split: bool) -> dict:
        """The point lights: π·eval·c (``falloff="none"``, the course) or
        eval·c/d² (Mitsuba's radiometry) summed over lights, as {"lights": …}
        or, ``split``, {"diffuse": …, "specular": …} by the BSDF's components."""
        contexts = {"lights": mi.BSDFContext()}
        if split:
            contexts = {"diffuse": mi.BSDFContext(), "specular": mi.BSDFContext()}
            contexts["diffuse"].type_mask = +mi.BSDFFlags.Diffuse
            contexts["specular"].type_mask = +mi.BSDFFlags.Glossy
        terms = {name: dr.zeros(mi.Spectrum) for name in contexts}
        for emitter in points:
            ds, radiance = emitter.sample_direction(si, mi.Point2f(0.5), front)  # c/d²
            # A light within a few float32 ulps of the point (2^-20·(1 + |p|))
            # has no meaningful direction, and c/d² and its derivative head
            # for overflow there: such a light adds nothing at that point
            near = ds.dist <= NEAR * (1.0 + dr.max(dr.abs(si.p)))
            lit = front & (ds.pdf > 0.0) & ~near
            if self.shadows:
                lit &= ~scene.ray_test(si.spawn_ray_to(ds.p), lit)
            L = dr.select(lit, ds.d, si.n)
            if self.falloff == "none":
                # the light's colour c itself, seen from one unit away (not
                # (c/d²)·d², whose derivative overflows near the light) — or
                # from |l|/16 for a far light: a unit step from |l| = 4e9
                # rounds to nothing in float32
                far = dr.maximum(1.0, dr.max(dr.abs(ds.p)) * 0.0625)
                unit = dr.zeros(mi.Interaction3f)
                unit.p = ds.p - L * far
                unit.time = si.time
                _, c = emitter.sample_direction(unit, mi.Point2f(0.5), lit)
                scale = dr.pi * c * dr.square(far)
            else:
                scale = radiance
            for name, ctx in contexts.items():
                f = bsdf.eval(ctx, si, si.to_local(L), lit)
                terms[name] += dr.select(lit, f * scale, 0.0)
        return terms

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


def register():
    """Register ``course`` for the variant in force."""
    mi.register_integrator("course", lambda props: CourseIntegrator(props))
