from __future__ import annotations

import gc

import drjit as dr
import mitsuba as mi

from .. import meshes, validate
from ._plugin import lecture_view, require_variant
from ._shading import SHADINGS, world_evaluation
from .protocol import LabEmitter, LabIntegrator, implements, provides

require_variant(__name__)

FALLOFFS = ("none", "inverse_square")
#: Terms the integrator can output as extra channels.
AOVS = ("ambient", "diffuse", "specular", "normal", "position", "albedo")
#: Of those, the terms of the colour, and the normal.
TERMS = ("ambient", "diffuse", "specular", "normal")
#: Relative distance (to 1 + |p|) below which a light counts as at the point.
NEAR = 2.0 ** -20


def differentiated(scene: mi.Scene, *values) -> bool:
    """Whether a parameter of ``scene`` (``mi.traverse``) or one of ``values``
    (drjit arrays, structs) has gradients enabled, decided in Python when the
    kernel is traced."""
    params = mi.traverse(scene)
    return any(dr.grad_enabled(params[key]) for key in params.keys()) or dr.grad_enabled(*values)


#: Mitsuba's analytic shapes whose primary rays Embree traces faster one by
#: one than as coherent packets, the same hits either way (the time one by
#: one / coherent at 512², 16 spp, on an AMD EPYC: a sphere 0.88, two 0.85, a
#: disk 0.86, a cylinder 0.89; but a rectangle 1.14, a sphere on one 1.00,
#: Jerry's 40k triangles 1.13, the bumpy sphere's mesh 1.22, and only a
#: cube's 12 triangles 0.62: benchmarks/traversal.py). Any other shape in a
#: scene makes its primary rays coherent.
ONE_BY_ONE = ("Sphere", "Disk", "Cylinder")


def coherent_primary_rays(scene: mi.Scene) -> bool:
    """Whether the primary rays of ``scene`` go to Embree as coherent packets:
    unless every shape is one of :data:`ONE_BY_ONE`."""
    return not all(shape.class_name() in ONE_BY_ONE for shape in scene.shapes())


class Surfaces:
    """What a scene's surfaces ask of the kernel, decided in Python once per
    trace (``meshes.scene_shapes``: instances looked through). ``shared``: the
    one BSDF all shapes share (inlined into the kernel), else None: the
    per-lane pointer, whose every call is a virtual function call (arguments
    and parameters through memory), which costs more than a Phong lobe.
    ``two_sided``: "all", "some" or "none" of the BSDFs have a back side
    (``twosided``). ``no_uv``: the meshes without UVs (True: every shape).
    ``world``: the shared BSDF's world-space evaluation
    (``_shading.world_evaluation``: no shading frame), else None (the BSDF
    through the local frame, as Mitsuba calls it). ``coherent``:
    :func:`coherent_primary_rays`."""

    def __init__(self, scene):
        shapes = meshes.scene_shapes(scene)
        bsdfs = [shape.bsdf() for shape in shapes]
        self.shared = bsdfs[0] if bsdfs and all(b is bsdfs[0] for b in bsdfs) else None
        flags = [b.flags() if b is not None else 0 for b in bsdfs]
        backs = [mi.has_flag(f, mi.BSDFFlags.BackSide) for f in flags]
        self.two_sided = "all" if backs and all(backs) else "some" if any(backs) else "none"
        self.anisotropic = any(mi.has_flag(f, mi.BSDFFlags.Anisotropic) for f in flags)
        self.vertex_normals = any(shape.is_mesh() and shape.has_vertex_normals() for shape in shapes)
        no_uv = [shape for shape in shapes if shape.is_mesh() and not shape.has_vertex_texcoords()]
        self.no_uv = True if no_uv and len(no_uv) == len(shapes) else no_uv
        self.world = world_evaluation(self.shared)
        self.coherent = coherent_primary_rays(scene)


@implements(LabIntegrator)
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

     * - shading
       - |string|
       - Where the model is evaluated: ``"pixel"`` at each pixel's hit with the
         interpolated normal (Phong shading, the lecture's fragment shader);
         ``"vertex"`` at the hit triangle's three vertices, the results
         interpolated barycentrically (Gouraud shading; triangle meshes
         only); ``"flat"`` with the face's normal. (Default: ``"pixel"``)

     * - ambient_samples
       - |int|
       - 0: the analytic two-tone ambient (no rays); N > 0: Monte Carlo ambient
         occlusion with N cosine-distributed rays per sample, which sees what
         hides the environment. (Default: 0)

    Every pixel that a front-facing surface covers (its face towards the
    eye) is shaded as the lecture's fragment shader does, also where a
    mesh's interpolated normal turns away from the eye (at silhouettes,
    most of all of coarse meshes): the ambient term there, and the BSDFs
    evaluated in the lecture's view (``_plugin.LECTURE_VIEW``), in which a
    shading model that ``shades_turned_away`` (``course_phong``, ``toon``,
    ``cool_warm``) is cut by max(N·L, 0) only; Mitsuba's own BSDFs stay
    one-sided (no direct light there). Mitsuba's integrators (``path``,
    ``direct``) see every shading model one-sided: black where the eye is below the
    interpolated normal's horizon, as Mitsuba's own BSDFs are. A face's
    front is the side of its shading (vertex) normals, whatever its winding,
    as for Mitsuba's BSDFs; a one-sided BSDF's back is black, under
    ``path`` and ``direct`` too (``meshes.notes`` names closed meshes that
    face inward). A ``twosided`` BSDF is shaded on its back as well (it
    turns to its back side itself; the ambient's N faces the eye), as the
    lecture's shader with back-face culling off. An instance's shapes count
    with their own BSDFs. On a mesh without UVs an anisotropic BSDF's
    tangent is normalize(z × N) of the shading normal N.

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
        self.shading = SHADINGS[validate.choice("course", props, "shading", tuple(SHADINGS))]
        self.shadows = validate.flag("course", props, "shadows", False)
        self.aovs = validate.names("course", props, "aovs", AOVS)
        self.ambient_samples = validate.integer("course", props, "ambient_samples", 0)

    def check(self, scene: mi.Scene):
        """Refuse a scene this integrator cannot render, before any trace: an
        emitter it does not handle, vertex shading without meshes. Returns its
        (hemisphere emitters, point emitters)."""
        lights = self.lights(scene)
        self.shading.check(scene)
        return lights

    def notes(self, scene: mi.Scene) -> list[str]:
        """What a scene written for Mitsuba's own lights shows under this
        integrator that its author may not expect: point lights brighter
        than 2 under ``falloff="none"`` (no 1/d², so a Lambertian surface of
        reflectance 0.5 facing one shows more than 1: white)."""
        if self.falloff != "none":
            return []
        bright = [(emitter.id(), float(dr.max(self.colour(emitter))[0])) for emitter in self.lights(scene)[1]]
        return [f"point light '{name}' has intensity {value:g} and the course integrator's falloff is \"none\" "
                f"(no 1/d²): surfaces it faces come out white; for a scene written for Mitsuba's point lights "
                f"set <string name=\"falloff\" value=\"inverse_square\"/>, or an intensity near 1"
                for name, value in bright if value > 2.0]

    def switches(self) -> dict[str, tuple[list[str], str]]:
        """The choices that change the kernel, name -> (choices, the current
        one): what a viewer offers as switches."""
        return {"falloff": (list(FALLOFFS), self.falloff), "shading": (list(SHADINGS), self.shading.name)}

    def term_aovs(self) -> tuple[str, ...]:
        """The AOVs that show one term of the colour (or the normal) alone:
        what a viewer offers as views."""
        return TERMS

    def lights(self, scene: mi.Scene):
        """(hemisphere emitters, point emitters) of ``scene``; other types are refused."""
        hemispheres, points = [], []
        for emitter in scene.emitters():
            # By its ambient() method, not isinstance: each variant has its own class
            if provides(emitter, LabEmitter):
                hemispheres.append(emitter)
            elif emitter.class_name() == "PointLight":
                points.append(emitter)
            else:
                shape = emitter.get_shape()  # a nested area light has no id: its shape's
                named = (f"emitter '{emitter.id()}'" if emitter.id() else
                         f"the emitter of shape '{shape.id()}'" if shape is not None and shape.id() else
                         "an emitter without an id")
                raise ValueError(f"course: {named} of type {emitter.class_name()} is not supported; "
                                 f"the course integrator handles 'point' and 'hemisphere' emitters")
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
        hemispheres, points = self.check(scene)
        ray = mi.Ray3f(ray)
        surfaces = Surfaces(scene)
        si, hit = self.shading_point(scene, ray, active, surfaces)
        bsdf = surfaces.shared if surfaces.shared is not None else si.bsdf(ray)
        # one light term, or two (the BSDF's diffuse and glossy components, by
        # their flags) when AOVs split them
        split = bool(set(self.aovs) & {"diffuse", "specular"})

        # ------------------- the model at the shading points (one, or a triangle's three)
        # Every pixel a front-facing surface covers is shaded, as the lecture's
        # fragment shader does, also where the interpolated normal turns away
        # from the eye (a mesh's silhouette): front is the face's side, not
        # the shading normal's, and the BSDFs see the lecture's view. A
        # two-sided BSDF's back is shaded too (it sees wi below its horizon
        # and turns to its back side itself); the ambient's N faces the eye
        facing = hit & (dr.dot(si.n, -ray.d) > 0.0)
        front, back = facing, None
        if surfaces.two_sided == "all":
            front, back = hit, hit & ~facing
        elif surfaces.two_sided == "some":
            back = hit & ~facing & mi.has_flag(bsdf.flags(), mi.BSDFFlags.BackSide)
            front = facing | back
        # A packet of lanes none of which shows a front-facing surface runs
        # only the environment's code, one of front-facing surfaces only the
        # surface's (``skip``: a symbolic branch), where nothing in the scene
        # is differentiated (drjit documents derivatives through a branch
        # only along its declared arguments) and the sampler is not drawn
        # from (Monte Carlo ambient: a branch must not change what it does
        # not return). Elsewhere every lane runs both, and the terms add up
        # (the surface's are 0 off the surfaces, the environment's 0 on them)
        skip = not self.ambient_samples and not differentiated(scene, ray)
        # The lights' colours are read now (each a small kernel of its own)
        lights = [(emitter, self.colour(emitter, dr.pi) if self.falloff == "none" else None)
                  for emitter in points]
        # what leaves the surface's code: the terms an AOV shows, else their sum
        names = ["ambient"] + (["diffuse", "specular"] if split else ["lights"])
        separate = bool(set(self.aovs) & set(names))

        def surface():
            terms = {}
            for weight, point, V in self.shading.points(scene, si, ray, hit):
                tex = bsdf.eval_diffuse_reflectance(point, front) if hemispheres else None
                frame = point.sh_frame if back is None else dr.select(
                    back, mi.Frame3f(point.sh_frame.s, -point.sh_frame.t, -point.sh_frame.n), point.sh_frame)
                shaded = {"ambient": self.ambient(scene, sampler, point, frame, front, tex, hemispheres),
                          **self.direct(scene, point, bsdf, front, lights, split, V, surfaces.world, skip)}
                for name, value in shaded.items():
                    value = value if weight is None else weight * value
                    terms[name] = terms[name] + value if name in terms else value
            return terms if separate else {"colour": terms["ambient"] + sum(terms[name] for name in names[1:])}

        zero = dr.zeros(mi.Spectrum, dr.width(hit))  # (made out here: one variable for both sides)

        def environment():  # what the other lanes see: the background, where the ray goes
            seen = [dr.select(active & ~hit, emitter.radiance(ray.d), 0.0) for emitter in hemispheres]
            seen = sum(seen[1:], seen[0]) if seen else zero
            return {name: seen if name == "ambient" else zero for name in names} if separate else {"colour": seen}

        if skip:
            terms = dr.if_stmt(args=(), cond=front, true_fn=surface, false_fn=environment)
        else:
            terms = {name: value + seen for (name, value), seen in zip(surface().items(), environment().values())}
        colour = terms["ambient"] + sum(terms[name] for name in names[1:]) if separate else terms["colour"]

        # ------------------------------- AOVs: only those asked for are computed
        channels = {**terms, "normal": lambda: dr.select(hit, si.sh_frame.n, 0.0),
                    "position": lambda: dr.select(hit, si.p, 0.0),
                    "albedo": lambda: dr.select(hit, bsdf.eval_diffuse_reflectance(
                        si, hit & (si.wi.z > 0.0)), 0.0)}
        aovs = [channel for name in self.aovs
                for channel in (channels[name]() if callable(channels[name]) else channels[name])]
        return colour, hit, aovs

    def shading_point(self, scene, ray, active, surfaces):
        """The primary hit (coherent rays, and only what shading needs: uv and
        the shading frame, aligned with dp/du where a BSDF is anisotropic;
        on a mesh without UVs, whose dp/du is each triangle's own, with the
        shading normal and world +z: the sphere's circles of latitude) and
        whether there is one. A mesh's face normal si.n is turned to its
        shading normal's side (its front, whatever its winding)."""
        flags = mi.RayFlags.UV | mi.RayFlags.ShadingFrame
        if surfaces.anisotropic:
            flags |= mi.RayFlags.dPdUV  # the tangent frame follows dp/du, not just N
        si = scene.ray_intersect(ray, ray_flags=flags, coherent=surfaces.coherent, active=active)
        hit = active & si.is_valid()
        if surfaces.vertex_normals:
            # Zero or NaN vertex normals leave a mesh point without a shading
            # frame: shade it with the geometric normal (NaN fails the test)
            no_frame = hit & ~(dr.squared_norm(si.sh_frame.n) > 0.5)
            si.sh_frame = dr.select(no_frame, mi.Frame3f(si.n), si.sh_frame)
            si.n = dr.mulsign(si.n, dr.dot(si.n, si.sh_frame.n))
            si.wi = dr.select(no_frame, si.to_local(-ray.d), si.wi)
        if surfaces.anisotropic and surfaces.no_uv:
            n = si.sh_frame.n
            on = hit if surfaces.no_uv is True else \
                dr.any_nested([si.shape == mi.ShapePtr(mesh) for mesh in surfaces.no_uv]) & hit
            across = dr.square(n.x) + dr.square(n.y)  # 0 at the poles: any tangent there
            s = dr.select(across > 1e-24, mi.Vector3f(-n.y, n.x, 0.0) * dr.rsqrt(across),
                          mi.Frame3f(n).s)
            si.sh_frame = dr.select(on, mi.Frame3f(s, dr.cross(n, s), n), si.sh_frame)
            si.wi = dr.select(on, si.to_local(-ray.d), si.wi)
        return si, hit

    def ambient(self, scene, sampler, si, frame, front, tex, hemispheres):
        """tex · mix(ground, sky, ½(N·up + 1)) on surfaces (or occlusion-aware
        Monte Carlo ambient), N = ``frame.n`` (the shading normal, turned to
        the eye on a two-sided surface's back)."""
        if not hemispheres:
            return dr.zeros(mi.Spectrum)
        if self.ambient_samples:
            ambient = self.occluded_ambient(scene, sampler, si, frame, front, hemispheres)
        else:
            ambient = sum(emitter.ambient(frame.n) for emitter in hemispheres)
        return dr.select(front, tex * ambient, 0.0)

    def direct(self, scene, si, bsdf, front, lights, split: bool, V, world, skip: bool) -> dict:
        """The point lights, ``lights``: (emitter, π·c or None) pairs: π·eval·c
        (``falloff="none"``, the course) or eval·c/d² (Mitsuba's radiometry,
        where the colour is None) summed over lights, as {"lights": …} or,
        ``split``, {"diffuse": …, "specular": …} by the BSDF's components.
        eval from world-space V and L by ``world`` where it is given (see
        :class:`Surfaces`), else ``bsdf.eval`` of ``to_local(L)``. ``skip``:
        the code runs inside a branch, where nothing is differentiated."""
        contexts = {"lights": lecture_view(mi.BSDFContext())}
        if split:
            contexts = {"diffuse": mi.BSDFContext(), "specular": mi.BSDFContext()}
            contexts["diffuse"].type_mask = +mi.BSDFFlags.Diffuse
            contexts["specular"].type_mask = +mi.BSDFFlags.Glossy
            contexts = {name: lecture_view(ctx) for name, ctx in contexts.items()}
        terms = {name: dr.zeros(mi.Spectrum) for name in contexts}
        for emitter, scale in lights:
            ds, radiance = emitter.sample_direction(si, mi.Point2f(0.5), front)  # c/d²
            # A light within a few float32 ulps of the point (2^-20·(1 + |p|))
            # has no meaningful direction, and c/d² and its derivative head
            # for overflow there: such a light adds nothing at that point
            near = ds.dist <= NEAR * (1.0 + dr.max(dr.abs(si.p)))
            lit = front & (ds.pdf > 0.0) & ~near
            if self.shadows:
                lit &= ~scene.ray_test(si.spawn_ray_to(ds.p), lit)
            # An unlit lane's L is never used, but under AD a NaN there would
            # reach the derivatives through the selects
            L = ds.d if skip else dr.select(lit, ds.d, si.n)
            scale = radiance if scale is None else scale
            for name, ctx in contexts.items():
                f = world(ctx, si, V, L, lit) if world is not None else bsdf.eval(ctx, si, si.to_local(L), lit)
                terms[name] += dr.select(lit, f * scale, 0.0)
        return terms

    @staticmethod
    def colour(emitter, factor=1.0):
        """``factor`` times a point light's colour c: its radiance seen from one unit away (not
        (c/d²)·d², whose derivative overflows near the light), or from |l|/16
        for a far light (a unit step from |l| = 4e9 rounds to nothing in
        float32). Mitsuba's point light shines alike in all directions: c is
        queried once, at width 1, and evaluated now (a tiny kernel of its
        own; left lazy, its operations would run in every lane of the render
        kernel)."""
        l = emitter.sample_direction(dr.zeros(mi.Interaction3f), mi.Point2f(0.5))[0].p
        far = dr.maximum(1.0, dr.max(dr.abs(l)) * 0.0625)
        unit = dr.zeros(mi.Interaction3f)
        unit.p = l - mi.Vector3f(far, 0.0, 0.0)
        _, c = emitter.sample_direction(unit, mi.Point2f(0.5))
        c = factor * (c * dr.square(far))
        dr.eval(c)
        return c

    def aov_names(self):
        return [f"{name}.{axis}" for name in self.aovs
                for axis in ("XYZ" if name in ("normal", "position") else "RGB")]

    def occluded_ambient(self, scene, sampler, si, frame, active, hemispheres):
        """Monte Carlo ambient occlusion: the mean of the environment's radiance
        over ``ambient_samples`` cosine-distributed directions that reach it,
        which is irradiance/π with occlusion (the analytic term without)."""
        def body(i, total, sampler):
            d = frame.to_world(mi.warp.square_to_cosine_hemisphere(sampler.next_2d(active)))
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
        return (f"CourseIntegrator[falloff=\"{self.falloff}\", shading=\"{self.shading.name}\", "
                f"shadows={self.shadows}, "
                f"ambient_samples={self.ambient_samples}]")


def register():
    """Register ``course`` for the variant in force."""
    mi.register_integrator("course", lambda props: CourseIntegrator(props))
