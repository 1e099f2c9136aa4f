"""The `course_phong` BSDF: closed forms at shading points, sampling, traverse."""

import numpy as np
import pytest

import helpers as h

TEX, SPEC = [0.7, 0.35, 0.2], [0.9, 0.8, 0.7]


def make_bsdf(mi, **props):
    return mi.load_dict(dict({"type": "course_phong", "diffuse_reflectance": h.rgb(TEX),
                              "specular_reflectance": h.rgb(SPEC)}, **props))


def directions(theta, phi):
    theta, phi = np.broadcast_arrays(np.asarray(theta, float), np.asarray(phi, float))
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


def interaction(mi, wi):
    wi = np.asarray(wi, float).reshape(-1, 3)
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(wi.T.astype(np.float32))
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    return si


def evaluate(mi, bsdf, wi, wo):
    si = interaction(mi, wi)
    wo = mi.Vector3f(np.asarray(wo, float).reshape(-1, 3).T.astype(np.float32))
    value = bsdf.eval(mi.BSDFContext(), si, wo)
    return np.array(value).T.astype(np.float64)


def closed_form(wi, wo, s, mode, lobe, normalization):
    """π·eval from the formulas, float64: tex·cos θo + tint·k·x^s (course: k = 1,
    no cos θo; energy: Lafortune-Willems or Giesen factors times cos θo)."""
    tex, spec = np.array(TEX), np.array(SPEC)
    cos_o = wo[..., 2]
    if lobe == "phong":
        R = wo * np.array([-1, -1, 1])
        x = np.sum(wi * R, -1)
    else:
        H = (wi + wo) / np.linalg.norm(wi + wo, axis=-1, keepdims=True)
        x = H[..., 2]
    power = np.where(x > 0, np.clip(x, 0, 1), 0) ** s
    if normalization == "course":
        k = np.ones_like(cos_o)
    elif lobe == "phong":
        k = (s + 2) / 2 * cos_o
    else:
        k = (s + 2) * (s + 4) / (8 * (2 ** (-s / 2) + s)) * cos_o
    tint = spec * tex if mode == "metal" else spec
    value = tex * cos_o[..., None] + tint * (k * power)[..., None]
    lit = (wi[..., 2] > 0) & (cos_o > 0)
    return np.where(lit[..., None], value, 0.0)


def test01_create(mi):
    bsdf = mi.load_dict({"type": "course_phong"})
    assert bsdf.component_count() == 2
    assert mi.has_flag(bsdf.flags(), mi.BSDFFlags.DiffuseReflection)
    assert mi.has_flag(bsdf.flags(), mi.BSDFFlags.GlossyReflection)
    assert "CoursePhong" in str(bsdf) and 'specular_mode = "plastic"' in str(bsdf)
    params = mi.traverse(bsdf)
    assert set(params.keys()) == {"diffuse_reflectance.value", "specular_reflectance.value",
                                  "shininess"}
    assert not any(params.flags(k) & mi.ParamFlags.NonDifferentiable for k in params.keys())
    assert params["shininess"][0] == 16.0
    assert params["diffuse_reflectance.value"][0] == pytest.approx(0.5)


@pytest.mark.parametrize("normalization", ["course", "energy"])
@pytest.mark.parametrize("lobe", ["phong", "blinn_phong"])
@pytest.mark.parametrize("mode", ["plastic", "metal"])
def test02_eval_closed_form(mi, mode, lobe, normalization):
    """π·eval over a sweep of incident and outgoing angles (both hemispheres)."""
    theta = np.linspace(0, np.pi, 25)
    ti, to, po = np.meshgrid(theta, theta, np.linspace(0, 2 * np.pi, 13), indexing="ij")
    wi, wo = directions(ti, 0.3), directions(to, po)
    for s in [0.0, 1.0, 16.0, 256.0]:
        bsdf = make_bsdf(mi, shininess=s, specular_mode=mode, lobe=lobe,
                         normalization=normalization)
        value = np.pi * evaluate(mi, bsdf, wi, wo)
        expected = closed_form(wi.reshape(-1, 3), wo.reshape(-1, 3), s, mode, lobe, normalization)
        assert np.all(np.isfinite(value))
        # float32 inputs (2^-24 relative) through x^s: relative error ~ s·2^-23,
        # on values up to (s+2)/2 for the energy normalization
        scale = 1 + (s + 2) / 2 if normalization == "energy" else 2.0
        np.testing.assert_allclose(value, expected, rtol=0, atol=scale * (1 + s) * 2.0 ** -21)


def test03_no_highlight_where_light_is_below(mi):
    """specPct = 0 where N·L <= 0, even where V·R > 0 (and N·H > 0)."""
    wi = directions(np.radians(80), 0.0)
    wo = directions(np.radians([90.0, 95.0, 110.0, 150.0]), np.pi)  # L at or below the horizon
    wo[0, 2] = 0.0  # exactly grazing: cos(π/2) rounds to 6e-17, not 0
    R = wo * np.array([-1, -1, 1])
    assert np.all(np.sum(wi * R, -1)[1:] > 0)  # the mirror lobe does reach the eye
    for lobe in ["phong", "blinn_phong"]:
        value = evaluate(mi, make_bsdf(mi, shininess=1.0, lobe=lobe), np.broadcast_to(wi, wo.shape), wo)
        assert np.all(value == 0)


def highlight_albedo(lobe, s):
    """Normal-incidence albedo of the course highlight (spec = 1): ∫ x^s/π dω,
    x = cos θ for Phong and cos(θ/2) for Blinn-Phong."""
    return 2 / (s + 1) if lobe == "phong" else 8 * (1 - 2 ** (-(s + 2) / 2)) / (s + 2)


def mixture_pdf(wi, wo, s, mode, lobe, normalization):
    """The sampler's density from the formulas: (1 − p)·cos θo/π + p·lobe, p the
    highlight's share of luminance·(normal-incidence albedo), at most 0.99."""
    tint = np.array(SPEC) * np.array(TEX) if mode == "metal" else np.array(SPEC)
    a_spec = h.luminance(tint) * (highlight_albedo(lobe, s) if normalization == "course" else 1)
    p = min(a_spec / (a_spec + h.luminance(TEX)), 0.99)
    if lobe == "phong":
        x = np.sum(wi * wo * np.array([-1, -1, 1]), -1)
        lobe_pdf = np.where(x > 0, (s + 1) / (2 * np.pi) * np.clip(x, 0, 1) ** s, 0)
    else:
        H = (wi + wo) / np.linalg.norm(wi + wo, axis=-1, keepdims=True)
        lobe_pdf = (s + 1) / (2 * np.pi) * H[..., 2] ** s / (4 * np.sum(wo * H, -1))
    pdf = (1 - p) * wo[..., 2] / np.pi + p * lobe_pdf
    return np.where((wi[..., 2] > 0) & (wo[..., 2] > 0), pdf, 0)


@pytest.mark.parametrize("normalization", ["course", "energy"])
@pytest.mark.parametrize("lobe", ["phong", "blinn_phong"])
@pytest.mark.parametrize("s", [0.0, 16.0, 1024.0])
def test04_sample_eval_pdf_consistent(mi, s, lobe, normalization):
    """eval_pdf == (eval, pdf); pdf is the mixture's closed form; sample weight
    == eval/pdf; samples below the horizon get zero weight, no NaN."""
    bsdf = make_bsdf(mi, shininess=s, lobe=lobe, normalization=normalization)
    n = 4096
    rng = np.random.default_rng(1)
    wi = directions(np.arccos(rng.uniform(-0.2, 1, n)), rng.uniform(0, 2 * np.pi, n))
    wi = wi.astype(np.float32).astype(np.float64)  # the reference sees what Mitsuba sees
    si = interaction(mi, wi)
    ctx = mi.BSDFContext()
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(0, n)
    bs, weight = bsdf.sample(ctx, si, sampler.next_1d(), sampler.next_2d())
    value, pdf = bsdf.eval_pdf(ctx, si, bs.wo)
    assert np.array_equal(np.array(value), np.array(bsdf.eval(ctx, si, bs.wo)))
    assert np.array_equal(np.array(pdf), np.array(bsdf.pdf(ctx, si, bs.wo)))
    wo, weight, value, pdf = (np.array(x).T.astype(np.float64) for x in (bs.wo, weight, value, pdf))
    assert np.all(np.isfinite(weight)) and np.all(np.isfinite(pdf))
    valid = (wi[:, 2] > 0) & (wo[:, 2] > 0)
    assert np.all(weight[~valid] == 0) and np.all(pdf[~valid] == 0)
    expected = mixture_pdf(wi, wo, s, "plastic", lobe, normalization)
    # float32 directions: near a sharp peak the lobe's relative error is ~s·2^-22;
    # Blinn-Phong's Jacobian 1/(4·wo·H) adds 2^-22/(wo·H) where wo·H is small
    H = (wi + wo) / np.linalg.norm(wi + wo, axis=-1, keepdims=True)
    jacobian = 2.0 ** -22 / np.maximum(np.abs(np.sum(wo * H, -1)), 1e-12) if lobe != "phong" else 0
    tolerance = 1e-7 + (1e-5 + s * 2.0 ** -22 + jacobian) * expected
    assert np.all(np.abs(pdf - expected) <= tolerance), np.max(np.abs(pdf - expected) / tolerance)
    np.testing.assert_allclose(weight[valid], value[valid] / pdf[valid, None], rtol=1e-5)
    np.testing.assert_allclose(np.array(bs.pdf)[valid], pdf[valid], rtol=1e-6)
    # the highlight was sampled where it should: both lobes got samples
    picked = np.array(bs.sampled_component)
    assert 0 < picked.mean() < 1


def test05_shininess_change_reuses_the_kernel(mi):
    """A new shininess through traverse/update runs the same kernel (hash)."""

    scene = mi.load_dict(h.scene(mi, [{"type": "sphere", "bsdf": make_bsdf(mi)}],
                                 width=16, height=16))
    hashes, images = h.kernels_over(mi, scene, "shape0.bsdf.shininess", [2.0, 50.0, 1000.0])
    assert hashes[0] == hashes[1] == hashes[2], hashes
    assert not np.array_equal(images[0], images[1])  # the new value did take effect


def test06_traverse_update_colours(mi):
    scene = mi.load_dict(h.scene(mi, [{"type": "sphere", "bsdf": make_bsdf(mi)}],
                                 width=16, height=16))
    params = mi.traverse(scene)
    before = h.render(mi, scene)
    params["shape0.bsdf.diffuse_reflectance.value"] = mi.Color3f(0.1, 0.9, 0.1)
    params["shape0.bsdf.specular_reflectance.value"] = mi.Color3f(0.0)
    params.update()
    after = h.render(mi, scene)
    assert np.mean(after[..., 1]) > np.mean(before[..., 1])
    assert np.mean(after[..., 0]) < np.mean(before[..., 0])


@pytest.mark.parametrize("props, message", [
    ({"shininess": -1.0}, "'shininess' must be a finite number >= 0 and <= 1e+06, got -1.0"),
    ({"shininess": float("nan")}, "'shininess' must be a finite number >= 0 and <= 1e+06, got nan"),
    ({"shininess": float("inf")}, "'shininess' must be a finite number >= 0 and <= 1e+06, got inf"),
    ({"specular_mode": "gold"}, "'specular_mode' must be one of \"plastic\", \"metal\", got \"gold\""),
    ({"lobe": "cook"}, "'lobe' must be one of \"phong\", \"blinn_phong\", got \"cook\""),
    ({"normalization": "none"}, "'normalization' must be one of \"course\", \"energy\""),
    ({"diffuse_reflectance": -0.5}, "'diffuse_reflectance' must be a colour with finite channels >= 0 "
                                    "and <= 1e+06, got -0.5"),
    ({"specular_reflectance": float("inf")}, "'specular_reflectance' must be a colour with finite channels"),
    ({"specular_reflectance": 1e20}, "'specular_reflectance' must be a colour with finite channels >= 0 "
                                     "and <= 1e+06, got 1.0000000200408773e+20"),
    ({"diffuse_reflectance": {"type": "rgb", "value": [float("nan"), 0, 0]}},
     "'diffuse_reflectance' must be a colour with finite channels >= 0 and <= 1e+06, got [nan, 0.0, 0.0]"),
    ({"diffuse_reflectance": {"type": "checkerboard", "color1": {"type": "rgb", "value": [0, np.nan, 0]}}},
     "'diffuse_reflectance' must be a colour with finite channels >= 0 and <= 1e+06, got [0.0, nan, 0.0]"),
    ({"specular_reflectance": {"type": "rgb", "value": [2, 0, 0]}},
     "'specular_reflectance': Invalid RGB reflectance value [2, 0, 0], must be in the range [0, 1]"),
])
def test07_bad_parameters_name_the_key(mi, props, message):
    with pytest.raises(Exception) as info:
        mi.load_dict(dict({"type": "course_phong"}, **props))
    assert f"course_phong: {message}" in str(info.value)


def test07b_bitmap_textures_are_checked(mi):
    bitmap = mi.Bitmap(np.array([[[0.5, 0.5, 0.5], [0.5, np.nan, 0.5]]], np.float32))
    with pytest.raises(Exception, match="'diffuse_reflectance' must be a colour with finite "
                                        "channels >= 0 and <= 1e\\+06, got a texture"):
        mi.load_dict({"type": "course_phong", "diffuse_reflectance": {"type": "bitmap", "bitmap": bitmap}})


def test08_sharp_highlight_precision(mi):
    """Near the mirror direction, float32 cannot hold x = V·R (its spacing
    below 1 is 6e-8, while 1 − x = α²/2 is 5e-9 at α = 1e-4 rad), and x^s
    multiplies that rounding by s. The lab computes log x = log1p(−(1 − x))
    from 1 − x = ½‖R − V‖² instead: at s = 1e4 the highlight stays within a
    bound derived from float32 input rounding, which x = dot(V, R) fails."""
    s = 1e4
    alpha = np.array([1e-4, 3e-4, 1e-3, 3e-3, 1e-2])
    theta_o = np.radians(30)
    wi = directions(theta_o + alpha, 0.0)       # the eye alpha off the mirror direction
    wo = directions(np.full_like(alpha, theta_o), np.pi)
    bsdf = make_bsdf(mi, shininess=s, diffuse_reflectance=h.rgb([0, 0, 0]))
    value = np.pi * evaluate(mi, bsdf, wi, wo)[:, 0]
    # R − V has components ~α, each off by ~2^-24 from rounding the inputs:
    # 1 − x = ½‖R − V‖² is off by ~α·2^-23, x^s relatively by s·α·2^-23;
    # plus a few ulps of exp/log and of the final products (8·2^-24).
    exact = SPEC[0] * np.cos(alpha) ** s
    bound = s * alpha * 2.0 ** -23 * 2 + 8 * 2.0 ** -24
    assert np.all(np.abs(value - exact) <= bound * exact), np.abs(value / exact - 1) / bound
    # The bound has teeth: x = dot(V, R) in float32, then x^s, breaks it
    R = (wo * np.array([-1, -1, 1])).astype(np.float32)
    naive = SPEC[0] * np.sum(wi.astype(np.float32) * R, axis=-1, dtype=np.float32).astype(float) ** s
    assert np.any(np.abs(naive - exact) > bound * exact)


def test09_texture_is_evaluated_at_the_hit(mi):
    """diffuse_reflectance as a texture: eval and eval_diffuse_reflectance read it at si.uv."""
    bsdf = mi.load_dict({"type": "course_phong", "specular_reflectance": h.rgb([0, 0, 0]),
                         "diffuse_reflectance": {"type": "checkerboard", "color0": h.rgb([1, 0, 0]),
                                                 "color1": h.rgb([0, 0, 1])}})
    si = interaction(mi, [[0, 0, 1], [0, 0, 1]])
    si.uv = mi.Point2f([0.25, 0.75], [0.25, 0.25])
    albedo = np.array(bsdf.eval_diffuse_reflectance(si)).T
    np.testing.assert_allclose(albedo, [[1, 0, 0], [0, 0, 1]])
    value = np.array(bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(0, 0, 1))).T
    np.testing.assert_allclose(np.pi * value, albedo, rtol=1e-6)


def test10_mitsuba_integrators_render_it(mi):
    """`path` and `direct` render course_phong under the hemisphere, finite."""
    for integrator in [{"type": "path", "max_depth": 3}, {"type": "direct"}]:
        scene = h.scene(mi, [{"type": "sphere", "bsdf": make_bsdf(mi)}], integrator=integrator,
                        width=24, height=24)
        image = h.render(mi, scene, spp=4)
        assert np.all(np.isfinite(image)) and image.mean() > 0.01


def chi2_test(mi, bsdf, wi, s, theta_deg, tmp_path, monkeypatch):
    """Mitsuba's chi² test of sample() against pdf() for one incidence.

    Integration settings, not tolerances: the test integrates pdf over each
    histogram cell; sharp lobes (s >= 256) need finer cells (res 201) and
    finer integration (ires 32), as does 80° incidence, where the lobe is cut
    by the horizon (ires 16). The significance level stays Mitsuba's 0.01."""
    import mitsuba.chi2 as chi2

    monkeypatch.chdir(tmp_path)  # a failing test writes chi2_data.py here
    res, ires = (201, 32) if s >= 256 else (101, 16 if theta_deg >= 80 else 4)
    sample, pdf = chi2.BSDFAdapter(bsdf["type"], bsdf, wi=wi)
    test = chi2.ChiSquareTest(domain=chi2.SphericalDomain(), sample_func=sample, pdf_func=pdf,
                              sample_dim=3, res=res, ires=ires)
    return test


@pytest.mark.parametrize("theta", [0, 45, 80])
@pytest.mark.parametrize("normalization", ["course", "energy"])
@pytest.mark.parametrize("lobe", ["phong", "blinn_phong"])
@pytest.mark.parametrize("s", [1.0, 4.0, 16.0, 64.0, 256.0, 1024.0])
def test11_chi2_sampling(mi, s, lobe, normalization, theta, tmp_path, monkeypatch):
    t = np.radians(theta)
    wi = [float(np.sin(t)), 0.0, float(np.cos(t))]
    bsdf = {"type": "course_phong", "shininess": s, "lobe": lobe, "normalization": normalization}
    test = chi2_test(mi, bsdf, wi, s, theta, tmp_path, monkeypatch)
    assert test.run(), test.messages


def test12_chi2_catches_a_broken_pdf(mi, tmp_path, monkeypatch):
    """The check has teeth: a pdf that claims the lobe of s + 8 while the
    sampler draws s fails the same chi² test."""
    from mitsuba_phong.models import CoursePhong, ShadingPoint, register_model

    class BrokenPdf(CoursePhong):
        def pdf(self, wi, wo, p, diffuse, specular):
            sharper = ShadingPoint(diffuse_reflectance=p.diffuse_reflectance,
                                   specular_reflectance=p.specular_reflectance,
                                   shininess=p.shininess + 8.0)
            return super().pdf(wi, wo, sharper, diffuse, specular)

    register_model("course_phong_broken_pdf", BrokenPdf)
    bsdf = {"type": "shading_model", "model": "course_phong_broken_pdf", "shininess": 16.0,
            "normalization": "energy"}
    test = chi2_test(mi, bsdf, [0.5, 0.0, 0.866], 16.0, 30, tmp_path, monkeypatch)
    assert not test.run()
    assert (tmp_path / "chi2_data.py").exists()


@pytest.mark.parametrize("lobe", ["phong", "blinn_phong"])
def test13_reciprocity(mi, lobe):
    """f(wi, wo) = eval(wi, wo)/cos θo is symmetric for the energy
    normalization, and is not for the course one: its highlight has
    f·cos θo = spec·x^s/π, so f(wi, wo)/f(wo, wi) = cos θi/cos θo. (Only the
    highlight: Lambert is symmetric either way.)"""
    rng = np.random.default_rng(3)
    wi = directions(np.arccos(rng.uniform(0.05, 1, 2000)), rng.uniform(0, 2 * np.pi, 2000))
    wo = directions(np.arccos(rng.uniform(0.05, 1, 2000)), rng.uniform(0, 2 * np.pi, 2000))
    wi, wo = (v.astype(np.float32).astype(np.float64) for v in (wi, wo))
    ratio = {}
    for normalization in ["energy", "course"]:
        bsdf = make_bsdf(mi, shininess=8.0, lobe=lobe, normalization=normalization,
                         diffuse_reflectance=h.rgb([0, 0, 0]))
        forward = evaluate(mi, bsdf, wi, wo)[:, 0] / wo[:, 2]
        backward = evaluate(mi, bsdf, wo, wi)[:, 0] / wi[:, 2]
        lit = np.minimum(forward, backward) > 1e-30  # x^8 not flushed to 0
        assert lit.mean() > 0.5
        ratio[normalization] = forward[lit] / backward[lit]
        cos_ratio = (wi[:, 2] / wo[:, 2])[lit]
    # float32: inputs swap roles, so x^8 and the products round differently:
    # a few ulps times s
    bound = 16 * 8 * 2.0 ** -24
    assert np.abs(ratio["energy"] - 1).max() < bound
    np.testing.assert_allclose(ratio["course"], cos_ratio, rtol=bound)
    assert np.abs(ratio["course"] - 1).max() > 1  # and that is far from symmetric


INCIDENCE = np.radians([0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 85.0, 89.0])
#: Sample weights are float32 (relative rounding ~2^-22 each) summed in float64:
#: besides Z standard errors allow that relative bias.
ROUNDING = 2.0 ** -20


@pytest.mark.parametrize("lobe", ["phong", "blinn_phong"])
def test14_course_normalization_creates_energy(mi, lobe):
    """White furnace, course normalization, diffuse = spec = 1: at normal
    incidence the albedo is diffuse + 2·spec/(s+1) for Phong (the highlight
    integrates cos^s θ/π over the hemisphere; Blinn-Phong's cos^s(θ/2) gives
    8(1 − 2^-(s+2)/2)/(s+2)), more than the 1 it receives."""
    from mitsuba_phong.testing import directional_albedo

    for s in [1.0, 4.0, 16.0, 64.0, 256.0, 1024.0]:
        bsdf = make_bsdf(mi, shininess=s, lobe=lobe, diffuse_reflectance=h.rgb([1, 1, 1]),
                         specular_reflectance=h.rgb([1, 1, 1]))
        albedo, standard_error = directional_albedo(bsdf, [0.0], 1 << 18)
        expected = 1 + highlight_albedo(lobe, s)
        assert np.all(np.abs(albedo - expected) <= h.Z * standard_error + ROUNDING * expected), (s, albedo)
        assert np.all(albedo > 1 + h.Z * standard_error)
    assert expected < 1.01  # by s = 1024 the excess is small, but never gone


@pytest.mark.parametrize("mode", ["plastic", "metal"])
@pytest.mark.parametrize("lobe", ["phong", "blinn_phong"])
def test15_energy_normalization_conserves(mi, lobe, mode):
    """Energy normalization with diffuse + spec <= 1 never reflects more than
    it receives, at any incidence; with diffuse + spec = 1 it reflects exactly
    1 at normal incidence."""
    from mitsuba_phong.testing import directional_albedo

    for tex, spec in [(0.0, 1.0), (0.3, 0.7)]:
        for s in [1.0, 4.0, 16.0, 64.0, 256.0, 1024.0]:
            bsdf = make_bsdf(mi, shininess=s, lobe=lobe, normalization="energy",
                             specular_mode=mode, diffuse_reflectance=h.rgb([tex] * 3),
                             specular_reflectance=h.rgb([spec] * 3))
            albedo, standard_error = directional_albedo(bsdf, INCIDENCE, 1 << 16)
            assert np.all(albedo <= 1 + h.Z * standard_error + ROUNDING), (tex, s, albedo[:, 0])
            if mode == "plastic":
                normal = albedo[0] - 1
                assert np.all(np.abs(normal) <= h.Z * standard_error[0] + ROUNDING), (tex, s, normal)


def test16_furnace_in_mitsubas_path_integrator(mi):
    """The sample-weight albedo is what Mitsuba's path integrator reflects off a
    plane under a white hemisphere (sky = ground = 1): the same furnace."""
    from mitsuba_phong.testing import directional_albedo, radiance_samples

    bsdf_dict = {"type": "course_phong", "shininess": 16.0, "diffuse_reflectance": h.rgb([0.4] * 3),
                 "specular_reflectance": h.rgb([0.6] * 3)}
    scene = mi.load_dict({"type": "scene", "env": {"type": "hemisphere", "sky": [1, 1, 1],
                                                   "ground": [1, 1, 1]},
                          "plane": {"type": "rectangle", "bsdf": bsdf_dict}})
    theta = np.radians([0.0, 60.0])
    view = np.stack([np.sin(theta), np.zeros(2), np.cos(theta)], axis=1)
    samples = radiance_samples(scene, mi.load_dict({"type": "path", "max_depth": 2}),
                               2 * view, -view, spp=1 << 16)
    rendered = samples.mean(axis=1)
    rendered_error = samples.std(axis=1, ddof=1) / np.sqrt(samples.shape[1])
    albedo, albedo_error = directional_albedo(mi.load_dict(bsdf_dict), theta, 1 << 16)
    assert np.all(np.abs(rendered - albedo) <= h.Z * np.hypot(rendered_error, albedo_error))


@pytest.mark.parametrize("glossy_only", [False, True], ids=["all", "glossy only"])
@pytest.mark.parametrize("normalization", ["course", "energy"])
@pytest.mark.parametrize("lobe", ["phong", "blinn_phong"])
def test17_sampled_albedo_matches_an_independent_estimate(mi, lobe, normalization, glossy_only):
    """The furnace through the BSDF's own sampler cannot see a hole in that
    sampler's support (it would read low, and "<= 1" would still pass): compare
    it with the mean of 2π·eval over uniformly drawn directions, for broad
    lobes where that estimate is precise, also at s = 0 and with the diffuse
    term switched off by the context."""
    from mitsuba_phong.testing import check_energy

    ctx = mi.BSDFContext()
    if glossy_only:
        ctx.component = 1
    for s in [0.0, 1.0, 4.0, 16.0]:
        bsdf = make_bsdf(mi, shininess=s, lobe=lobe, normalization=normalization)
        check_energy(bsdf, claims_conservation=False, incidence_degrees=(0, 45, 80),
                     sample_count=1 << 18, ctx=ctx)


@pytest.mark.parametrize("lobe", ["phong", "blinn_phong"])
def test18_chi2_cosine_only_sampling(mi, lobe, tmp_path, monkeypatch):
    """sampling = "cosine" (for comparisons) samples cos θo/π and says so."""
    bsdf = {"type": "course_phong", "shininess": 16.0, "lobe": lobe, "sampling": "cosine"}
    test = chi2_test(mi, bsdf, [0.5, 0.0, 0.866], 16.0, 30, tmp_path, monkeypatch)
    assert test.run(), test.messages
    si = interaction(mi, [[0.5, 0.0, 0.866]] * 3)
    wo = mi.Vector3f([0.0, 0.6, -0.6], [0.0, 0.0, 0.0], [1.0, 0.8, 0.8])
    pdf = np.array(mi.load_dict(bsdf).pdf(mi.BSDFContext(), si, wo))
    np.testing.assert_allclose(pdf, np.array([1.0, 0.8, 0.8]) / np.pi, rtol=1e-6)


def test19_textured_shininess(mi):
    """shininess as a float texture (a checkerboard of 4 and 64): at each pixel
    the render equals course_phong with the constant shininess the texture
    has at that pixel's uv (two highlight sizes, one per kind of cell), and
    the texture's values are traversed and update the render."""
    def scene(bsdf, integrator=None):
        plane = {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale([2.5, 2.5, 1.0]),
                 "bsdf": bsdf}
        return h.scene(mi, [plane], lights=[([0.4, 0.9, 3.0], [6.0, 6.0, 6.0])],
                       integrator=integrator)

    checker = {"type": "checkerboard", "color0": 4.0, "color1": 64.0,
               "to_uv": mi.ScalarTransform3f().scale([3.0, 3.0])}
    textured = mi.load_dict(scene({"type": "course_phong", "shininess": checker}))
    image = h.render(mi, textured)
    constant = {s: h.render(mi, scene({"type": "course_phong", "shininess": s})) for s in (4, 64)}
    # the cells: the texture's float value (eval_1, what a float parameter
    # reads) at each pixel's uv, from Mitsuba's uv AOV at the same pixel centres.
    # (Mitsuba 3.9's checkerboard puts color0 and color1 of eval_1 on the
    # cells where its colour eval puts color1 and color0.)
    uv = h.render(mi, scene({"type": "diffuse"}, {"type": "aov", "aovs": "uv:uv"}))
    si = mi.SurfaceInteraction3f()
    si.uv = mi.Point2f(uv[..., 0].ravel(), uv[..., 1].ravel())
    shininess = np.array(mi.load_dict(checker).eval_1(si)).reshape(uv.shape[:2])
    sharp, broad = shininess == 64.0, shininess == 4.0
    assert sharp.sum() > 300 and broad.sum() > 300 and (sharp | broad).all()
    # the two highlights differ where they are compared
    differ = np.abs(constant[4] - constant[64]).max(axis=-1) > 1e-2
    assert (differ & sharp).sum() > 50 and (differ & broad).sum() > 50
    np.testing.assert_allclose(image[sharp], constant[64][sharp], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(image[broad], constant[4][broad], rtol=1e-5, atol=1e-6)

    params = mi.traverse(textured)
    assert {"shape0.bsdf.shininess.color0.value", "shape0.bsdf.shininess.color1.value"} \
        <= set(params.keys())
    assert params["shape0.bsdf.shininess.color0.value"][0] == 4.0
    params["shape0.bsdf.shininess.color0.value"] = 64.0
    params.update()
    np.testing.assert_allclose(h.render(mi, textured), constant[64], rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("options", [{}, {"specular_mode": "metal", "lobe": "blinn_phong",
                                          "normalization": "energy"}])
def test20_the_plugin_is_the_registered_course_model(mi, options):
    """course_phong is the short name of shading_model with model
    "course_phong": the same pixels, bit for bit, and the same parameters."""
    bsdf = dict({"shininess": 24.0, "diffuse_reflectance": h.rgb([0.6, 0.3, 0.2])}, **options)
    images, keys = [], []
    for plugin in [{"type": "course_phong"}, {"type": "shading_model", "model": "course_phong"}]:
        scene = mi.load_dict(h.scene(mi, [{"type": "sphere", "bsdf": dict(plugin, **bsdf)}],
                                     width=24, height=24))
        images.append(h.render(mi, scene))
        keys.append(sorted(k for k in mi.traverse(scene).keys() if ".bsdf." in k))
    h.assert_same_pixels(scene, None, *images)
    assert keys[0] == keys[1] == ["shape0.bsdf.diffuse_reflectance.value", "shape0.bsdf.shininess",
                                  "shape0.bsdf.specular_reflectance.value"]


@pytest.mark.parametrize("lobe", ["phong", "blinn_phong"])
def test21_the_lecture_view_shades_an_eye_below_the_horizon(mi, lobe):
    """With the eye below the horizon (wi.z < 0, a mesh's silhouette), eval is
    0 in Mitsuba's default context (one-sided, as Mitsuba's integrators see
    it) and the course formula in the course integrator's lecture view (only
    max(N·L, 0) cuts it), finite also where V = −L (no half vector)."""
    from mitsuba_phong.plugins._plugin import lecture_view

    bsdf = make_bsdf(mi, lobe=lobe, shininess=8.0)
    wi = directions(np.radians([100.0, 120.0, 170.0, 135.0]), [0.0, 2.0, 4.0, np.pi])
    wo = np.vstack([directions(np.radians([30.0, 60.0, 10.0]), [np.pi, 1.0, 2.0]), -wi[3:]])
    si = interaction(mi, wi)
    wo_mi = mi.Vector3f(wo.T.astype(np.float32))
    one_sided = np.array(bsdf.eval(mi.BSDFContext(), si, wo_mi)).T
    lecture = np.array(bsdf.eval(lecture_view(mi.BSDFContext()), si, wo_mi)).T * np.pi
    assert np.all(one_sided == 0)
    assert np.isfinite(lecture).all()
    tex, spec = np.array(TEX), np.array(SPEC)
    if lobe == "phong":
        x = np.sum(wi * wo * [-1, -1, 1], -1)
    else:
        half = wi + wo
        length = np.linalg.norm(half, axis=-1, keepdims=True)
        x = np.where(length[..., 0] > 0, (half / np.maximum(length, 1e-30))[..., 2], 0.0)
    expected = tex * wo[:, 2:3] + spec * (np.maximum(x, 0) ** 8)[:, None]
    # float32: a few ulps a term, x's rounding amplified s = 8 times in x^s (8·2^-23 = 1e-6)
    np.testing.assert_allclose(lecture, expected, rtol=1e-5, atol=1e-6)
