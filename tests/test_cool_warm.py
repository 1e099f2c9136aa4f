"""The cool_warm model (Gooch tone shading) and scenes/textured.xml, whose
parameters (cool_warm's warmth, Ward's alpha_x) come from checkerboards."""

import pathlib

import numpy as np
import pytest

import helpers as h

SCENE = pathlib.Path(__file__).parent.parent / "scenes" / "textured.xml"


def tone(tex, warmth, n_dot_l):
    """π·eval: t·(w·(1, 1, 0) + 0.6·tex) + (1 − t)·(w·(0, 0, 1) + 0.2·tex), t = (1 + N·L)/2,
    on the whole surface the eye sees: past the terminator too (N·L < 0), down to the
    cool tone alone facing away from the light."""
    t = (0.5 * (1 + n_dot_l))[:, None]
    w = np.asarray(warmth, np.float64).reshape(-1, 1)
    warm = w * [1.0, 1.0, 0.0] + 0.6 * np.asarray(tex)
    cool = w * [0.0, 0.0, 1.0] + 0.2 * np.asarray(tex)
    return t * warm + (1 - t) * cool


@pytest.mark.parametrize("warmth", [0.0, 0.4, 1.0])
def test01_closed_form(mi, warmth):
    from mitsuba_phong import testing

    tex = [0.6, 0.35, 0.3]
    bsdf = {"type": "shading_model", "model": "cool_warm", "warmth": warmth,
            "diffuse_reflectance": h.rgb(tex)}
    testing.check_closed_form(bsdf, lambda N, V, L: tone(tex, warmth, np.sum(N * L, 1)))


def test02_harness(mi):
    """Sampling (the default one) and stability; its albedo exceeds 1, and it
    claims neither conservation nor reciprocity."""
    from mitsuba_phong import testing

    bsdf_dict = {"type": "shading_model", "model": "cool_warm", "warmth": 1.0,
                 "diffuse_reflectance": h.rgb([1, 1, 1])}
    testing.check_sampling(bsdf_dict, incidence_degrees=(30,))
    bsdf = mi.load_dict(bsdf_dict)
    testing.check_stability(bsdf)
    assert testing.check_energy(bsdf, claims_conservation=False, past_terminator=True).max() > 1
    assert not bsdf.m_model.energy_conserving and not bsdf.m_model.reciprocal


def ward_light(wi, wo, ax, ay, tex, spec):
    """π·eval of Ward's model (local frame), float64."""
    hv = wi + wo
    e = (np.square(hv[:, 0] / ax) + np.square(hv[:, 1] / ay)) / np.square(hv[:, 2])
    f = np.sum(hv * hv, 1) / hv[:, 2] ** 4 * np.exp(-e) / (np.pi * ax * ay)
    value = (np.asarray(tex) + np.asarray(spec) * (np.pi * f)[:, None]) * wo[:, 2:3]
    return np.where(((wi[:, 2] > 0) & (wo[:, 2] > 0))[:, None], value, 0.0)


def test03_the_bundled_scene_varies_the_parameters_by_texel(mi):
    """scenes/textured.xml at pixel centres, light terms only (the course
    integrator's diffuse + specular AOVs): every pixel away from a checker
    edge matches the model at its texel's value — warmth 0 or 1 on the left
    sphere, alpha_x 0.05 or 0.5 on the right, in the sphere's tangent frame
    (dp/du) — and not at the other texel's value, and both texels are seen."""
    import drjit as dr

    scene = mi.load_file(str(SCENE), res="48", width="96")
    params = mi.traverse(scene)
    light = np.array(params["light.position"], np.float64).ravel()
    colour = np.array(params["light.intensity.value"], np.float64).ravel()
    sensor = scene.sensors()[0]
    width, height = (int(v) for v in sensor.film().crop_size())
    index = np.arange(width * height)
    position = mi.Point2f(((index % width) + 0.5) / width, ((index // width) + 0.5) / height)
    ray, _ = sensor.sample_ray(0.0, 0.5, position, mi.Point2f(0.5))
    integrator = mi.load_dict({"type": "course", "aovs": "diffuse,specular"})
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(0, width * height)
    _, _, aovs = integrator.sample(scene, sampler, ray)
    image = np.array([np.array(c, np.float64) for c in aovs]).T  # (n, 6)
    image = image[:, :3] + image[:, 3:]
    # the frame the course integrator shades in: with an anisotropic BSDF in
    # the scene, the tangent along dp/du (test05)
    si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.UV | mi.RayFlags.ShadingFrame | mi.RayFlags.dPdUV,
                             coherent=True)
    dr.eval(si)

    def numpy(v):
        return np.array(v, np.float64).T

    p, uv, wi = numpy(si.p), numpy(si.uv), numpy(si.wi)
    s, t, n = numpy(si.sh_frame.s), numpy(si.sh_frame.t), numpy(si.sh_frame.n)
    L = light - p
    L /= np.linalg.norm(L, axis=1, keepdims=True)
    wo = np.stack([np.sum(L * s, 1), np.sum(L * t, 1), np.sum(L * n, 1)], 1)
    # the checkerboards of both spheres: 8 × 4 checks. Which value a texel
    # has comes from the textures' own eval_1, what the plugin reads for a
    # float parameter (Mitsuba 3.9.1's checkerboard eval_1 gives color1 where
    # its eval gives color0: the two parities disagree)
    cu, cv = (8 * uv[:, 0]) % 1, (4 * uv[:, 1]) % 1
    away = np.all([np.abs(c - edge) > 2e-3 for c in (cu, cv) for edge in (0, 0.5, 1)], axis=0)
    shapes = {shape.id(): shape for shape in scene.shapes()}
    textured = {name: np.array(shapes[shape].bsdf().m_parameters[name].eval_1(si), np.float64)
                for shape, name in [("tone", "warmth"), ("ward", "alpha_x")]}
    odd = np.where(p[:, 0] < 0, textured["warmth"] == 1.0, textured["alpha_x"] == np.float32(0.5))
    hit = np.array(si.is_valid()) & away & (wi[:, 2] > 0.05) & (wo[:, 2] > 0.05)
    left, right = hit & (p[:, 0] < 0), hit & (p[:, 0] > 0)
    assert np.all(np.isin(textured["warmth"][left], [0.0, 1.0]))
    assert np.all(np.isin(textured["alpha_x"][right], np.float32([0.05, 0.5])))

    tex = [0.6, 0.35, 0.3]
    warmth = np.where(odd, 1.0, 0.0)
    expected = colour * tone(tex, warmth, wo[:, 2])
    swapped = colour * tone(tex, 1 - warmth, wo[:, 2])
    assert left[odd].sum() > 50 and left[~odd].sum() > 50
    np.testing.assert_allclose(image[left], expected[left], rtol=1e-5, atol=1e-6)
    assert np.all(np.abs(image[left] - swapped[left]).max(1) > 0.05)

    ward = dict(tex=[0.25, 0.3, 0.4], spec=[0.5, 0.5, 0.5])
    alpha_x = np.where(odd, 0.5, 0.05)
    expected = colour * ward_light(wi, wo, alpha_x, 0.1, **ward)
    swapped = colour * ward_light(wi, wo, 0.55 - alpha_x, 0.1, **ward)
    assert right[odd].sum() > 50 and right[~odd].sum() > 50
    # float32 directions (≈1e-6 rad) through a lobe of width 0.05: 1e-4 relative
    np.testing.assert_allclose(image[right], expected[right], rtol=2e-4, atol=1e-6)
    highlight = right & (np.abs(expected - swapped).max(1) > 0.05)
    assert highlight[odd].sum() > 5 and highlight[~odd].sum() > 5
    assert np.all(np.abs(image[highlight] - swapped[highlight]).max(1) > 0.05)


def test04_the_bundled_scene_renders_from_the_command_line(mi, tmp_path):
    import subprocess
    import sys

    out = tmp_path / "textured.exr"
    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "render", str(SCENE), "-o", str(out),
                             "-D", "res=16", "-D", "width=32", "--spp", "2"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    image = np.array(mi.Bitmap(str(out)))
    assert image.shape[:2] == (16, 32) and np.all(np.isfinite(image)) and image.max() > 0.1


def test05_the_course_integrator_shades_in_the_uv_tangent_frame(mi):
    """What the ward docstring promises: alpha_x is the roughness along dp/du."""
    from mitsuba_phong.rendering import render_pixel_centers

    ward = {"type": "shading_model", "model": "ward", "alpha_x": 0.05, "alpha_y": 0.5,
            "diffuse_reflectance": h.rgb([0.2, 0.2, 0.2]), "specular_reflectance": h.rgb([0.5, 0.5, 0.5])}
    scene = mi.load_dict(h.scene(mi, [{"type": "sphere", "bsdf": ward}], ambient=False, width=24, height=24))
    image = np.array(render_pixel_centers(scene), np.float64).reshape(-1, 3)
    sensor = scene.sensors()[0]
    index = np.arange(24 * 24)
    ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(((index % 24) + 0.5) / 24, ((index // 24) + 0.5) / 24),
                               mi.Point2f(0.5))
    si = scene.ray_intersect(ray)  # all of it: sh_frame.s = dp/du
    p, wi = np.array(si.p, np.float64).T, np.array(si.wi, np.float64).T
    s, t, n = (np.array(v, np.float64).T for v in (si.sh_frame.s, si.sh_frame.t, si.sh_frame.n))
    L = np.array(h.LIGHT[0]) - p
    L /= np.linalg.norm(L, axis=1, keepdims=True)
    wo = np.stack([np.sum(L * s, 1), np.sum(L * t, 1), np.sum(L * n, 1)], 1)
    hit = np.array(si.is_valid()) & (wi[:, 2] > 0.05) & (wo[:, 2] > 0.05)
    expected = np.array(h.LIGHT[1]) * ward_light(wi, wo, 0.05, 0.5, [0.2] * 3, [0.5] * 3)
    np.testing.assert_allclose(image[hit], expected[hit], rtol=2e-4, atol=1e-6)
