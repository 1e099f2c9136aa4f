"""Hard cases: values and gradients stay finite, and take the documented limits."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import helpers as h
import reference as ref

COMBOS = [(mode, lobe, norm) for mode in ["plastic", "metal"] for lobe in ["phong", "blinn_phong"]
          for norm in ["course", "energy"]]
SPECIAL_S = [0.0, 1e-6, 1.0, 1e4, 1e6]


def finite(*values):
    return all(np.all(np.isfinite(np.array(v))) for v in values)


def model_outputs(mi, wi, wo, tex, spec, s, u1, u2, mode, lobe, norm, mode_ad):
    """eval, pdf and a sampled direction of the maths, with AD on the
    reflectances, the shininess and both directions (per lane)."""
    import drjit as dr

    from mitsuba_phong.models import CoursePhong, ShadingPoint

    wi, wo = mi.Vector3f(wi.T), mi.Vector3f(wo.T)
    tex, spec, s = mi.Color3f(tex.T), mi.Color3f(spec.T), mi.Float(s)
    inputs = [wi, wo, tex, spec, s]
    dr.enable_grad(*inputs)
    model = CoursePhong(specular_mode=mode, lobe=lobe, normalization=norm)
    p = ShadingPoint(diffuse_reflectance=tex, specular_reflectance=spec, shininess=s)
    value = model.value(wi, wo, p)
    pdf = model.density(wi, wo, p)
    sampled, _ = model.sample(wi, mi.Float(u1), mi.Point2f(u2.T), p, True, True)
    outputs = [value, pdf, sampled]
    if mode_ad == "reverse":
        dr.backward(dr.sum(value) + pdf + dr.sum(sampled))
        grads = [dr.grad(x) for x in inputs]
    else:
        grads = []
        for x in inputs:
            dr.forward(x, dr.ADFlag.ClearEdges if x is inputs[-1] else dr.ADFlag.ClearInterior)
            grads += [dr.grad(o) for o in outputs]
    return outputs, grads


LANES = 1024
SPECIAL_DIRECTIONS = np.array([[0, 0, 1], [1, 0, 0], [0, 0, -1], [0, 0, 0], [0.6, 0, 0.8],
                               [-0.6, 0, 0.8], [1, 0, 1e-7]], np.float32)
SPECIAL_COLOURS = [0.0, 1e-30, 1.0, 1e6]


def configurations(seed, special):
    """LANES random configurations; a share ``special`` of each input replaced
    by a hard value (axis, grazing, below the horizon, zero vectors, the
    special shininesses, black, tiny and huge colours, samples at 0 and 1)."""
    rng = np.random.default_rng(seed)

    def mixed(random, specials):
        pick = rng.random(len(random)) < special
        chosen = np.asarray(specials)[rng.integers(0, len(specials), len(random))]
        random[pick] = chosen[pick]
        return random

    def directions():
        v = rng.normal(size=(LANES, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        return mixed(v.astype(np.float32), SPECIAL_DIRECTIONS)

    wi, wo = directions(), directions()
    wo[::3] = wi[::3] * np.array([-1, -1, 1], np.float32)  # exact mirror: V = R
    wo[1::7] *= np.float32(1 + 2 ** -22)  # |wo| a few ulps above 1: V·R just outside [-1, 1]
    s = mixed(10 ** rng.uniform(-6, 6, LANES), SPECIAL_S)
    colours = mixed(rng.random((LANES, 6)), np.array(SPECIAL_COLOURS)[:, None] * np.ones(6))
    u = mixed(rng.random((LANES, 3)), np.array([[0, 0, 0], [1 - 2 ** -24] * 3]))
    return wi, wo, s, colours, u


@settings(max_examples=10, derandomize=True, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), special=st.floats(0.05, 0.5))
def test01_randomized_sweep_is_finite(mi, seed, special):
    """10 examples × 1024 configurations × 8 models, gradients forward and
    reverse: no NaN or Inf in eval, pdf, sampled directions, or any of their
    gradients with respect to both directions, both colours and s."""
    wi, wo, s, colours, u = configurations(seed, special)
    assert len(np.unique(np.column_stack([wi, wo, s]), axis=0)) > 0.9 * LANES
    for mode, lobe, norm in COMBOS:
        for mode_ad in ["reverse", "forward"]:
            outputs, grads = model_outputs(mi, wi, wo, colours[:, :3], colours[:, 3:], s,
                                           u[:, 0], u[:, 1:], mode, lobe, norm, mode_ad)
            assert finite(*outputs), (mode, lobe, norm, "values")
            assert finite(*grads), (mode, lobe, norm, mode_ad, "gradients")


# ---------------------------------------------------------------- rendered hard cases

TEX, SPEC, C = [0.6, 0.4, 0.3], [0.5, 0.5, 0.5], [1.0, 0.9, 0.8]
INTEGRATORS = {
    "course": {"type": "course"},
    "course, inverse_square, shadows": {"type": "course", "falloff": "inverse_square", "shadows": True},
    "direct": {"type": "direct"},
    "path": {"type": "path", "max_depth": 3},
}
GRADIENT_KEYS = ["plane.bsdf.diffuse_reflectance.value", "plane.bsdf.specular_reflectance.value",
                 "plane.bsdf.shininess", "light.position"]


def plane(mi, s=16.0, to_world=None, **bsdf):
    return {"type": "rectangle", "to_world": to_world or mi.ScalarTransform4f().scale(4),
            "bsdf": dict({"type": "course_phong", "shininess": s, "diffuse_reflectance": h.rgb(TEX),
                          "specular_reflectance": h.rgb(SPEC)}, **bsdf)}


def hard_scene(mi, integrator, shapes, light, eye, target, size=9):
    d = {"type": "scene", "integrator": INTEGRATORS[integrator],
         "sensor": h.sensor(mi, eye=eye, target=target, width=size, height=size),
         "light": h.point_light(light, C),
         "env": {"type": "hemisphere", "sky": h.SKY, "ground": h.GROUND}}
    d.update(shapes)
    return d


def render_and_differentiate(mi, scene_dict, forward=True):
    """The image, reverse-mode gradients of its sum with respect to each of
    GRADIENT_KEYS, and (forward=True) forward-mode gradient images."""
    import drjit as dr

    scene = mi.load_dict(scene_dict)
    params = mi.traverse(scene)
    keys = [k for k in GRADIENT_KEYS if k in params]
    for k in keys:
        dr.enable_grad(params[k])
    params.update()
    image = mi.render(scene, params, spp=1)
    dr.backward(dr.sum(image))
    reverse = {k: np.array(dr.grad(params[k])) for k in keys}
    forwards = {}
    if forward:
        for k in keys:
            for other in keys:
                dr.disable_grad(params[other])
            dr.enable_grad(params[k])
            params.update()
            image_k = mi.render(scene, params, spp=1)
            dr.forward(params[k])
            forwards[k] = np.array(dr.grad(image_k))
    return np.array(image), reverse, forwards


def assert_finite_everywhere(mi, make_scene):
    """Every integrator gives a finite image and finite gradients, reverse and
    forward mode."""
    images = {}
    for name in INTEGRATORS:
        image, reverse, forwards = render_and_differentiate(mi, make_scene(name))
        assert np.all(np.isfinite(image)), (name, "image")
        for k, g in {**reverse, **forwards}.items():
            assert np.all(np.isfinite(g)), (name, k)
        images[name] = image
    return images


def expected_on_plane(mi, eye, light, s, size=9, target=(0, 0, 0)):
    o, d = h.rays(np.asarray(eye, float), size, size, target)
    _, hit, p, N, _ = ref.intersect_rectangle(o, d, np.diag([4.0, 4.0, 4.0, 1.0]))
    material = ref.Material(tex=np.array(TEX), spec=np.array(SPEC), shininess=s)
    return hit, p, N, ref.shade(p, N, np.asarray(eye, float), material, [(light, C)], h.SKY, h.GROUND)


@pytest.mark.parametrize("s", [0.0, 1e-6, 1e4, 1e6])
def test02_extreme_shininess_at_the_exact_mirror(mi, s):
    """Light straight above the plane, eye straight above: the centre pixel is
    the exact mirror direction V = R (x = 1, x^s = 1 for every s). Elsewhere:
    s = 0 is a highlight of spec·c wherever N·L > 0; s = 1e-6 nearly so; s = 1e4
    and 1e6 confine it to the centre. All pixels match the float64 closed form."""
    eye, light = [0.0, 0.0, 3.0], [0.0, 0.0, 2.0]
    images = assert_finite_everywhere(mi, lambda name: hard_scene(
        mi, name, {"plane": plane(mi, s)}, light, eye, (0, 0, 0)))
    hit, p, N, expected = expected_on_plane(mi, eye, light, s)
    image = images["course"]
    centre = np.array(TEX) * (0.5 * (np.array(h.SKY) + np.array(h.GROUND)) + np.array(C)) + np.array(SPEC) * C
    np.testing.assert_allclose(image[4, 4], centre, rtol=4 * 2.0 ** -23)
    V, L = ref.normalize(np.asarray(eye) - p), ref.normalize(np.asarray(light) - p)
    tolerance = h.ABSOLUTE + h.highlight_tolerance(N, V, L, s, "phong", np.array(SPEC) * C)
    assert np.all(np.abs(image - expected)[hit] <= tolerance[hit])


def test03_grazing_light_and_grazing_view(mi):
    """A light in the plane of the surface (N·L = 0 exactly) adds neither
    diffuse nor highlight: the plane shows tex·ambient. An eye 1e-3 above the
    plane sees it at grazing angles: finite values and gradients."""
    eye, light = [0.0, 0.0, 3.0], [3.0, 0.5, 0.0]
    images = assert_finite_everywhere(mi, lambda name: hard_scene(
        mi, name, {"plane": plane(mi)}, light, eye, (0, 0, 0)))
    hit, _, N, _ = expected_on_plane(mi, eye, light, 16.0)
    ambient = np.array(TEX) * 0.5 * (np.array(h.SKY) + np.array(h.GROUND))
    assert np.all(np.abs(images["course"][hit] - ambient) <= 4 * 2.0 ** -24)
    assert_finite_everywhere(mi, lambda name: hard_scene(
        mi, name, {"plane": plane(mi)}, [1.0, 2.0, 1.0], [0.0, -3.9, 1e-3], (0, 0, 0)))


#: Where the centre pixel's ray (0, 0, 5) -> (0, 0, -1) hits the plane depends
#: on the CPU: (2^-25, -2^-25, 0) on an AMD EPYC (AVX2), the exact origin on
#: AVX-512 Intel machines. So the tests below put the light where Mitsuba says
#: the point is, and also run with the camera moved by 2^-20 (the rectangle
#: rounds smaller offsets of its hit point away here): every CPU then sees an
#: off-origin hit, as the AMD machine did.
EYE_OFFSETS = {"at the origin": [0.0, 0.0, 0.0], "off the origin": [2.0 ** -20, -2.0 ** -20, 0.0]}


def centre_point(mi, scene_dict, size=9):
    """The point the centre pixel sees, as Mitsuba computes it on this CPU
    (the `course` integrator's position AOV of the same sensor)."""
    image = h.render(mi, dict(scene_dict, integrator={"type": "course", "aovs": "position"}))
    return image[size // 2, size // 2, 3:6]


def light_on_surface_scene(mi, integrator, bsdf, eye_offset):
    """The centre pixel sees the unit rectangle at the point p, where the light
    is: |l − p| = 0 (and N·L = 0 on the rest of the plane)."""
    eye = list(np.add([0.0, 0.0, 5.0], eye_offset))
    d = hard_scene(mi, integrator, {"plane": {"type": "rectangle", "bsdf": bsdf}},
                   [0.0, 0.0, 0.0], eye, eye_offset)
    d["light"] = h.point_light(centre_point(mi, d), C)
    return d


@pytest.mark.parametrize("eye_offset", EYE_OFFSETS.values(), ids=EYE_OFFSETS.keys())
def test04_light_on_the_surface_adds_nothing_there(mi, eye_offset):
    """The `course` integrator shows the ambient term only, with finite gradients."""
    bsdf = plane(mi)["bsdf"]
    for name in ["course", "course, inverse_square, shadows"]:
        scene = light_on_surface_scene(mi, name, bsdf, eye_offset)
        image, reverse, forwards = render_and_differentiate(mi, scene)
        ambient = np.array(TEX) * 0.5 * (np.array(h.SKY) + np.array(h.GROUND))
        assert np.all(np.abs(image[4, 4] - ambient) <= 4 * 2.0 ** -24), name
        assert np.all(np.isfinite(image)), name
        assert all(np.all(np.isfinite(g)) for g in {**reverse, **forwards}.values()), name


def test05_mitsubas_point_light_is_infinite_on_the_surface(mi):
    """Why `direct` and `path` render NaN with a light on the surface, with any
    BSDF (Mitsuba's `diffuse` too): the point light returns I/d² = inf at
    d = 0, which they multiply by eval = 0 (N·L = 0). Checked on the emitter
    itself, at a point exactly at the light, so on every CPU."""
    import drjit as dr

    light = mi.load_dict(h.point_light([0.25, -0.5, 1.0], C))
    it = dr.zeros(mi.Interaction3f)
    it.p = mi.Point3f(0.25, -0.5, 1.0)
    ds, radiance = light.sample_direction(it, mi.Point2f(0.5))
    assert float(ds.dist[0]) == 0.0
    assert not np.any(np.isfinite(np.array(radiance)))
    eval_at_grazing = dr.opaque(mi.Float, 0.0)  # a literal 0 would be folded away
    assert np.all(np.isnan(np.array(radiance * eval_at_grazing)))


def test06_eye_on_the_surface_and_light_inside_a_closed_object(mi):
    """An eye exactly on the plane, and a light at the centre of a sphere that
    rests on it: finite everywhere. With shadows the light cannot get out, so
    the plane shows its ambient term only."""
    sphere = {"type": "sphere", "center": [0, 0, 1], "bsdf": plane(mi)["bsdf"]}
    assert_finite_everywhere(mi, lambda name: hard_scene(
        mi, name, {"plane": plane(mi), "sphere": sphere}, [0.0, 0.0, 1.0], [0.0, -3.0, 0.0],
        (0, 0, 1)))
    eye = [0.0, -3.0, 4.0]
    images = assert_finite_everywhere(mi, lambda name: hard_scene(
        mi, name, {"plane": plane(mi), "sphere": sphere}, [0.0, 0.0, 1.0], eye, (0, 0, 0)))
    o, d = h.rays(np.asarray(eye), 9, 9, (0, 0, 0))
    _, on_plane, *_ = ref.intersect_rectangle(o, d, np.diag([4.0, 4.0, 4.0, 1.0]))
    t_sphere, on_sphere, *_ = ref.intersect_sphere(o, d, [0, 0, 1], 1.0)
    plane_only = on_plane & ~on_sphere
    ambient = np.array(TEX) * 0.5 * (np.array(h.SKY) + np.array(h.GROUND))
    shadowed = images["course, inverse_square, shadows"][plane_only]
    assert np.all(np.abs(shadowed - ambient) <= 4 * 2.0 ** -24)
    assert np.all(images["course"][plane_only].sum(-1) > ambient.sum() + 0.01)  # lit without shadows


def broken_normals_mesh(tmp_path):
    """Two triangles of the square [-1, 1]² in z = 0, a degenerate third one,
    vertex normals: one NaN, one of zero length, the others (0, 0, 1)."""
    import trimesh

    vertices = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [0, 0, 0]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 4, 2]])
    normals = np.array([[np.nan] * 3, [0, 0, 0], [0, 0, 1], [0, 0, 1], [0, 0, 1.0]])
    mesh = trimesh.Trimesh(vertices, faces, vertex_normals=normals, process=False)
    path = tmp_path / "broken.ply"
    path.write_bytes(trimesh.exchange.ply.export_ply(mesh, vertex_normal=True))
    return path


def test07_zero_or_nan_vertex_normals_fall_back_to_the_geometric_normal(mi, tmp_path):
    """`course` shades such points with the geometric normal: the image equals
    the plane's. Mitsuba's own integrators shade them black (NaN frames);
    meshes.repair_normals fixes the mesh for every integrator."""
    from mitsuba_phong.meshes import repair_normals

    mesh = {"type": "ply", "filename": str(broken_normals_mesh(tmp_path)),
            "to_world": mi.ScalarTransform4f().scale(4), "bsdf": plane(mi)["bsdf"]}
    eye, light = [0.5, -1.0, 3.0], [1.0, 1.0, 2.0]
    scene_dict = hard_scene(mi, "course", {"plane": mesh}, light, eye, (0, 0, 0))
    broken = h.render(mi, scene_dict)
    reference = h.render(mi, hard_scene(mi, "course", {"plane": plane(mi)}, light, eye, (0, 0, 0)))
    assert np.all(np.isfinite(broken))
    # the fallback frame is built from the geometric normal, the plane's from its
    # own: a few ulps apart
    np.testing.assert_allclose(broken, reference, rtol=16 * 2.0 ** -24, atol=1e-7)

    raw = mi.load_dict(hard_scene(mi, "direct", {"plane": mesh}, light, eye, (0, 0, 0)))
    assert np.all(np.array(mi.render(raw)) == 0)  # Mitsuba's own: NaN frames shade black
    assert repair_normals(raw) == {"plane": 2}
    normals = np.array(mi.traverse(raw)["plane.vertex_normals"]).reshape(-1, 3)
    np.testing.assert_allclose(normals, np.tile([0, 0, 1.0], (5, 1)), atol=1e-7)

    def repaired(name):
        scene = mi.load_dict(hard_scene(mi, name, {"plane": mesh}, light, eye, (0, 0, 0)))
        repair_normals(scene)
        return scene

    for name in INTEGRATORS:
        image = np.array(mi.render(repaired(name)))
        assert np.all(np.isfinite(image)) and np.all(image.sum(-1) > 0.05), name


def test08_far_from_the_origin_shadow_rays_miss_their_own_surface(mi):
    """A plane 1e5 units from the origin (float32 spacing there: 0.008):
    shadow rays leave it cleanly, so shadows change no pixel; every integrator
    gives finite values and gradients there."""
    offset = np.array([1e5, 1e5, 1e5])
    to_world = mi.ScalarTransform4f().translate(offset.tolist()).scale(4)
    shapes = {"plane": plane(mi, to_world=to_world)}
    eye, light = list(offset + [0.5, -1.0, 3.0]), list(offset + [1.0, 1.0, 2.0])
    images = assert_finite_everywhere(mi, lambda name: hard_scene(mi, name, shapes, light, eye, offset))
    unshadowed = hard_scene(mi, "course", shapes, light, eye, offset)
    unshadowed["integrator"] = {"type": "course", "falloff": "inverse_square"}
    unshadowed = mi.load_dict(unshadowed)
    assert np.count_nonzero(h.render(mi, unshadowed)) > 0
    h.assert_same_pixels(unshadowed, None, images["course, inverse_square, shadows"], h.render(mi, unshadowed))


@pytest.mark.parametrize("eye_offset", EYE_OFFSETS.values(), ids=EYE_OFFSETS.keys())
@pytest.mark.parametrize("height", [1e-2, 1e-6, 1e-10, 1e-13, 1e-17, 1e-30])
def test08b_light_just_above_the_surface(mi, height, eye_offset):
    """A light `height` above the point the centre pixel sees (as Mitsuba
    computes it): finite values and gradients at every distance. From 2^-20
    (~1e-6) up it shines as the float64 closed form at that point says;
    closer than that (below float32's resolution of the point) it adds
    nothing there."""
    eye = list(np.add([0.0, 0.0, 5.0], eye_offset))
    for name in ["course", "course, inverse_square, shadows"]:
        scene = hard_scene(mi, name, {"plane": {"type": "rectangle", "bsdf": plane(mi)["bsdf"]}},
                           [0.0, 0.0, height], eye, eye_offset)
        p = centre_point(mi, scene)
        light = (p + [0.0, 0.0, height]).astype(np.float32)
        scene["light"] = h.point_light(light.tolist(), C)
        image, reverse, forwards = render_and_differentiate(mi, scene)
        assert np.all(np.isfinite(image)), name
        assert all(np.all(np.isfinite(g)) for g in {**reverse, **forwards}.values()), (name, reverse)
        ambient = np.array(TEX) * 0.5 * (np.array(h.SKY) + np.array(h.GROUND))
        if height >= 2.0 ** -20:
            material = ref.Material(tex=np.array(TEX), spec=np.array(SPEC), shininess=16.0)
            falloff = "none" if name == "course" else "inverse_square"
            expected = ref.shade(p[None], np.array([[0.0, 0.0, 1.0]]), np.array(eye), material,
                                 [(light.astype(float), C)], h.SKY, h.GROUND, falloff=falloff)[0]
            # 1e-5: the float32 light height (relative 2^-24) and the shading
            # of a point 5 units away leave far less; c/d² is formed in float32
            np.testing.assert_allclose(image[4, 4], expected, rtol=1e-5)
        else:
            np.testing.assert_allclose(image[4, 4], ambient, rtol=1e-6)


def test09_power_limits_and_the_log0_trap(mi):
    """x^s at x = 0 (versine 1) and below (versine 2): 0 for s > 0, 1 for s = 0;
    d/ds is 0 there (the limit of x^s·log x as x → 0), not log(0)·0 = NaN.
    Next to the peak (versine 2^-24) x^s and d/ds = x^s·log x are exact."""
    import drjit as dr

    from mitsuba_phong.models.lobes import power as lobe_power

    versine = [1.0, 2.0, 2.0 ** -24, 0.0]
    for s_value in [0.0, 1e-6, 1.0, 1e6]:
        v, s = mi.Float(versine), mi.Float([s_value] * len(versine))
        dr.enable_grad(v, s)
        power = lobe_power(v, s)
        dr.backward(power)
        expected = [1.0 if s_value == 0 else 0.0] * 2 + [(1 - 2.0 ** -24) ** s_value, 1.0]
        np.testing.assert_allclose(np.array(power), expected, rtol=1e-6)
        ds = np.array(dr.grad(s))
        assert np.all(np.isfinite(ds)) and np.all(np.isfinite(np.array(dr.grad(v))))
        np.testing.assert_allclose(ds, [0, 0, expected[2] * np.log1p(-2.0 ** -24), 0], rtol=1e-5)


@pytest.mark.parametrize("integrator", ["course", "direct"])
def test10_gradients_match_central_differences(mi, integrator):
    """Where the image is smooth in a parameter (no shadows, no silhouette
    moving), AD of the image sum equals central differences, through `course`
    and through Mitsuba's `direct` (a point light and no environment: its
    estimate is then deterministic).

    Tolerance: truncation O(h²·f''') with the steps below is under 1e-4
    relative; float32 rounding moves each of the 81 pixels by ~2^-24·0.6, so
    the sum by ~3e-7 and the difference quotient by 3e-7/h."""

    eye, light = [0.5, -1.0, 3.0], [1.0, 1.0, 2.0]
    scene_dict = hard_scene(mi, integrator, {"plane": plane(mi, 16.0)}, light, eye, (0, 0, 0))
    if integrator == "direct":
        del scene_dict["env"]
    scene = mi.load_dict(scene_dict)
    params = mi.traverse(scene)

    def total(key, delta):
        value = type(params[key])(params[key])
        params[key] = value + delta
        params.update()
        result = float(np.sum(np.array(mi.render(scene, spp=1), dtype=np.float64)))
        params[key] = value
        params.update()
        return result

    _, reverse, _ = render_and_differentiate(mi, scene_dict, forward=False)
    steps = {"plane.bsdf.diffuse_reflectance.value": 1e-3, "plane.bsdf.specular_reflectance.value": 1e-3,
             "plane.bsdf.shininess": 0.05}
    for key, step in steps.items():
        numeric = (total(key, step) - total(key, -step)) / (2 * step)
        analytic = float(np.sum(reverse[key]))
        assert abs(analytic - numeric) <= 1e-3 * abs(analytic) + 3e-7 / step, (key, analytic, numeric)
    for axis in range(3):
        step = 1e-3
        offset = [0.0, 0.0, 0.0]
        offset[axis] = step
        plus, minus = mi.Point3f(offset), mi.Point3f([-o for o in offset])
        numeric = (total("light.position", plus) - total("light.position", minus)) / (2 * step)
        analytic = float(reverse["light.position"].ravel()[axis])
        assert abs(analytic - numeric) <= 1e-3 * abs(analytic) + 3e-7 / step, (axis, analytic, numeric)


def test11_same_seed_same_image_and_threads_agree(mi):
    """rendering.render with a seed gives a bitwise identical image on every
    run, and renders from several Python threads at once equal the same
    renders one at a time (box filter; 12 spp is rendered as 8 + 4)."""
    import pathlib
    from concurrent.futures import ThreadPoolExecutor

    from mitsuba_phong import rendering
    from mitsuba_phong.rendering import render

    path = pathlib.Path(__file__).parent.parent / "scenes" / "sphere_on_plane.xml"
    scenes = [mi.load_file(str(path), integrator=name, res="96", spp="12", sampler="independent") for name in ["path", "course"]]
    jobs = [(scene, seed) for scene in scenes for seed in range(3)]

    def run(job):
        scene, seed = job
        return np.array(render(scene, seed=seed))

    one_at_a_time = [run(job) for job in jobs]
    again = [run(job) for job in jobs]
    with ThreadPoolExecutor(max_workers=4) as pool:
        threaded = list(pool.map(run, jobs))
    for (scene, _), first, second, third in zip(jobs, one_at_a_time, again, threaded):
        for part in rendering.power_of_two_parts(12):  # the passes of render()
            assert rendering.reproducible(scene, part)
        np.testing.assert_array_equal(first, second)
        np.testing.assert_array_equal(first, third)
    assert not np.array_equal(one_at_a_time[0], one_at_a_time[1])  # seeds do differ
    assert scenes[0].sensors()[0].sampler().sample_count() == 12  # the scene is left as it was


def test12_split_render_equals_one_pass_up_to_noise(mi):
    """A render split into passes (here 16 passes of 1 spp) is another sample
    of the same image: it differs from a single 16-spp pass no more than two
    single passes with different seeds differ from each other (their RMS
    difference estimates the noise; 4096 pixels make it precise to ~2%)."""
    import pathlib

    from mitsuba_phong.rendering import render

    path = pathlib.Path(__file__).parent.parent / "scenes" / "sphere_on_plane.xml"
    scene = mi.load_file(str(path), integrator="path", res="64", spp="16", sampler="independent")
    single = [np.array(render(scene, seed=s), dtype=np.float64) for s in (1, 2)]
    split = np.array(render(scene, seed=3, max_lanes=64 * 64), dtype=np.float64)
    noise = np.sqrt(np.mean((single[0] - single[1]) ** 2))
    assert noise > 0
    assert np.sqrt(np.mean((split - single[0]) ** 2)) < 1.2 * noise
    assert abs(split.mean() - single[0].mean()) < 3 * noise / 64  # the mean over 4096 pixels


def test13_time_split_passes_are_powers_of_two_summed_in_order(mi, monkeypatch):
    """A render split by time is the fixed-order sum of power-of-two passes
    with per-pass seeds, which a sum of mi.render calls reproduces bitwise:
    passes of at most FIRST_PASS_LANES are never split by time (12 = 8 + 4
    however slow the machine), FIRST_PASS_LANES cuts the first pass, and
    with a tiny pass_seconds every later pass is halved down to that size;
    pass_seconds=None splits by size only."""
    import pathlib

    import drjit as dr

    from mitsuba_phong import rendering, samplers

    path = pathlib.Path(__file__).parent.parent / "scenes" / "sphere_on_plane.xml"
    scene = mi.load_file(str(path), integrator="course", res="32", spp="12", sampler="independent")

    def by_hand(parts, seed=5):
        image = None
        for k, part in enumerate(parts):
            weighted = mi.render(scene, spp=part, seed=samplers.pass_seed(seed, k)) * (part / 12)
            image = weighted if image is None else image + weighted
            dr.eval(image)
        scene.sensors()[0].sampler().set_sample_count(12)  # mi.render(spp=n) leaves n
        return np.array(image)

    assert all(rendering.reproducible(scene, part) for part in (1, 2, 4, 8))
    np.testing.assert_array_equal(np.array(rendering.render(scene, seed=5, pass_seconds=1e-12)),
                                  by_hand([8, 4]))
    np.testing.assert_array_equal(np.array(rendering.render(scene, seed=5, pass_seconds=None)),
                                  by_hand([8, 4]))
    monkeypatch.setattr(rendering, "FIRST_PASS_LANES", 2 * 32 * 32)
    np.testing.assert_array_equal(np.array(rendering.render(scene, seed=5, pass_seconds=1e9)),
                                  by_hand([2, 2, 4, 4]))
    np.testing.assert_array_equal(np.array(rendering.render(scene, seed=5, pass_seconds=1e-12)),
                                  by_hand([2, 2, 2, 2, 2, 2]))
    assert scene.sensors()[0].sampler().sample_count() == 12  # render() restores it
