"""Pluggable shading models through the reusable harness (mitsuba_phong.testing)."""

import drjit as dr
import numpy as np
import pytest

from mitsuba_phong.models import MODELS

#: Every model shipped, over its whole declared space: check_model draws the
#: option rows (for course_phong every pair of choices), the corners, branch
#: values and random interior points of the parameters, incidences to 89°.
SHIPPED = ["course_phong", "toon", "oren_nayar", "ward", "cool_warm"]


def wrap_model():
    """The issue's example of a user's model: wrap lighting and a tinted sheen."""
    from mitsuba_phong.models import ShadingModel

    class Wrap(ShadingModel):
        parameters = {"wrap": 0.5, "tint": (1.0, 1.0, 1.0)}
        bounds = {"wrap": (0.0, 1.0)}

        def diffuse(self, wi, wo, p):
            return p.diffuse_reflectance * dr.inv_pi * dr.maximum((wo.z + p.wrap) / (1 + p.wrap), 0)

        def specular(self, wi, wo, p):
            return p.tint * p.specular_reflectance * dr.inv_pi * dr.square(dr.maximum(wo.z, 0))

    return Wrap


def white(model, **extra):
    return dict({"type": "shading_model", "model": model, "diffuse_reflectance": {"type": "rgb", "value": [1, 1, 1]},
                 "specular_reflectance": {"type": "rgb", "value": [0.5, 0.5, 0.5]}}, **extra)


@pytest.mark.parametrize("model, extra, conserving", [("oren_nayar", {"roughness": 0.8}, False),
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
    """Declare parameters, write the components, register, select by name,
    check with the harness; the parameters are traversed under their names."""
    from mitsuba_phong import testing
    from mitsuba_phong.models import register_model

    Wrap = wrap_model()
    register_model("wrap", Wrap)
    bsdf = {"type": "shading_model", "model": "wrap", "wrap": 0.3,
            "tint": {"type": "rgb", "value": [1, 0, 0]}}
    assert set(lab.traverse(lab.load_dict(bsdf)).keys()) == {
        "diffuse_reflectance.value", "specular_reflectance.value", "wrap", "tint.value"}
    testing.check_sampling(bsdf, incidence_degrees=(30,))
    testing.check_stability(lab.load_dict(bsdf))

    def expected(N, V, L):
        n_dot_l = np.sum(N * L, 1)
        lit = (n_dot_l > 0)[:, None]
        diffuse = 0.5 * np.maximum((n_dot_l + 0.3) / 1.3, 0)[:, None]
        return lit * (diffuse + np.array([1.0, 0, 0]) * np.square(n_dot_l)[:, None])

    testing.check_closed_form(bsdf, expected)


def test04_the_harness_rejects_broken_models(lab):
    """A wrong pdf, NaN at grazing, an energy gain in a model that claims
    conservation, and NaN for an eye below the horizon in a model that claims
    to shade there (the lecture's silhouettes) are each caught."""
    from mitsuba_phong import testing
    from mitsuba_phong.models import ShadingModel, register_model

    class WrongPdf(ShadingModel):
        def diffuse(self, wi, wo, p):
            return p.diffuse_reflectance * dr.inv_pi * wo.z

        def pdf(self, wi, wo, p, diffuse, specular):  # claims uniform, samples the default mixture
            return dr.select(wo.z > 0, 0.5 * dr.inv_pi, 0.0)

    class NanAtGrazing(ShadingModel):
        def diffuse(self, wi, wo, p):  # NaN for an eye within 1e-3 of the horizon
            g = dr.sqrt(wi.z - 1e-3)
            return p.diffuse_reflectance * dr.inv_pi * wo.z * g / g

    class Brightener(ShadingModel):
        energy_conserving = True

        def diffuse(self, wi, wo, p):
            return 1.5 * p.diffuse_reflectance * dr.inv_pi * wo.z

    class NanTurnedAway(ShadingModel):
        shades_turned_away = True

        def diffuse(self, wi, wo, p):  # NaN wherever the eye is below the horizon
            return p.diffuse_reflectance * dr.inv_pi * wo.z * dr.sqrt(wi.z) / dr.sqrt(dr.abs(wi.z))

    for name, cls in [("wrong_pdf", WrongPdf), ("nan_at_grazing", NanAtGrazing), ("brightener", Brightener),
                      ("nan_turned_away", NanTurnedAway)]:
        register_model(name, cls)
    with pytest.raises(AssertionError, match="sampling does not match pdf"):
        testing.check_sampling({"type": "shading_model", "model": "wrong_pdf"}, incidence_degrees=(30,))
    with pytest.raises(AssertionError, match="is not finite"):
        testing.check_stability(lab.load_dict({"type": "shading_model", "model": "nan_at_grazing"}))
    bright = lab.load_dict(white("brightener"))
    with pytest.raises(AssertionError, match="claims to conserve energy"):
        testing.check_energy(bright, bright.m_model.energy_conserving)
    turned = lab.load_dict(white("nan_turned_away"))
    testing.check_stability(turned)  # Mitsuba's view: no eye below the horizon is shaded
    with pytest.raises(AssertionError, match="not finite and non-negative for some eyes below the horizon"):
        testing.check_turned_away(turned, True)


def test05_unknown_model_and_parameters_are_named(lab):
    with pytest.raises(Exception, match="shading_model: 'model' must be one of .*got \"gooch\""):
        lab.load_dict({"type": "shading_model", "model": "gooch"})
    with pytest.raises(Exception, match="shading_model \\(oren_nayar\\): 'roughness' must be a finite number >= 0 and <= 1.6, got 3.0"):
        lab.load_dict({"type": "shading_model", "model": "oren_nayar", "roughness": 3.0})
    with pytest.raises(Exception, match="unreferenced property"):
        lab.load_dict({"type": "shading_model", "model": "oren_nayar", "bands": 3.0})


def test06_declarations_are_checked_when_registering(lab):
    from mitsuba_phong.models import ShadingModel, register_model

    class Nothing(ShadingModel):
        pass

    class Reserved(ShadingModel):
        parameters = {"diffuse_reflectance": 1.0}

        def diffuse(self, wi, wo, p):
            return p.diffuse_reflectance

    with pytest.raises(TypeError, match="defines neither diffuse\\(\\) nor specular\\(\\)"):
        register_model("nothing", Nothing)
    with pytest.raises(TypeError, match="cannot declare a parameter 'diffuse_reflectance'"):
        register_model("reserved", Reserved)


@pytest.mark.parametrize("model", SHIPPED)
def test07_check_model_passes_every_shipped_model(lab, model):
    """At every setting it draws; every χ² test's quadrature converges (only
    a cosine sampler's albedo of a sharp lobe and a declared jump's gradient
    may be left unchecked, and are said)."""
    from mitsuba_phong import testing
    from mitsuba_phong.testing import space

    checks = testing.check_model(model)
    reciprocal = any(lab.load_dict({"type": "shading_model", "model": model, **row}).m_model.reciprocal
                     for row in space.option_rows(MODELS[model]))
    assert checks == ["sampling", "energy"] + (["reciprocity"] if reciprocal else []) + ["stability"] + \
        (["world space"] if MODELS[model].offers_world() else []) + ["terminator", "turned away", "gradient"]
    assert all(u.startswith(("the sampled albedo", "the gradient of shininess = 0")) for u in checks.unchecked), \
        checks.unchecked


def test08_check_model_takes_a_class_and_leaves_the_registry_alone(lab):
    from mitsuba_phong import testing

    Wrap = wrap_model()
    before = dict(MODELS)
    assert testing.check_model(Wrap, wrap=0.0, tint=(1.0, 0.5, 0.25)) == \
        ["sampling", "energy", "stability", "terminator", "turned away", "gradient"]
    assert MODELS == before


class Lambert:
    """Lambert, the base of the broken models below (a mixin: no components of its own)."""

    def diffuse(self, wi, wo, p):
        return p.diffuse_reflectance * dr.inv_pi * wo.z


def broken_models():
    from mitsuba_phong.models import ShadingModel

    class WrongPdf(Lambert, ShadingModel):
        def pdf(self, wi, wo, p, diffuse, specular):  # claims uniform, samples the default mixture
            return dr.select(wo.z > 0, 0.5 * dr.inv_pi, 0.0)

    class NanAtGrazing(Lambert, ShadingModel):
        def diffuse(self, wi, wo, p):  # NaN for an eye within 1e-3 of the horizon
            g = dr.sqrt(wi.z - 1e-3)
            return super().diffuse(wi, wo, p) * g / g

    class NanAtABound(Lambert, ShadingModel):
        parameters = {"k": 0.5}
        bounds = {"k": (0.0, 1.0)}

        def diffuse(self, wi, wo, p):  # 0/0 at k = 1 only
            return super().diffuse(wi, wo, p) * (1.0 - p.k) / (1.0 - p.k)

    class Brightener(Lambert, ShadingModel):
        energy_conserving = True

        def diffuse(self, wi, wo, p):
            return 1.5 * super().diffuse(wi, wo, p)

    class FalselyReciprocal(Lambert, ShadingModel):
        reciprocal = True

        def diffuse(self, wi, wo, p):  # brighter towards a grazing eye: f depends on wi alone
            return super().diffuse(wi, wo, p) * (1.5 - 0.5 * wi.z)

    class DetachedGradient(Lambert, ShadingModel):
        parameters = {"k": 0.5}
        bounds = {"k": (0.0, 1.0)}

        def diffuse(self, wi, wo, p):  # k scales eval, but AD does not see it
            return super().diffuse(wi, wo, p) * (0.5 + 0.5 * dr.detach(p.k))

    class SubtractsLight(Lambert, ShadingModel):
        def specular(self, wi, wo, p):  # a "highlight" below 0: renders reached -1.62 with exit 0
            return -0.3 * p.specular_reflectance * wo.z

    class Enormous(Lambert, ShadingModel):
        def diffuse(self, wi, wo, p):  # finite, and overflows float32 once a light multiplies it
            return 1e30 * super().diffuse(wi, wo, p)

    return [(WrongPdf, "sampling: χ² rejects the sampler against the pdf .* at defaults at θi = 0°"),
            (SubtractsLight, "stability: eval is negative"),
            (Enormous, "stability: eval exceeds 1e\\+06, the largest a BSDF may be \\(\\d.\\d+e\\+2\\d\\)"),
            (NanAtGrazing, "stability: eval is not finite"),
            (NanAtABound, "stability: eval is not finite .* at .*k = 1,"),
            (Brightener, "energy: albedo .* > 1 for a model that claims to conserve energy"),
            (FalselyReciprocal, "reciprocity: f\\(wi, wo\\)/cos θo = .* for a model that claims reciprocity"),
            (DetachedGradient, "gradient: d/d k of the mean of eval is 0 by AD but 0.\\d")]


def test09_check_model_names_the_failed_check(lab, tmp_path, monkeypatch, capsys):
    """Each broken model fails with its check named, quietly and in place: the
    χ² test prints nothing and writes no chi2_data.py."""
    from mitsuba_phong import testing

    monkeypatch.chdir(tmp_path)
    for cls, message in broken_models():
        with pytest.raises(AssertionError, match=f"^check_model\\({cls.__name__}\\): {message}"):
            testing.check_model(cls)
    assert capsys.readouterr().out == ""
    assert list(tmp_path.iterdir()) == []


def test10_components_follow_the_model(lab):
    """A model with only a specular component: one glossy component, the
    course integrator's diffuse AOV stays black and its specular AOV holds the
    whole light term; a context asking for the diffuse component gets zero."""
    from mitsuba_phong.models import ShadingModel, register_model

    import helpers as h

    class Sheen(ShadingModel):
        def specular(self, wi, wo, p):
            return p.specular_reflectance * dr.inv_pi * dr.square(1 - wi.z) * wo.z

    register_model("sheen_only", Sheen)
    bsdf = lab.load_dict({"type": "shading_model", "model": "sheen_only"})
    assert bsdf.component_count() == 1
    assert lab.has_flag(bsdf.flags(), lab.BSDFFlags.GlossyReflection)
    assert not lab.has_flag(bsdf.flags(), lab.BSDFFlags.DiffuseReflection)
    scene = h.scene(lab, [{"type": "sphere", "bsdf": {"type": "shading_model", "model": "sheen_only"}}],
                    ambient=False, width=16, height=16,
                    integrator={"type": "course", "aovs": "diffuse,specular"})
    image = h.render(lab, scene)
    colour, diffuse, specular = image[..., :3], image[..., 3:6], image[..., 6:9]
    assert np.all(diffuse == 0) and specular.max() > 0.01
    np.testing.assert_array_equal(colour, specular)  # one term: the sum adds nothing to it


@pytest.mark.parametrize("raised, shown", [("GeneratorExit()", "GeneratorExit"),
                                           ("Stop('no models today')", "Stop: no models today"),
                                           ("SystemExit('bye')", "called sys.exit('bye')")],
                         ids=["GeneratorExit", "a BaseException of its own", "SystemExit"])
def test11_a_models_file_raising_any_base_exception_is_one_line(lab, tmp_path, raised, shown):
    """What a --models file raises, BaseExceptions too (GeneratorExit went
    through as itself, a traceback), is one ImportError line naming the file;
    KeyboardInterrupt stays an interrupt."""
    from mitsuba_phong.models import import_models

    path = tmp_path / "raises.py"
    path.write_text(f"class Stop(BaseException):\n    pass\n\nraise {raised}\n")
    with pytest.raises(ImportError) as error:
        import_models(str(path))
    assert f"models from '{path}'" in str(error.value) and shown in str(error.value)
    assert len(str(error.value).splitlines()) == 1
    path.write_text("raise KeyboardInterrupt\n")
    with pytest.raises(KeyboardInterrupt):
        import_models(str(path))


def declaring(parameters, bounds=None):
    from mitsuba_phong.models import ShadingModel

    class Declared(ShadingModel):
        def diffuse(self, wi, wo, p):
            return p.diffuse_reflectance * dr.maximum(wo.z, 0.0)

    Declared.parameters, Declared.bounds = parameters, bounds or {}
    return Declared


BAD_DECLARATIONS = [
    ("Float('a')", lambda F, R: {"k": F("a")}, None, "the parameter 'k': default must be a finite number, got 'a'"),
    ("NaN default", lambda F, R: {"k": float("nan")}, None, "the parameter 'k': default must be a finite number, got nan"),
    ("infinite default", lambda F, R: {"k": F(float("inf"))}, None, "default must be a finite number, got inf"),
    ("RGB channel inf", lambda F, R: {"k": (0.5, 0.5, float("inf"))}, None,
     "the parameter 'k': default must be a colour with finite channels, got (0.5, 0.5, inf)"),
    ("default out of bounds", lambda F, R: {"k": F(5.0, bounds=(0, 1))}, None,
     "the parameter 'k': default 5.0 is outside the bounds [0, 1]"),
    ("RGB out of bounds", lambda F, R: {"k": R((0.5, 0.5, 2.0), bounds=(0, 1))}, None,
     "default (0.5, 0.5, 2.0) is outside the bounds each channel [0, 1]"),
    ("inverted bounds", lambda F, R: {"k": F(0.5, bounds=(1, 0))}, None,
     "the parameter 'k': bounds must be (minimum, maximum), numbers (±inf for an open side, the minimum first), "
     "got (1.0, 0.0)"),
    ("NaN bounds", lambda F, R: {"k": 0.5}, {"k": (float("nan"), 1.0)}, "the parameter 'k': bounds must be"),
    ("text bounds", lambda F, R: {"k": F(0.5, bounds=("x", 1))}, None, "bounds must be (minimum, maximum)"),
    ("inverted slider", lambda F, R: {"k": F(0.5, soft=(2, 1))}, None,
     "the parameter 'k': soft (a slider's range) must be (minimum, maximum), finite numbers, got (2, 1)"),
    ("log not a bool", lambda F, R: {"k": F(0.5, log="yes")}, None, "the parameter 'k': log must be True or False"),
    ("Mitsuba's 'type'", lambda F, R: {"type": 1.0}, None, "cannot declare a parameter 'type': a parameter's name "
     "is a Python identifier other than model, diffuse_reflectance, specular_reflectance, type, id"),
    ("Mitsuba's 'id'", lambda F, R: {"id": 1.0}, None, "cannot declare a parameter 'id'"),
]


@pytest.mark.parametrize("make, bounds, message", [case[1:] for case in BAD_DECLARATIONS],
                         ids=[case[0] for case in BAD_DECLARATIONS])
def test12_bad_parameter_values_are_refused_when_registering(lab, make, bounds, message):
    """A declaration that would fail only when a scene loads (NaN, infinite,
    out-of-bounds defaults, inverted or NaN bounds), or make `mitsuba-phong
    models` a traceback (Float("a")), or take a key of Mitsuba's loaders, is
    one TypeError at registration naming the model and the parameter; open
    bounds (±inf) stay allowed."""
    from mitsuba_phong.models import MODELS, RGB, Float, register_model

    with pytest.raises(TypeError) as error:
        register_model("declared", declaring(make(Float, RGB), bounds))
    assert str(error.value).startswith("register_model: 'declared': ") and message in str(error.value)
    assert "declared" not in MODELS
    register_model("open_bounds", declaring({"k": Float(-2.0, bounds=(-float("inf"), float("inf")))}))
    MODELS.pop("open_bounds")


def test13_a_model_returning_numpy_is_named_with_its_method(lab, tmp_path):
    """A model that returns a numpy array: the render's error names the
    model, the method and the type (before: "size of output variable ... is
    3", and "failed (see above)!" on the command line)."""
    from mitsuba_phong.models import MODELS, ShadingModel, register_model

    class Numpy(ShadingModel):
        def diffuse(self, wi, wo, p):
            return np.ones(3)

    class Listed(ShadingModel):
        def diffuse(self, wi, wo, p):
            return p.diffuse_reflectance

        def specular(self, wi, wo, p):
            return [0.0, 0.0, 0.0]

    for name, model, said in [("numpy_model", Numpy, "Numpy.diffuse() returned a numpy.ndarray"),
                              ("list_model", Listed, "Listed.specular() returned a list")]:
        register_model(name, model)
        try:
            scene = lab.load_dict({
                "type": "scene", "integrator": {"type": "path"}, "light": {"type": "constant"},
                "sensor": {"type": "perspective", "film": {"type": "hdrfilm", "width": 4, "height": 4},
                           "to_world": lab.ScalarTransform4f().look_at([0, 0, 5], [0, 0, 0], [0, 1, 0])},
                "shape": {"type": "sphere", "bsdf": {"type": "shading_model", "model": name}}})
            with pytest.raises(Exception) as error:
                lab.render(scene, spp=1)
        finally:
            MODELS.pop(name)
        chain, cause = [], error.value
        while cause is not None:
            chain.append(str(cause))
            cause = cause.__cause__ or cause.__context__
        expected = f"shading_model ({name}): {said} where a drjit value (mi.Spectrum, mi.Float) or a number was expected"
        assert any(expected == text for text in chain), chain
