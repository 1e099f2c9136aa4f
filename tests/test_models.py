"""Pluggable shading models through the reusable harness (mitsuba_phong.testing)."""

import drjit as dr
import numpy as np
import pytest



def white(model, **extra):
    return dict({"type": "shading_model", "model": model, "diffuse_reflectance": {"type": "rgb", "value": [1, 1, 1]},
                 "specular_reflectance": {"type": "rgb", "value": [0.5, 0.5, 0.5]}}, **extra)


@pytest.mark.parametrize("model, extra, conserving", [("oren_nayar", {"roughness": 0.8}, True),
                                                      ("toon", {"bands": 4.0}, False)])
def test01_shipped_models_pass_the_harness(lab, model, extra, conserving):
    from mitsuba_phong import testing

    bsdf_dict = white(model, **extra)
    testing.check_sampling(bsdf_dict)
    testing.check_stability(lab.load_dict(bsdf_dict))
    albedo = testing.check_energy(lab.load_dict(bsdf_dict), conserving)
    if model == "toon":
        assert albedo.max() > 1  # cel shading brightens: it does not claim conservation


def test02_oren_nayar_at_zero_roughness_is_lambert(lab):
    """σ = 0: A = 1, B = 0: π·eval = tex·cos θo, so the course integrator shows
    tex·c·max(N·L, 0)."""
    from mitsuba_phong import testing

    tex = np.array([0.6, 0.3, 0.2])
    bsdf = {"type": "shading_model", "model": "oren_nayar", "roughness": 0.0,
            "diffuse_reflectance": {"type": "rgb", "value": tex.tolist()}}
    testing.check_closed_form(bsdf, lambda N, V, L: tex * np.maximum(np.sum(N * L, 1), 0)[:, None])


def test03_a_user_model_in_a_few_lines(lab):
    """Register a class, select it by name, check it with the harness."""
    from mitsuba_phong import testing
    from mitsuba_phong.models import ShadingModel, register_model

    class HalfLambert(ShadingModel):
        def eval(self, wi, wo, tex, spec):
            return tex * dr.inv_pi * dr.square(0.5 * wo.z + 0.5)

    register_model("half_lambert", HalfLambert)
    bsdf = {"type": "shading_model", "model": "half_lambert"}
    testing.check_sampling(bsdf, incidence_degrees=(30,))
    testing.check_stability(lab.load_dict(bsdf))
    testing.check_closed_form(bsdf, lambda N, V, L: 0.5 * np.square(0.5 * np.sum(N * L, 1) + 0.5)[:, None]
                              * np.ones(3) * (np.sum(N * L, 1) > 0)[:, None])


def test04_the_harness_rejects_broken_models(lab):
    """A wrong pdf, NaN at grazing, and an energy gain in a model that claims
    conservation are each caught."""
    from mitsuba_phong import testing
    from mitsuba_phong.models import ShadingModel, register_model

    class WrongPdf(ShadingModel):
        def eval(self, wi, wo, tex, spec):
            return tex * dr.inv_pi * wo.z

        def pdf(self, wi, wo, tex, spec):  # claims uniform, samples cosine
            return dr.select(wo.z > 0, 0.5 * dr.inv_pi, 0.0)

    class NanAtGrazing(ShadingModel):
        def eval(self, wi, wo, tex, spec):  # NaN for an eye within 1e-3 of the horizon
            g = dr.sqrt(wi.z - 1e-3)
            return tex * dr.inv_pi * wo.z * g / g

    class Brightener(ShadingModel):
        energy_conserving = True

        def eval(self, wi, wo, tex, spec):
            return 1.5 * tex * dr.inv_pi * wo.z

    for name, cls in [("wrong_pdf", WrongPdf), ("nan_at_grazing", NanAtGrazing), ("brightener", Brightener)]:
        register_model(name, cls)
    with pytest.raises(AssertionError, match="sampling does not match pdf"):
        testing.check_sampling({"type": "shading_model", "model": "wrong_pdf"}, incidence_degrees=(30,))
    with pytest.raises(AssertionError, match="is not finite"):
        testing.check_stability(lab.load_dict({"type": "shading_model", "model": "nan_at_grazing"}))
    bright = lab.load_dict(white("brightener"))
    with pytest.raises(AssertionError, match="claims to conserve energy"):
        testing.check_energy(bright, bright.m_model.energy_conserving)


def test05_unknown_model_and_parameters_are_named(lab):
    with pytest.raises(Exception, match="shading_model: 'model' must be one of .*got \"gooch\""):
        lab.load_dict({"type": "shading_model", "model": "gooch"})
    with pytest.raises(Exception, match="oren_nayar: 'roughness' must be in"):
        lab.load_dict({"type": "shading_model", "model": "oren_nayar", "roughness": 3.0})
    with pytest.raises(Exception, match="unknown parameters \\['bands'\\]"):
        lab.load_dict({"type": "shading_model", "model": "oren_nayar", "bands": 3.0})


def test06_functions_and_single_terms_register_too(lab):
    """A whole model as a function, or only a diffuse term (the course
    highlight completes it), selected by name like a class."""
    from mitsuba_phong import testing
    from mitsuba_phong.models import register_model

    register_model("half_lambert_function",
                   lambda wi, wo, tex, spec: tex * dr.inv_pi * dr.square(0.5 * wo.z + 0.5))
    register_model("wrap_diffuse", diffuse=lambda wi, wo, tex: tex * dr.inv_pi * 0.5 * (wo.z + 1) * wo.z)
    half = lambda N, V, L: (0.5 * np.square(0.5 * np.sum(N * L, 1) + 0.5) * (np.sum(N * L, 1) > 0))[:, None]
    testing.check_closed_form({"type": "shading_model", "model": "half_lambert_function"},
                              lambda N, V, L: half(N, V, L) * np.ones(3))

    def wrap_with_course_highlight(N, V, L):
        n_dot_l = np.sum(N * L, 1)
        R = 2 * n_dot_l[:, None] * N - L
        highlight = np.clip(np.sum(V * R, 1), 0, 1) ** 16
        lit = n_dot_l > 0
        return ((0.5 * 0.5 * (n_dot_l + 1) * n_dot_l + highlight) * lit)[:, None] * np.ones(3)

    bsdf = {"type": "shading_model", "model": "wrap_diffuse", "shininess": 16.0}
    # highlight x^16 from float32 directions: s·2^-22 relative on top of 5e-5
    testing.check_closed_form(bsdf, wrap_with_course_highlight, tolerance=5e-5 + 16 * 2.0 ** -22)
    testing.check_stability(lab.load_dict(bsdf))
