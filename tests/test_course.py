"""The `course` integrator against the float64 closed form (tests/reference.py)."""

import re

import numpy as np
import pytest

import helpers as h
import reference as ref

SHININESS = [1.0, 16.0, 64.0, 256.0]
CHECKER = ([0.8, 0.2, 0.1], [0.1, 0.3, 0.9], 4.0)  # color0, color1, uv scale
PLANE_TO_WORLD = np.array([[2, 0, 0, 0], [0, 0, 2, -1], [0, -2, 0, 0], [0, 0, 0, 1.0]])

def bsdf_dict(mi, mode, lobe, textured, s=16.0):
    bsdf = {"type": "course_phong", "shininess": s, "specular_mode": mode, "lobe": lobe,
            "diffuse_reflectance": h.rgb([0.7, 0.35, 0.2]),
            "specular_reflectance": h.rgb([0.9, 0.8, 0.7])}
    if textured:
        c0, c1, scale = CHECKER
        bsdf["diffuse_reflectance"] = {
            "type": "checkerboard", "color0": h.rgb(c0), "color1": h.rgb(c1),
            "to_uv": mi.ScalarTransform4f().scale([scale, scale, 1])}
    return bsdf


@pytest.mark.parametrize("textured", [False, True], ids=["colour", "texture"])
@pytest.mark.parametrize("lobe", ["phong", "blinn_phong"])
@pytest.mark.parametrize("mode", ["plastic", "metal"])
@pytest.mark.parametrize("shape", ["sphere", "plane"])
def test01_pixels_match_closed_form(mi, shape, mode, lobe, textured):
    """Interior pixels within 5e-5 of the closed form at pixel centres, for s in
    {1, 16, 64, 256}: one scene, shininess changed through traverse/update."""
    if shape == "sphere":
        shape_dict = {"type": "sphere"}
        eye, light = h.EYE, h.LIGHT
    else:
        shape_dict = {"type": "rectangle", "to_world": mi.ScalarTransform4f(PLANE_TO_WORLD)}
        # the light's mirror point lies inside the view: sharp highlights get tested
        eye, light = np.array([0.0, 3.0, 4.0]), ([0.4, 1.0, -3.5], [1.0, 0.9, 0.8])
    shape_dict["bsdf"] = bsdf_dict(mi, mode, lobe, textured)
    scene = mi.load_dict(h.scene(mi, [shape_dict], lights=[light], eye=eye))
    params = mi.traverse(scene)

    o, d = h.rays(eye)
    if shape == "sphere":
        _, hit, p, N, uv = ref.intersect_sphere(o, d, [0, 0, 0], 1.0)
    else:
        _, hit, p, N, uv = ref.intersect_rectangle(o, d, PLANE_TO_WORLD)
    mask = hit & ~ref.silhouette_band(hit)
    tex = None
    if textured:
        tex = ref.checkerboard(uv, *CHECKER)
        # uv of a float32 hit is good to ~1e-6: leave out pixel centres that close
        # to a checker edge, where the two renderers may pick different squares
        mask &= ref.checker_edge_distance(uv, CHECKER[2]) > 1e-4
    assert mask.sum() > 200

    V, L = ref.normalize(eye - p), ref.normalize(np.asarray(light[0]) - p)
    assert ref.spec_pct(N, V, L, max(SHININESS), lobe)[mask].max() > 0.5  # the peak is in view
    spec_c = np.asarray([0.9, 0.8, 0.7]) * np.asarray(light[1])
    for s in SHININESS:
        params["shape0.bsdf.shininess"] = s
        params.update()
        image = h.render(mi, scene)
        material = ref.Material(tex=np.array([0.7, 0.35, 0.2]), spec=np.array([0.9, 0.8, 0.7]),
                                shininess=s, specular_mode=mode, lobe=lobe)
        expected = ref.shade(p, N, eye, material, [light], h.SKY, h.GROUND, tex=tex)
        tolerance = h.ABSOLUTE + h.highlight_tolerance(N, V, L, s, lobe, spec_c)
        error = np.abs(image - expected)
        assert np.all(error[mask] <= tolerance[mask]), \
            f"s={s}: max error {error[mask].max():.3g}"


def test02_no_highlight_where_light_is_below(mi):
    """specPct is 0 where N·L <= 0 even where V·R > 0: a plane lit from just
    below its horizon, seen from the side the light's mirror ray leaves, shows
    ambient only."""
    light = ([-6.0, -1.3, 0.0], [1.0, 1.0, 1.0])
    eye = np.array([4.0, 1.0, 0.0])
    plane = {"type": "rectangle", "to_world": mi.ScalarTransform4f(PLANE_TO_WORLD),
             "bsdf": bsdf_dict(mi, "plastic", "phong", False, s=1.0)}
    image = h.render(mi, h.scene(mi, [plane], lights=[light], eye=eye))

    o, d = h.rays(eye)
    _, hit, p, N, _ = ref.intersect_rectangle(o, d, PLANE_TO_WORLD)
    mask = hit & ~ref.silhouette_band(hit)
    V, L = ref.normalize(eye - p), ref.normalize(np.asarray(light[0]) - p)
    # The configuration is the hard one: the mirror lobe points at the eye
    assert np.all(ref.dot(N, L)[mask] < 0)
    assert np.mean(ref.lobe_cosine(N, V, L)[mask] > 0) > 0.5
    ambient_only = np.array([0.7, 0.35, 0.2]) * ref.shade(
        p, N, eye, ref.Material(tex=np.ones(3)), [], h.SKY, h.GROUND)
    assert np.all(np.abs(image - ambient_only)[mask] <= h.ABSOLUTE)


def test03_ellipsoid_normals_follow_inverse_transpose(mi, tmp_path):
    """A sphere mesh scaled non-uniformly is shaded with M^-T normals: it
    matches a float64 ray cast of the same triangles with inverse-transpose
    normals, and differs clearly from one with normals transformed by M."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=3)
    vertices = sphere.vertices.astype(np.float32).astype(np.float64)
    mesh = trimesh.Trimesh(vertices, sphere.faces, vertex_normals=vertices, process=False)
    path = tmp_path / "sphere.ply"
    path.write_bytes(trimesh.exchange.ply.export_ply(mesh, vertex_normal=True))
    M = np.diag([1.6, 0.7, 1.0, 1.0])
    shape = {"type": "ply", "filename": str(path), "to_world": mi.ScalarTransform4f(M),
             "bsdf": bsdf_dict(mi, "plastic", "phong", False, s=16.0)}
    image = h.render(mi, h.scene(mi, [shape]))

    o, d = h.rays()
    world = vertices @ M[:3, :3].T
    material = ref.Material(tex=np.array([0.7, 0.35, 0.2]), spec=np.array([0.9, 0.8, 0.7]))
    errors = {}
    for name, normal_matrix in [("inverse transpose", np.linalg.inv(M[:3, :3]).T),
                                ("world matrix", M[:3, :3])]:
        normals = ref.normalize(vertices @ normal_matrix.T)
        _, hit, p, N, _ = ref.intersect_mesh(o, d, world, sphere.faces, normals)
        mask = hit & ~ref.silhouette_band(hit)
        expected = ref.shade(p, N, h.EYE, material, [h.LIGHT], h.SKY, h.GROUND)
        errors[name] = np.abs(image - expected)[mask].max()
    assert errors["inverse transpose"] <= h.ABSOLUTE
    assert errors["world matrix"] > 1e-2


def test04_inverse_square_shadows_equal_direct(mi):
    """With falloff "inverse_square" and shadows, `course` equals Mitsuba's
    `direct` on a scene lit by point lights only (a sphere shadowing a plane)."""
    shapes = [{"type": "sphere", "center": [0, 0.2, 0], "radius": 0.8,
               "bsdf": bsdf_dict(mi, "metal", "blinn_phong", False, s=40.0)},
              {"type": "rectangle", "to_world": mi.ScalarTransform4f(PLANE_TO_WORLD),
               "bsdf": bsdf_dict(mi, "plastic", "phong", True, s=8.0)}]
    light = ([1.0, 4.0, 2.0], [20.0, 18.0, 16.0])
    course = h.render(mi, h.scene(mi, shapes, [light], ambient=False, integrator={
        "type": "course", "falloff": "inverse_square", "shadows": True}))
    direct = h.render(mi, h.scene(mi, shapes, [light], ambient=False, integrator={
        "type": "direct", "emitter_samples": 1, "bsdf_samples": 0}))
    assert np.count_nonzero(direct) > 1000
    # Same operations on the same float32 inputs: equal up to a few ulps
    np.testing.assert_allclose(course, direct, rtol=4 * 2.0 ** -23, atol=1e-7)


def test05_falloff_and_lights_add_up(mi):
    """inverse_square divides the light term by π·d² relative to the course's
    c·max(N·L, 0) convention (the closed form checks it), and two lights give
    the sum of the images of each."""
    sphere = {"type": "sphere", "bsdf": bsdf_dict(mi, "plastic", "phong", False, s=16.0)}
    lights = [([2.0, 3.0, 4.0], [6.0, 5.0, 4.0]), ([-3.0, 1.0, 2.0], [2.0, 3.0, 4.0])]
    inverse_square = {"type": "course", "falloff": "inverse_square"}
    both = h.render(mi, h.scene(mi, [sphere], lights, ambient=False, integrator=inverse_square))
    each = [h.render(mi, h.scene(mi, [sphere], [l], ambient=False, integrator=inverse_square))
            for l in lights]
    np.testing.assert_allclose(both, each[0] + each[1], rtol=4 * 2.0 ** -23, atol=1e-7)

    o, d = h.rays()
    _, hit, p, N, _ = ref.intersect_sphere(o, d, [0, 0, 0], 1.0)
    mask = hit & ~ref.silhouette_band(hit)
    material = ref.Material(tex=np.array([0.7, 0.35, 0.2]), spec=np.array([0.9, 0.8, 0.7]))
    expected = ref.shade(p, N, h.EYE, material, lights, falloff="inverse_square")
    assert np.abs(both - expected)[mask].max() <= h.ABSOLUTE


def test06_terms_come_from_the_scene(mi):
    """No hemisphere: no ambient (black where unlit, black background); no
    light: ambient only; the background shows the environment."""
    sphere = {"type": "sphere", "bsdf": bsdf_dict(mi, "plastic", "phong", False)}
    o, d = h.rays()
    _, hit, p, N, _ = ref.intersect_sphere(o, d, [0, 0, 0], 1.0)
    mask = hit & ~ref.silhouette_band(hit)
    material = ref.Material(tex=np.array([0.7, 0.35, 0.2]), spec=np.array([0.9, 0.8, 0.7]))

    no_ambient = h.render(mi, h.scene(mi, [sphere], ambient=False))
    assert np.all(no_ambient[~hit] == 0)
    expected = ref.shade(p, N, h.EYE, material, [h.LIGHT])
    assert np.abs(no_ambient - expected)[mask].max() <= h.ABSOLUTE

    ambient_only = h.render(mi, h.scene(mi, [sphere], lights=[]))
    expected = ref.shade(p, N, h.EYE, material, [], h.SKY, h.GROUND)
    assert np.abs(ambient_only - expected)[mask].max() <= h.ABSOLUTE
    background = np.where((d[..., 1] > 0)[..., None], h.SKY, h.GROUND)
    assert np.array_equal(ambient_only[~hit], background[~hit].astype(np.float32))


@pytest.mark.parametrize("emitter, kind", [
    ({"type": "spot", "to_world": None}, "SpotLight"),
    ({"type": "directional", "direction": [0, -1, 0]}, "DirectionalEmitter"),
    ({"type": "constant"}, "ConstantBackgroundEmitter"),
    ({"type": "rectangle", "emitter": {"type": "area"}}, "AreaLight"),
])
def test07_unsupported_emitters_are_refused_by_name(mi, emitter, kind):
    if "to_world" in emitter:
        emitter = dict(emitter, to_world=mi.ScalarTransform4f().look_at(
            origin=[0, 4, 0], target=[0, 0, 0], up=[0, 0, 1]))
    d = h.scene(mi, [{"type": "sphere"}], lights=[], ambient=False)
    d["extra"] = emitter
    with pytest.raises(Exception) as info:
        h.render(mi, d)
    message = str(info.value.__cause__ or info.value)
    assert f"of type {kind} is not supported" in message and message.startswith("course: emitter")


def test08_bad_parameters(mi):
    for props, fragment in [({"falloff": "quadratic"}, "'falloff' must be one of"),
                            ({"shadows": 3}, "'shadows'")]:
        with pytest.raises(Exception, match=fragment):
            mi.load_dict(dict({"type": "course"}, **props))


def render_kernel_ops(mi, scene_dict):
    """Operation count of the largest kernel a 16×16 render launches."""
    scene = mi.load_dict(scene_dict)
    with h.kernel_history() as launched:
        h.render(mi, scene)
        return max(k["operation_count"] for k in launched() if "operation_count" in k)


def test09_terms_a_scene_lacks_are_not_in_the_kernel(mi):
    """Switching off one term after another shrinks the render kernel each
    time: shadows, then the texture, then the highlight (specular exactly 0),
    then the point light, then the ambient (no hemisphere)."""
    def scene(shadows=True, textured=True, specular=True, light=True, ambient=True):
        bsdf = bsdf_dict(mi, "plastic", "phong", textured)
        if not specular:
            bsdf["specular_reflectance"] = h.rgb([0, 0, 0])
        return h.scene(mi, [{"type": "sphere", "bsdf": bsdf}], lights=[h.LIGHT] if light else [],
                       ambient=ambient, integrator={"type": "course", "shadows": shadows},
                       width=16, height=16)

    steps = [{}, {"shadows": False}, {"textured": False}, {"specular": False},
             {"light": False}, {"ambient": False}]
    counts, off = [], {}
    for step in steps:
        off.update(step)
        counts.append(render_kernel_ops(mi, scene(**off)))
    assert all(a > b for a, b in zip(counts, counts[1:])), counts


def test10_a_black_highlight_returns_when_coloured(mi):
    """The highlight left out for a black specular colour comes back when
    traverse/update gives it a colour."""
    sphere = {"type": "sphere", "bsdf": dict(bsdf_dict(mi, "plastic", "phong", False),
                                             specular_reflectance=h.rgb([0, 0, 0]))}
    scene = mi.load_dict(h.scene(mi, [sphere]))
    black = h.render(mi, scene)
    params = mi.traverse(scene)
    params["shape0.bsdf.specular_reflectance.value"] = mi.Color3f(0.9, 0.8, 0.7)
    params.update()
    coloured = h.render(mi, scene)
    assert coloured.max() > black.max() + 0.3


def test11_ambient_occlusion_converges_to_path_tracing(mi):
    """ambient_samples = N: Monte Carlo ambient occlusion at the pixel centres
    of a sphere resting on a plane converges to Mitsuba's path integrator
    (max_depth 2: the environment light that is not occluded) within Z
    standard errors, while the analytic ambient, which ignores the plane,
    does not; more rays, less noise."""
    import pathlib

    from mitsuba_phong.rendering import render

    path = pathlib.Path(__file__).parent.parent / "scenes" / "sphere_on_plane.xml"
    scene = mi.load_file(str(path), res="12")

    def runs(integrator, n):
        return np.stack([np.array(render(scene, pixel_centers=True, seed=k, integrator=integrator),
                                  dtype=np.float64) for k in range(n)])

    reference = runs(mi.load_dict({"type": "path", "max_depth": 2}), 256)
    one = runs(mi.load_dict({"type": "course", "ambient_samples": 1}), 256)
    many = runs(mi.load_dict({"type": "course", "ambient_samples": 16}), 16)
    analytic = np.array(render(scene, pixel_centers=True), dtype=np.float64)
    error = np.sqrt(reference.var(0, ddof=1) / len(reference) + one.var(0, ddof=1) / len(one))
    assert np.all(np.abs(reference.mean(0) - one.mean(0)) <= h.Z * error + 1e-6)
    assert np.abs(analytic - reference.mean(0)).max() > 10 * error.max()
    # 16 rays: the variance of one frame falls ~16× (on pixels that have any)
    noisy = one.std(0) > 1e-3
    assert np.median(many.std(0)[noisy] / one.std(0)[noisy]) < 0.4


def test12_aovs_sum_to_the_colour_and_cost_nothing_when_off(mi):
    """aovs="all": ambient (with the background) + diffuse + specular = colour
    to float32 rounding; normal, position and albedo as asked; channels not
    asked for are not computed (the kernel grows with each)."""
    base = h.scene(mi, [{"type": "sphere", "bsdf": bsdf_dict(mi, "metal", "phong", True)}],
                   width=16, height=16)
    image = h.render(mi, dict(base, integrator={"type": "course", "aovs": "all"}))
    colour, ambient, diffuse, specular = (image[..., 3 * k:3 * k + 3] for k in range(4))
    np.testing.assert_allclose(colour, ambient + diffuse + specular, rtol=4 * 2.0 ** -24, atol=1e-7)
    assert specular.max() > 0.1 and diffuse.max() > 0.1
    normal, position = image[..., 12:15], image[..., 15:18]
    hit = np.linalg.norm(normal, axis=-1) > 0.5
    np.testing.assert_allclose(normal[hit], position[hit], atol=1e-5)  # unit sphere at the origin
    plain = render_kernel_ops(mi, base)
    counts = [render_kernel_ops(mi, dict(base, integrator={"type": "course", "aovs": aovs}))
              for aovs in ["", "normal", "normal,diffuse,specular"]]
    assert counts[0] == plain and counts[0] < counts[1] < counts[2], (plain, counts)
    with pytest.raises(Exception, match="course: 'aovs' must be \"all\" or a comma-separated list"):
        mi.load_dict({"type": "course", "aovs": "depth"})


#: One triangle facing the eye, with vertex normals tilted apart (so that
#: pixel, vertex and flat shading differ everywhere on it).
TRIANGLE = np.array([[-1.6, -1.1, 0.0], [1.6, -1.0, 0.2], [0.1, 1.4, -0.1]])
TRIANGLE_NORMALS = ref.normalize(np.array([[-0.4, -0.3, 1.0], [0.5, -0.2, 1.0], [0.0, 0.6, 1.0]]))


def triangle_scene(mi, tmp_path, shading, normals=TRIANGLE_NORMALS, s=16.0, lights=(h.LIGHT,)):
    import trimesh

    vertices = TRIANGLE.astype(np.float32).astype(np.float64)
    mesh = trimesh.Trimesh(vertices, [[0, 1, 2]], vertex_normals=normals, process=False)
    path = tmp_path / "triangle.ply"
    path.write_bytes(trimesh.exchange.ply.export_ply(mesh, vertex_normal=True))
    shape = {"type": "ply", "filename": str(path), "bsdf": bsdf_dict(mi, "plastic", "phong", False, s=s)}
    return h.scene(mi, [shape], lights=lights, integrator={"type": "course", "shading": shading})


def barycentrics(p):
    """(b0, b1, b2) of points ``p`` in TRIANGLE, float64."""
    v0, v1, v2 = TRIANGLE
    e1, e2, d = v1 - v0, v2 - v0, p - v0
    d11, d12, d22 = e1 @ e1, e1 @ e2, e2 @ e2
    d1, d2 = ref.dot(d, e1), ref.dot(d, e2)
    det = d11 * d22 - d12 * d12
    b1, b2 = (d22 * d1 - d12 * d2) / det, (d11 * d2 - d12 * d1) / det
    return np.stack([1 - b1 - b2, b1, b2], axis=-1)


MATERIAL = ref.Material(tex=np.array([0.7, 0.35, 0.2]), spec=np.array([0.9, 0.8, 0.7]))


def test13_flat_shading_uses_the_face_normal(mi, tmp_path):
    """shading="flat": the course formula at each hit with the triangle's face
    normal, whatever the vertex normals say (within float32 rounding, as the
    other closed-form tests: h.ABSOLUTE)."""
    image = h.render(mi, triangle_scene(mi, tmp_path, "flat"))
    o, d = h.rays()
    _, hit, p, _, _ = ref.intersect_mesh(o, d, TRIANGLE, np.array([[0, 1, 2]]), TRIANGLE_NORMALS)
    face = ref.normalize(np.cross(TRIANGLE[1] - TRIANGLE[0], TRIANGLE[2] - TRIANGLE[0]))
    expected = ref.shade(p, np.broadcast_to(face, p.shape), h.EYE, MATERIAL, [h.LIGHT], h.SKY, h.GROUND)
    mask = hit & ~ref.silhouette_band(hit)
    assert mask.sum() > 500
    assert np.abs(image - expected)[mask].max() <= h.ABSOLUTE
    # the pixel (Phong) shading of the same triangle is another image
    pixel = h.render(mi, triangle_scene(mi, tmp_path, "pixel"))
    assert np.abs(pixel - expected)[mask].max() > 1e-2


def test14_vertex_shading_interpolates_the_vertices_colours(mi, tmp_path):
    """shading="vertex" (Gouraud): the course formula evaluated at the three
    vertices (their positions and normals, the eye seen from each vertex)
    and mixed with the hit's barycentric coordinates. Tolerance: h.ABSOLUTE,
    the float32 rounding of the vertex colours (s = 16) and of the weights."""
    image = h.render(mi, triangle_scene(mi, tmp_path, "vertex"))
    assert np.isfinite(image).all()  # misses too: they have no triangle to mix
    o, d = h.rays()
    _, hit, p, _, _ = ref.intersect_mesh(o, d, TRIANGLE, np.array([[0, 1, 2]]), TRIANGLE_NORMALS)
    at_vertices = ref.shade(TRIANGLE, TRIANGLE_NORMALS, h.EYE, MATERIAL, [h.LIGHT], h.SKY, h.GROUND)
    expected = barycentrics(p) @ at_vertices
    mask = hit & ~ref.silhouette_band(hit)
    assert np.abs(image - expected)[mask].max() <= h.ABSOLUTE
    pixel = h.render(mi, triangle_scene(mi, tmp_path, "pixel"))
    assert np.abs(pixel - expected)[mask].max() > 1e-2


def test15_gouraud_loses_a_highlight_inside_a_triangle(mi, tmp_path):
    """A sharp highlight (s = 256) whose mirror point lies inside the triangle,
    far from its vertices: per-pixel shading shows it, per-vertex shading
    interpolates three colours without it. Flat normals, so the only
    difference is where the model is evaluated; a light colour of 1 makes
    the highlight's peak spec·1 (0.9 in red) in closed form."""
    flat = np.tile([0.0, 0.0, 1.0], (3, 1))
    # the light where the eye's mirror ray off the centroid (normal +z) goes
    centre = TRIANGLE.mean(axis=0) * [1, 1, 0]
    light = ([float(2 * centre[0] - h.EYE[0]), float(2 * centre[1] - h.EYE[1]), float(h.EYE[2])],
             [1.0, 1.0, 1.0])
    images = {mode: h.render(mi, triangle_scene(mi, tmp_path, mode, normals=flat, s=256.0, lights=[light]))
              for mode in ("pixel", "vertex")}
    peak = {mode: image[..., 0].max() for mode, image in images.items()}
    assert peak["pixel"] - peak["vertex"] > 0.5  # most of the 0.9 highlight is gone
    at_vertices = ref.shade(TRIANGLE, flat, h.EYE,
                            ref.Material(tex=MATERIAL.tex, spec=MATERIAL.spec, shininess=256.0),
                            [light], h.SKY, h.GROUND)
    assert peak["vertex"] <= at_vertices[:, 0].max() + h.ABSOLUTE  # a mix of the vertices' colours


def test16_vertex_shading_needs_meshes(mi, tmp_path):
    scene = mi.load_dict(h.scene(mi, [{"type": "sphere", "bsdf": bsdf_dict(mi, "plastic", "phong", False)}],
                                 integrator={"type": "course", "shading": "vertex"}))
    with pytest.raises(RuntimeError) as error:
        mi.render(scene)  # mi.render reports the integrator's error as the cause
    assert re.search("shading \"vertex\" needs triangle meshes; shape '.*' is a Sphere", str(error.value.__cause__))
    bare = mi.Mesh("bare", 3, 1, has_vertex_normals=False)
    params = mi.traverse(bare)
    params["vertex_positions"] = mi.Float(TRIANGLE.ravel())
    params["faces"] = mi.UInt32([0, 1, 2])
    params.update()
    scene = mi.load_dict(h.scene(mi, [bare], integrator={"type": "course", "shading": "vertex"}))
    with pytest.raises(RuntimeError) as error:
        mi.render(scene)
    assert "shading \"vertex\" needs vertex normals; mesh 'shape0' has none" in str(error.value.__cause__)
    # the bare mesh alive, another scene's vertex shading works (before: a
    # virtual call traced for every live mesh gathered from its empty normals)
    lit = mi.Mesh("lit", 3, 1, has_vertex_normals=True)
    params = mi.traverse(lit)
    params["vertex_positions"] = mi.Float(TRIANGLE.ravel())
    params["vertex_normals"] = mi.Float(np.tile([0.0, 0.0, 1.0], 3))
    params["faces"] = mi.UInt32([0, 1, 2])
    params.update()
    image = h.render(mi, h.scene(mi, [lit], integrator={"type": "course", "shading": "vertex"}))
    assert np.isfinite(image).all() and image.max() > 0
    with pytest.raises(Exception, match="'shading' must be one of \"pixel\", \"vertex\", \"flat\", got \"gouraud\""):
        mi.load_dict({"type": "course", "shading": "gouraud"})


@pytest.mark.parametrize("shading", ["pixel", "vertex"])
def test17_every_covered_pixel_is_shaded_on_a_coarse_mesh(mi, tmp_path, shading):
    """On an 80-triangle icosphere, pixels whose interpolated normal turns
    away from the eye (N·V < 0, inside the silhouette) are shaded as the
    lecture's fragment (or vertex) shader does, not black: every pixel
    centre both the float32 and the float64 ray cast hit matches the
    float64 course formula (vertex shading: at the vertices, mixed
    barycentrically) to h.ABSOLUTE, silhouettes included."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=1)
    vertices = sphere.vertices.astype(np.float32).astype(np.float64)
    normals = ref.normalize(vertices)
    mesh = trimesh.Trimesh(vertices, sphere.faces, vertex_normals=normals, process=False)
    path = tmp_path / "coarse.ply"
    path.write_bytes(trimesh.exchange.ply.export_ply(mesh, vertex_normal=True))
    scene = mi.load_dict(h.scene(mi, [{"type": "ply", "filename": str(path),
                                       "bsdf": bsdf_dict(mi, "plastic", "phong", False, s=16.0)}],
                                 integrator={"type": "course", "shading": shading}, width=128, height=96))
    image = h.render(mi, scene)
    from mitsuba_phong.rendering import pixel_center_rays

    rays, _ = pixel_center_rays(scene.sensors()[0])
    covered = np.array(scene.ray_intersect(rays).is_valid()).reshape(96, 128)
    o, d = h.rays(width=128, height=96)
    _, hit, p, N, _, (face, weights) = ref.intersect_mesh(o, d, vertices, sphere.faces, normals,
                                                          barycentrics=True)
    if shading == "pixel":
        expected = ref.shade(p, N, h.EYE, MATERIAL, [h.LIGHT], h.SKY, h.GROUND)
    else:
        at_vertices = ref.shade(vertices, normals, h.EYE, MATERIAL, [h.LIGHT], h.SKY, h.GROUND)
        expected = np.einsum("...k,...kc->...c", weights, at_vertices[sphere.faces[face]])
    turned_away = hit & (np.sum(N * (h.EYE - p), -1) < 0)
    assert turned_away.sum() >= 20  # the case is there
    both = covered & hit
    assert (covered != hit).sum() <= 2  # edge ties of the two ray casts
    assert (image[both].min(-1) > 0).all()
    assert np.abs(image - expected)[both].max() <= h.ABSOLUTE


#: A unit-square rectangle whose front (normal (0, 0.6, −0.8)) faces away
#: from the eye at h.EYE: the eye sees its back.
AWAY = np.array([[1, 0, 0, 0], [0, -0.8, 0.6, 0], [0, -0.6, -0.8, 0], [0, 0, 0, 1.0]])


def away(mi, bsdf, x=0.0, scale=1.0):
    to_world = np.diag([scale, scale, scale, 1.0]) @ AWAY
    to_world[0, 3] = x
    return {"type": "rectangle", "to_world": mi.ScalarTransform4f(to_world), "bsdf": bsdf}


RED = {"type": "diffuse", "reflectance": h.rgb([0.8, 0.2, 0.2])}


@pytest.mark.parametrize("shapes", ["twosided diffuse", "twosided course_phong", "one of each"])
def test18_a_twosided_surface_is_shaded_on_its_back(mi, shapes):
    """A `twosided` BSDF seen from behind (Mitsuba's own `diffuse` or
    `course_phong` inside it): falloff "inverse_square" equals Mitsuba's
    `direct` to a few ulps (the same float32 operations, as test04), and the
    ambient is tex·mix(ground, sky, ½(N·up + 1)) with N turned to the eye
    (N·up = −0.6: 0.2 of the way to the sky) to h.ABSOLUTE. Beside it a
    one-sided BSDF's back stays black under both (Mitsuba's semantics)."""
    phong = bsdf_dict(mi, "plastic", "phong", False, s=16.0)
    if shapes == "one of each":
        shape_dicts = [away(mi, {"type": "twosided", "bsdf": RED}, x=-1.1),
                       away(mi, RED, x=1.1)]
    else:
        inner = RED if shapes == "twosided diffuse" else phong
        shape_dicts = [away(mi, {"type": "twosided", "bsdf": inner}, scale=1.5)]
    light = ([1.0, 2.0, 4.0], [20.0, 18.0, 16.0])
    course = h.render(mi, h.scene(mi, shape_dicts, [light], ambient=False, integrator={
        "type": "course", "falloff": "inverse_square"}))
    direct = h.render(mi, h.scene(mi, shape_dicts, [light], ambient=False, integrator={
        "type": "direct", "emitter_samples": 1, "bsdf_samples": 0}))
    assert np.count_nonzero(direct.max(-1) > 0.01) > 500
    np.testing.assert_allclose(course, direct, rtol=4 * 2.0 ** -23, atol=1e-7)

    ambient = h.render(mi, h.scene(mi, shape_dicts, lights=[]))
    o, d = h.rays()
    tex = np.array([0.8, 0.2, 0.2]) if shapes != "twosided course_phong" else np.array([0.7, 0.35, 0.2])
    expected = tex * (0.8 * np.array(h.GROUND) + 0.2 * np.array(h.SKY))
    _, hit, _, _, _ = ref.intersect_rectangle(o, d, np.array(shape_dicts[0]["to_world"].matrix, np.float64))
    mask = hit & ~ref.silhouette_band(hit)
    assert mask.sum() > 300
    assert np.abs(ambient - expected)[mask].max() <= h.ABSOLUTE
    if shapes == "one of each":
        _, hit, _, _, _ = ref.intersect_rectangle(o, d, np.array(shape_dicts[1]["to_world"].matrix, np.float64))
        assert np.all(ambient[hit & ~ref.silhouette_band(hit)] == 0)


@pytest.mark.parametrize("model", ["course_phong", "toon"])
def test19_a_lone_instance_is_shaded_with_its_own_bsdf(mi, model):
    """A scene whose only shape is an `instance` of a shape group holding a
    red sphere: shaded with the sphere's BSDF (looked up through the group,
    inlined), not the instance's default grey diffuse. course_phong: the
    closed form to h.ABSOLUTE; toon: a different image (the model counts)."""
    bsdf = dict(bsdf_dict(mi, "plastic", "phong", False), diffuse_reflectance=h.rgb([0.9, 0.1, 0.1]))
    if model == "toon":
        bsdf = {"type": "shading_model", "model": "toon", "diffuse_reflectance": h.rgb([0.9, 0.1, 0.1])}
    d = h.scene(mi, [])
    d["group"] = {"type": "shapegroup", "ball": {"type": "sphere", "bsdf": bsdf}}
    d["ball_instance"] = {"type": "instance", "shapegroup": {"type": "ref", "id": "group"}}
    image = h.render(mi, d)
    o, dirs = h.rays()
    _, hit, p, N, _ = ref.intersect_sphere(o, dirs, [0, 0, 0], 1.0)
    mask = hit & ~ref.silhouette_band(hit)
    material = ref.Material(tex=np.array([0.9, 0.1, 0.1]), spec=np.array([0.9, 0.8, 0.7]))
    expected = ref.shade(p, N, h.EYE, material, [h.LIGHT], h.SKY, h.GROUND)
    error = np.abs(image - expected)[mask].max()
    assert (error <= h.ABSOLUTE) == (model == "course_phong"), error
    assert image[mask][:, 0].mean() > 5 * image[mask][:, 1].mean()  # red, not grey


def icosphere_file(mi, tmp_path, inverted, normals):
    """An icosphere (80 faces) as PLY, its faces' winding reversed
    (``inverted``), with outward vertex normals or none."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=1)
    vertices = sphere.vertices.astype(np.float32).astype(np.float64)
    faces = sphere.faces[:, ::-1] if inverted else sphere.faces
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    path = tmp_path / f"sphere_{inverted}_{normals}.ply"
    if normals:
        mesh = trimesh.Trimesh(vertices, faces, vertex_normals=ref.normalize(vertices), process=False)
    path.write_bytes(trimesh.exchange.ply.export_ply(mesh, vertex_normal=normals))
    return str(path)


def test20_inverted_winding_follows_the_vertex_normals(mi, tmp_path):
    """A mesh whose faces wind inward but whose vertex normals point out is
    lit as Mitsuba's `direct` lights it (its BSDFs follow the shading
    normal; both with shadow rays): equal to a few ulps, not black. Without vertex normals its front
    faces inward: black under `course` and `direct` alike (one-sided), and
    meshes.notes() says so; not for a `twosided` BSDF, nor a sound mesh."""
    from mitsuba_phong.meshes import notes

    light = ([1.0, 2.0, 4.0], [20.0, 18.0, 16.0])
    images = {}
    for normals in (True, False):
        shape = {"type": "ply", "filename": icosphere_file(mi, tmp_path, True, normals), "bsdf": RED}
        for kind, integrator in [("course", {"type": "course", "falloff": "inverse_square", "shadows": True}),
                                 ("direct", {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0})]:
            images[kind, normals] = h.render(mi, h.scene(mi, [shape], [light], ambient=False,
                                                         integrator=integrator))
    assert np.count_nonzero(images["direct", True].max(-1) > 0.01) > 500
    np.testing.assert_allclose(images["course", True], images["direct", True], rtol=4 * 2.0 ** -23, atol=1e-7)
    assert images["course", False].max() == images["direct", False].max() == 0.0

    def noted(inverted, normals, bsdf=RED):
        scene = mi.load_dict({"type": "scene", "m": {
            "type": "ply", "filename": icosphere_file(mi, tmp_path, inverted, normals), "bsdf": bsdf}})
        return [line for line in notes(scene) if "faces inward" in line]

    assert len(noted(True, False)) == 1 and "shape 'm' faces inward" in noted(True, False)[0]
    assert noted(True, True) == noted(False, False) == noted(False, True) == []
    assert noted(True, False, {"type": "twosided", "bsdf": RED}) == []


def test21_no_covered_pixel_of_the_ambient_scene_is_black(mi):
    """docs/reliability.md's silhouettes row: at 512², pixel centres, every
    pixel whose ray hits the bumpy sphere of scenes/ambient.xml is lit (the
    model shades turned-away normals in the lecture's view): 0 of the about
    104,000 (the page's figure: this test fails when it no longer holds; the
    count of hits itself moves by a few pixels between CPUs' ray tests)."""
    import mitsuba_phong
    from mitsuba_phong import rendering

    scene = mitsuba_phong.load("ambient", res=512)
    image = np.array(rendering.render(scene, pixel_centers=True))
    ray, _ = rendering.pixel_center_rays(scene.sensors()[0])
    hit = np.array(scene.ray_test(ray)).reshape(image.shape[:2])
    assert 103_000 < hit.sum() < 105_000 and int((hit & (image.max(axis=-1) <= 0)).sum()) == 0
    text = (h.SCENES.parent / "docs" / "reliability.md").read_text()
    assert "0 of the about 104,000 hit pixels of `scenes/ambient.xml` at 512²" in text


def branch_scenes(mi, tmp_path):
    """Scenes in the styles users write, for the branch over packets: the
    course scene, textures with shadows and every AOV, Gouraud shading on a
    mesh, a two-sided plane under a one-sided sphere, two BSDFs (per-lane
    calls), Mitsuba's own BSDF, no environment."""
    mesh = tmp_path / "bumpy.obj"
    mesh.write_bytes((h.SCENES / "meshes" / "bumpy_sphere.obj").read_bytes())
    plane = mi.ScalarTransform4f().translate([0, -1, 0]).rotate([1, 0, 0], -80).scale(3)
    course = bsdf_dict(mi, "plastic", "phong", False)
    return {
        "course scene": h.scene(mi, [{"type": "sphere", "bsdf": course}], width=48, height=48),
        "texture, shadows, every AOV": h.scene(
            mi, [{"type": "sphere", "bsdf": bsdf_dict(mi, "metal", "blinn_phong", True)},
                 {"type": "rectangle", "to_world": plane, "bsdf": course}],
            integrator={"type": "course", "shadows": True, "aovs": "all"}, width=48, height=48),
        "vertex shading": h.scene(mi, [{"type": "obj", "filename": str(mesh), "bsdf": course}],
                                  integrator={"type": "course", "shading": "vertex"}, width=48, height=48),
        "two-sided plane, one-sided sphere": h.scene(
            mi, [{"type": "sphere", "radius": 0.5, "bsdf": {"type": "diffuse"}},
                 {"type": "rectangle", "to_world": plane, "bsdf": {"type": "twosided", "bsdf": course}}],
            integrator={"type": "course", "falloff": "inverse_square"}, width=48, height=48),
        "Mitsuba's BSDF": h.scene(mi, [{"type": "sphere", "bsdf": {"type": "roughplastic"}}],
                                  ambient=False, width=48, height=48),
    }


def rendered_with_kernels(mi, scene, spp):
    """The image of ``scene`` and the IR of every kernel its render launched."""
    import drjit as dr

    with h.kernel_history() as launched:
        image = mi.render(scene, spp=spp)
        dr.eval(image)
        return np.array(image), [k["ir"] for k in launched() if k.get("ir")]


#: drjit's symbolic branch in the LLVM IR: the block that asks whether any
#: lane of the packet takes the first side (drjit 1.5's labels)
BRANCH = re.compile(r"^l_\d+_start:", re.M)


def test22_packets_without_a_surface_skip_its_code_and_change_no_pixel(mi, tmp_path, monkeypatch):
    """The surface's code runs in a branch that a packet without a
    front-facing lane jumps over (and the environment's in the other): the
    render kernel has the branch, unlike one where every lane runs both (as
    where the scene is differentiated), and the pixels are the same, bit for
    bit (a box filter and 16 spp: reproducible, and each lane's operations
    are the same ones)."""
    from mitsuba_phong.plugins import course

    spp = 16
    for name, scene_dict in branch_scenes(mi, tmp_path).items():
        scene = mi.load_dict(scene_dict)
        image, irs = rendered_with_kernels(mi, scene, spp)
        assert any(BRANCH.search(ir) for ir in irs), name
        with monkeypatch.context() as patch:
            patch.setattr(course, "differentiated", lambda *args: True)
            plain, irs = rendered_with_kernels(mi, scene, spp)
        assert not any(BRANCH.search(ir) for ir in irs), name
        h.assert_same_pixels(scene, spp, image, plain)


def test23_differentiated_scenes_take_no_branch(mi):
    """Where a scene parameter has gradients enabled, every lane of the
    derivative's kernel runs the surface's code (drjit documents derivatives
    through a branch only along its declared arguments); the primal kernel,
    run with gradients suspended (mi.render), has the branch, and its image
    is the undifferentiated one, bit for bit."""
    import drjit as dr

    from mitsuba_phong.plugins import course

    scene_dict = h.scene(mi, [{"type": "sphere", "bsdf": bsdf_dict(mi, "plastic", "phong", False)}],
                         width=32, height=32)
    scene = mi.load_dict(scene_dict)
    params = mi.traverse(scene)
    assert not course.differentiated(scene)
    key = "shape0.bsdf.shininess"
    dr.enable_grad(params[key])
    params.update()
    assert course.differentiated(scene)
    with h.kernel_history() as launched:
        image = mi.render(scene, params, spp=16)
        dr.eval(image)
        primal = [k["ir"] for k in launched() if k.get("ir")]
        dr.forward(params[key])
        gradient = np.array(dr.grad(image))
        derivative = [k["ir"] for k in launched() if k.get("ir")]
    assert any(BRANCH.search(ir) for ir in primal) and derivative and not any(BRANCH.search(ir) for ir in derivative)
    assert np.abs(gradient).max() > 0
    h.assert_same_pixels(scene, 16, np.array(image), h.render(mi, scene_dict, spp=16))


def test24_spheres_disks_cylinders_go_to_embree_one_by_one(mi, monkeypatch):
    """A scene of Mitsuba's analytic sphere, disk and cylinder alone sends its
    primary rays one by one (faster there: benchmarks/traversal.py), any other
    shape as coherent packets; the hits are the same, bit for bit."""
    from mitsuba_phong.plugins import course

    analytic = [{"type": "sphere", "radius": 0.5, "center": [-0.6, 0, 0], "bsdf": {"type": "course_phong"}},
                {"type": "disk", "to_world": mi.ScalarTransform4f().translate([0, 0, -1]).scale(2),
                 "bsdf": {"type": "course_phong"}},
                {"type": "cylinder", "p0": [0.6, -0.5, 0], "p1": [0.6, 0.5, 0], "radius": 0.3,
                 "bsdf": {"type": "course_phong"}}]
    scene_dict = h.scene(mi, analytic, integrator={"type": "course", "shadows": True}, width=48, height=48)
    scene = mi.load_dict(scene_dict)
    assert not course.Surfaces(scene).coherent
    with_rectangle = h.scene(mi, analytic + [{"type": "rectangle"}])
    assert course.Surfaces(mi.load_dict(with_rectangle)).coherent
    one_by_one = np.array(mi.render(scene, spp=16))
    monkeypatch.setattr(course, "ONE_BY_ONE", ())
    assert course.Surfaces(scene).coherent
    h.assert_same_pixels(scene, 16, one_by_one, np.array(mi.render(scene, spp=16)))
