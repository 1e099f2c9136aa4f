"""The `hemisphere` emitter: radiance by direction, sampling, Mitsuba's integrators."""

import pathlib

import numpy as np
import pytest

import helpers as h

SCENES = pathlib.Path(__file__).parent.parent / "scenes"


def make_emitter(mi, **props):
    return mi.load_dict(dict({"type": "hemisphere", "sky": [0.3, 0.4, 0.6],
                              "ground": [0.2, 0.1, 0.0]}, **props))


def unit_vectors(n, seed=0):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test01_create(mi):
    emitter = make_emitter(mi)
    assert emitter.is_environment()
    params = mi.traverse(emitter)
    assert set(params.keys()) == {"sky", "ground", "up"}
    assert params.flags("up") & mi.ParamFlags.NonDifferentiable
    assert not params.flags("sky") & mi.ParamFlags.NonDifferentiable
    defaults = mi.traverse(mi.load_dict({"type": "hemisphere"}))
    assert list(np.array(defaults["sky"]).ravel()) == [1, 1, 1]
    assert list(np.array(defaults["ground"]).ravel()) == [0, 0, 0]
    assert list(np.array(defaults["up"]).ravel()) == [0, 1, 0]
    assert "Hemisphere" in str(emitter)


@pytest.mark.parametrize("up", [[0, 1, 0], [0, 0, 3], [1, 1, 0]])
def test02_radiance_by_direction(mi, up):
    """sky where d·up > 0, ground otherwise; `up` need not be normalized."""
    emitter = make_emitter(mi, up=up)
    d = unit_vectors(1000)
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(-d.T.astype(np.float32))  # wi points away from the environment
    radiance = np.array(emitter.eval(si)).T
    expected = np.where((d @ np.asarray(up, float) > 0)[:, None], [0.3, 0.4, 0.6], [0.2, 0.1, 0.0])
    np.testing.assert_allclose(radiance, expected, rtol=1e-7)


def test03_ambient_is_the_course_mix(mi):
    """ambient(N) = mix(ground, sky, 0.5·(N·up + 1)); flat when ground == sky."""
    emitter = make_emitter(mi, up=[0, 0, 2])
    N = unit_vectors(100, seed=1)
    t = 0.5 * (N[:, 2] + 1)[:, None]
    expected = (1 - t) * np.array([0.2, 0.1, 0.0]) + t * np.array([0.3, 0.4, 0.6])
    ambient = np.array(emitter.ambient(mi.Vector3f(N.T.astype(np.float32)))).T
    np.testing.assert_allclose(ambient, expected, atol=4 * 2.0 ** -24)
    flat = make_emitter(mi, ground=[0.3, 0.4, 0.6])
    flat_ambient = np.array(flat.ambient(mi.Vector3f(N.T.astype(np.float32)))).T
    np.testing.assert_allclose(flat_ambient, np.broadcast_to([0.3, 0.4, 0.6], (100, 3)), rtol=1e-6)


@pytest.mark.parametrize("ground", [[0.2, 0.1, 0.0], [0.0, 0.0, 0.0]])
def test04_sample_direction_consistent(mi, ground):
    """pdf = p/2π above and (1 − p)/2π below, p the sky's share of luminance;
    pdf_direction == the sample's pdf; weight == eval/pdf; the point lies FAR
    along d from the reference point. A black ground gets no samples."""
    emitter = make_emitter(mi, ground=ground, up=[0, 0, 1])
    n = 1000
    it = mi.Interaction3f()
    it.p = mi.Point3f(1e5, 0, 0)  # far from the origin: the point is placed relative to it
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(0, n)
    ds, weight = emitter.sample_direction(it, sampler.next_2d())
    pdf = np.array(emitter.pdf_direction(it, ds))
    value = np.array(emitter.eval_direction(it, ds)).T
    d = np.array(ds.d).T
    p_sky = h.luminance([0.3, 0.4, 0.6]) / (h.luminance([0.3, 0.4, 0.6]) + h.luminance(ground))
    expected = np.where(d[:, 2] > 0, p_sky, 1 - p_sky) / (2 * np.pi)
    np.testing.assert_allclose(pdf, np.array(ds.pdf))
    np.testing.assert_allclose(pdf, expected, rtol=1e-6)
    np.testing.assert_allclose(np.array(weight).T, value / pdf[:, None], rtol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1, rtol=1e-6)
    np.testing.assert_allclose(np.array(ds.p).T, [1e5, 0, 0] + d * np.array(ds.dist)[:, None],
                               rtol=1e-6)
    assert 0 < np.mean(d[:, 2] > 0) <= 1
    if h.luminance(ground) == 0:
        assert np.all(d[:, 2] > 0)


@pytest.mark.parametrize("up, ground", [([0, 1, 0], [0.2, 0.1, 0.0]), ([1, 1, 0], [0.05, 0.05, 0.05]),
                                        ([0, 0, 1], [0.0, 0.0, 0.0])])
def test05_chi2_direction_sampling(mi, up, ground, tmp_path, monkeypatch):
    """Mitsuba's chi² test of sample_direction against pdf_direction. The
    sky/ground edge is a discontinuity of the density: a tilted `up` needs a
    finer integration of each histogram cell (ires=16)."""
    import mitsuba.chi2 as chi2

    monkeypatch.chdir(tmp_path)  # a failing test writes chi2_data.py here
    sample, pdf = chi2.EmitterAdapter("hemisphere", {
        "type": "hemisphere", "sky": [0.3, 0.4, 0.6], "ground": ground, "up": up})
    test = chi2.ChiSquareTest(domain=chi2.SphericalDomain(), sample_func=sample, pdf_func=pdf,
                              sample_dim=2, ires=16)
    assert test.run(), test.messages


@pytest.mark.parametrize("integrator", ["path", "direct"])
def test06_mitsuba_integrators_see_it(mi, integrator):
    """Mitsuba's path and direct integrators light a diffuse sphere with it and
    show it as the background."""
    scene = h.scene(mi, [{"type": "sphere", "bsdf": {"type": "diffuse"}}], lights=[],
                    integrator={"type": integrator}, width=24, height=24)
    image = h.render(mi, scene, spp=16)
    assert np.all(np.isfinite(image))
    assert np.allclose(image[0, 0], h.SKY) and np.allclose(image[-1, 0], h.GROUND)
    assert image[12, 12].mean() > 0.05


@pytest.mark.parametrize("props, message", [
    ({"up": [0, 0, 0]}, "hemisphere: 'up' must be a finite non-zero vector"),
    ({"sky": [-1, 0, 0]}, "hemisphere: 'sky' must be a colour with finite channels >= 0"),
    ({"ground": [float("nan"), 0, 0]}, "hemisphere: 'ground' must be a colour with finite channels >= 0"),
])
def test07_bad_parameters_name_the_key(mi, props, message):
    with pytest.raises(Exception, match=message):
        mi.load_dict(dict({"type": "hemisphere"}, **props))


def fibonacci_sphere(n):
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5 ** 0.5) * i
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def test08_path_converges_to_the_course_ambient(mi):
    """Mitsuba's path integrator on an unoccluded diffuse sphere under the
    hemisphere converges to tex·mix(ground, sky, ½(N·up + 1)), the course
    integrator's analytic ambient: the ambient is an exact irradiance."""
    from mitsuba_phong.testing import radiance_samples

    tex, up = [0.7, 0.35, 0.2], np.array([0.3, 1.0, 0.2])
    scene = mi.load_dict({"type": "scene", "env": make_emitter(mi, up=list(up)), "sphere": {
        "type": "sphere", "bsdf": {"type": "course_phong", "diffuse_reflectance": h.rgb(tex),
                                   "specular_reflectance": h.rgb([0, 0, 0])}}})
    N = fibonacci_sphere(256)
    rng = np.random.default_rng(0)
    view = N + 0.8 * rng.normal(size=N.shape)  # varied view directions above each point
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    view = np.where(np.sum(view * N, 1, keepdims=True) > 0.2, view, N)
    samples = radiance_samples(scene, mi.load_dict({"type": "path", "max_depth": 2}),
                               N + 2 * view, -view, spp=1024)
    mean = samples.mean(axis=1)
    standard_error = samples.std(axis=1, ddof=1) / np.sqrt(samples.shape[1])
    t = 0.5 * (N @ (up / np.linalg.norm(up)) + 1)[:, None]
    expected = np.array(tex) * ((1 - t) * np.array(h.GROUND) + t * np.array(h.SKY))
    assert np.all(np.abs(mean - expected) <= h.Z * standard_error + 1e-6)
    assert standard_error.max() < 0.01  # the bound is tight enough to mean something


def test09_occlusion_breaks_the_agreement(mi):
    """A sphere resting on a plane: near the contact the plane hides the
    ground and the sky, and the path-traced radiance falls well below the
    course's unoccluded ambient (docs/ambient_occlusion.md reports by how much)."""
    from mitsuba_phong.testing import radiance_samples

    scene = mi.load_file(str(SCENES / "sphere_on_plane.xml"))
    # points on the sphere 15° and 150° from its contact point, seen along +x
    # (the ray from p + 3x enters the sphere at p and stays above the plane)
    angles = np.radians([15.0, 150.0])
    N = np.stack([np.sin(angles), -np.cos(angles), np.zeros(2)], axis=1)
    p = np.array([0.0, 1.0, 0.0]) + N
    view = np.array([1.0, 0.0, 0.0])
    samples = radiance_samples(scene, mi.load_dict({"type": "path", "max_depth": 8}),
                               p + 3 * view, np.broadcast_to(-view, p.shape), spp=2048)
    brightness = h.luminance(samples)
    mean = brightness.mean(axis=1)
    standard_error = brightness.std(axis=1, ddof=1) / np.sqrt(brightness.shape[1])
    t = 0.5 * (N[:, 1] + 1)[:, None]
    course = h.luminance(0.5 * ((1 - t) * np.array(h.GROUND) + t * np.array(h.SKY)))
    contact, top = 0, 1
    assert course[contact] - mean[contact] > 0.5 * course[contact]  # far darker
    assert course[contact] - mean[contact] > h.Z * standard_error[contact]  # and not by chance
    assert abs(mean[top] - course[top]) < 0.05 * course[top]  # nearly open sky
