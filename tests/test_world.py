"""The course integrator's world-space evaluation (plugins/_shading.py
world_evaluation, models' *_world components) and lobes.lean_power: the
same values as the local frame within float32 rounding, fewer operations,
a user's model without world-space components through the local frame."""

import numpy as np
import pytest

EPS = 2.0 ** -24


@pytest.fixture(scope="module")
def local_model(mi):
    """course_phong without world-space components, as a user's model is."""
    from mitsuba_phong.models import register_model
    from mitsuba_phong.models.course_phong import CoursePhong

    class LocalCoursePhong(CoursePhong):
        diffuse_world = None
        specular_world = None

    register_model("test_world_local_course_phong", LocalCoursePhong)
    return "test_world_local_course_phong"


def scene(mi, model, options, s, res=64):
    bsdf = {"type": "shading_model", "model": model, "shininess": s, **options}
    return mi.load_dict({
        "type": "scene", "integrator": {"type": "course"},
        "sensor": {"type": "perspective", "fov": 35,
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0.6, 4.5], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                   "sampler": {"type": "independent", "sample_count": 4}},
        "light": {"type": "point", "position": [3, 4, 5]},
        "env": {"type": "hemisphere", "sky": [0.3, 0.36, 0.48], "ground": [0.12, 0.09, 0.06]},
        "sphere": {"type": "sphere", "bsdf": bsdf}})


def render_ops(mi, sc):
    import drjit as dr

    dr.eval(mi.render(sc))
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()
        image = mi.render(sc)
        dr.eval(image)
        ops = max(k.get("operation_count", 0) for k in dr.kernel_history())
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    return np.array(image), ops


def test01_who_offers_world_space(mi, local_model):
    from mitsuba_phong.models import base

    assert base.MODELS["course_phong"].offers_world()
    assert not base.MODELS[local_model].offers_world()
    assert not base.MODELS["ward"].offers_world()  # anisotropic: its tangent is the frame's
    assert not base.MODELS["toon"].offers_world()  # no world-space components


OPTIONS = [{}, {"lobe": "blinn_phong"}, {"specular_mode": "metal", "normalization": "energy"},
           {"highlight": "fast"}]


@pytest.mark.parametrize("s", [1.0, 32.0, 1024.0])
@pytest.mark.parametrize("options", OPTIONS, ids=["phong", "blinn", "metal-energy", "fast"])
def test02_images_within_float32_rounding_of_the_local_frame(mi, local_model, options, s):
    """The course scene through world space and through the local frame:
    the same pixels within the rounding of the versine (a few ulps of
    |R − V| ~ √(2v), which x^s turns into s·√(2v)·δ relative: at most
    √s·e^−½ times the highlight's peak) and of x^s (lean_power: ~3 ulps of
    1 + |y|), 4ε(1 + √s)(1 + peak); and fewer operations."""
    world, world_ops = render_ops(mi, scene(mi, "course_phong", options, s))
    local, local_ops = render_ops(mi, scene(mi, local_model, options, s))
    peak = (s + 2.0) / (2.0 * np.pi) if options.get("normalization") == "energy" else 1.0
    bound = 4.0 * EPS * (1.0 + np.sqrt(s)) * (1.0 + peak)
    assert np.count_nonzero(local) > local.size // 4
    assert np.abs(world - local).max() <= bound
    assert world_ops < local_ops


def test03_lean_power_against_float64(mi):
    """lean_power within 4 ulps of x^s relative to 1 + |s·log x| (power's own
    accuracy), its limits those of power (x^0 = 1, 0^s = 0), and power
    itself where derivatives are asked for."""
    import drjit as dr

    from mitsuba_phong.models import lobes

    rng = np.random.default_rng(3)
    v64 = np.float32(np.concatenate([10 ** rng.uniform(-12, 0, 100000), rng.uniform(0, 1, 50000),
                                     [0.0, 1.0, 1.5]])).astype(np.float64)
    v = mi.Float(v64)
    for s in [0.0, 1.0, 4.0, 32.0, 256.0, 4096.0, 1e6]:
        value = np.array(lobes.lean_power(v, dr.opaque(mi.Float, s)))
        with np.errstate(divide="ignore", invalid="ignore"):
            ref = np.where(v64 < 1.0, np.exp(s * np.log1p(-np.minimum(v64, 1.0))), 1.0 if s == 0.0 else 0.0)
        normal = ref > 1e-30  # below: drjit flushes, as power does
        y = np.abs(s * np.log1p(-np.minimum(v64[normal], 0.999999)))
        assert np.all(np.abs(value[normal] - ref[normal]) <= 4.0 * EPS * (1.0 + y) * ref[normal]), s
        assert np.all(value[v64 >= 1.0] == (1.0 if s == 0.0 else 0.0))
    s = mi.Float(8.0)
    dr.enable_grad(s)
    np.testing.assert_array_equal(np.array(lobes.lean_power(v, s)), np.array(lobes.power(v, s)))


def test04_world_value_against_the_local_value(mi):
    """value_world of random unit directions against value() of the same
    directions in an exact (float64) local frame, for both lobes: within
    the rounding bound of test02."""
    from mitsuba_phong.models import base
    from mitsuba_phong.models.course_phong import CoursePhong

    rng = np.random.default_rng(5)
    n = 20000

    def unit(x):
        return x / np.linalg.norm(x, axis=1, keepdims=True)

    N, V, L = unit(rng.normal(size=(n, 3))), unit(rng.normal(size=(n, 3))), unit(rng.normal(size=(n, 3)))
    V, L = V * np.sign((V * N).sum(1))[:, None], L * np.sign((L * N).sum(1))[:, None]
    frame = mi.Frame3f(mi.Vector3f(N.T))
    s_, t_ = np.array(frame.s, dtype=np.float64).T, np.array(frame.t, dtype=np.float64).T

    def local(x):
        return mi.Vector3f((x * s_).sum(1), (x * t_).sum(1), (x * N).sum(1))

    for lobe in ("phong", "blinn_phong"):
        model, s = CoursePhong(lobe=lobe), 64.0
        p = base.ShadingPoint(diffuse_reflectance=mi.Color3f(0.5, 0.4, 0.3), specular_reflectance=mi.Color3f(1.0),
                              shininess=mi.Float(s))
        world = np.array(model.value_world(base.WorldDirections(mi.Vector3f(N.T), mi.Vector3f(V.T),
                                                                mi.Vector3f(L.T)), p))
        expected = np.array(model.value(local(V), local(L), p))
        assert np.count_nonzero(expected) > expected.size // 2
        assert np.abs(world - expected).max() <= 4.0 * EPS * (1.0 + np.sqrt(s)) * 2.0, lobe
