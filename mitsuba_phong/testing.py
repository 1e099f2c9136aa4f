"""The lab's checks as functions, for tests of the plugins and of users' models."""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np


def _interaction(directions):
    """A local-frame SurfaceInteraction with these ``wi`` (shape (n, 3))."""
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    si = dr.zeros(mi.SurfaceInteraction3f, len(directions))
    si.wi = mi.Vector3f(directions.T.astype(np.float32))
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    return si


def _incidences(theta, count):
    """Each incidence angle (φ = 0 plane) repeated ``count`` times, as (n, 3)."""
    lane_theta = np.repeat(theta, count)
    return np.stack([np.sin(lane_theta), 0 * lane_theta, np.cos(lane_theta)], axis=1)


def directional_albedo(bsdf: mi.BSDF, theta_i, sample_count: int = 1 << 18, seed: int = 0,
                       ctx: mi.BSDFContext | None = None):
    """White-furnace albedo ∫ eval(wi, wo) dωo for incidence angles ``theta_i``
    (radians, measured from the normal, in the φ = 0 plane), estimated as the
    mean of ``sample`` weights: the radiance the BSDF reflects under a white
    environment of radiance 1 (``ctx`` selects components). Returns (albedo,
    standard error), each of shape (len(theta_i), 3)."""
    theta_i = np.atleast_1d(np.asarray(theta_i, dtype=np.float64))
    n = len(theta_i) * sample_count
    si = _interaction(_incidences(theta_i, sample_count))
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, n)
    _, weight = bsdf.sample(ctx or mi.BSDFContext(), si, sampler.next_1d(), sampler.next_2d())
    weight = np.array(weight, dtype=np.float64).T.reshape(len(theta_i), sample_count, 3)
    return weight.mean(axis=1), weight.std(axis=1, ddof=1) / np.sqrt(sample_count)


def radiance_samples(scene: mi.Scene, integrator: mi.Integrator, origins, directions,
                     spp: int, seed: int = 0):
    """``spp`` independent estimates of the radiance ``integrator`` returns
    along each ray (origins, unit directions: arrays of shape (n, 3)), as an
    array of shape (n, spp, 3): per-ray means and standard errors follow."""
    origins, directions = np.asarray(origins, np.float64), np.asarray(directions, np.float64)
    n = len(origins)
    o = np.repeat(origins, spp, axis=0).T
    d = np.repeat(directions, spp, axis=0).T
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, n * spp)
    ray = mi.Ray3f(mi.Point3f(o), mi.Vector3f(d))
    radiance = integrator.sample(scene, sampler, ray)[0]
    return np.array(radiance, dtype=np.float64).T.reshape(n, spp, 3)


# ---------------------------------------------------------------- a harness for shading models

#: Two-sided z bound for Monte Carlo means against expected values: Bonferroni
#: over a check's m comparisons (m <= 1000) keeps the chance of any false
#: failure below 1e-3 (P(|z| > 5) = 5.7e-7 per comparison).
Z = 5.0


def check_sampling(bsdf_dict: dict, incidence_degrees=(0, 45, 80), res: int = 101, ires: int = 16):
    """Mitsuba's χ² test of ``sample`` against ``pdf`` at each incidence (a
    temporary working folder takes chi2_data.py on failure). Raises
    AssertionError naming the incidence that fails."""
    import os
    import tempfile

    import mitsuba.chi2 as chi2

    for theta in incidence_degrees:
        t = np.radians(theta)
        sample, pdf = chi2.BSDFAdapter(bsdf_dict["type"], bsdf_dict,
                                       wi=[float(np.sin(t)), 0.0, float(np.cos(t))])
        test = chi2.ChiSquareTest(domain=chi2.SphericalDomain(), sample_func=sample, pdf_func=pdf,
                                  sample_dim=3, res=res, ires=ires)
        here = os.getcwd()
        with tempfile.TemporaryDirectory() as folder:
            os.chdir(folder)
            try:
                passed = test.run()
            finally:
                os.chdir(here)
        if not passed:
            raise AssertionError(f"sampling does not match pdf at {theta}° incidence: {test.messages}")


def check_energy(bsdf: mi.BSDF, claims_conservation: bool, incidence_degrees=(0, 30, 60, 85),
                 sample_count: int = 1 << 17, ctx: mi.BSDFContext | None = None):
    """White furnace. The albedo from the BSDF's own sampler must equal an
    independent estimate (2π·eval over uniform directions) within Z standard
    errors — a sampler that misses part of eval or mis-weights shows here —
    and, where the model claims conservation, stay <= 1 + Z standard errors.
    ``ctx`` selects components. Returns the albedo per incidence (RGB)."""
    ctx = ctx or mi.BSDFContext()
    theta = np.radians(incidence_degrees)
    sampled, sampled_error = directional_albedo(bsdf, theta, sample_count, ctx=ctx)
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(11, len(theta) * sample_count)
    wo = mi.warp.square_to_uniform_hemisphere(sampler.next_2d())
    si = _interaction(_incidences(theta, sample_count))
    value = np.array(bsdf.eval(ctx, si, wo), dtype=np.float64).T.reshape(len(theta), -1, 3)
    uniform = 2 * np.pi * value.mean(axis=1)
    uniform_error = 2 * np.pi * value.std(axis=1, ddof=1) / np.sqrt(sample_count)
    if not (np.all(np.isfinite(sampled)) and np.all(np.isfinite(uniform))):
        raise AssertionError(f"albedo is not finite: {sampled[:, 0]} (sampled), {uniform[:, 0]} (uniform)")
    gap = np.abs(sampled - uniform) - Z * np.hypot(sampled_error, uniform_error)
    if np.any(gap > 1e-6):
        raise AssertionError(f"sampled albedo {sampled[:, 0]} disagrees with the uniform estimate "
                             f"{uniform[:, 0]} at incidences {list(incidence_degrees)}")
    if claims_conservation and np.any(sampled > 1 + Z * sampled_error + 2.0 ** -20):
        raise AssertionError(f"albedo {sampled.max():.4f} > 1 for a model that claims to conserve energy")
    return sampled


def check_stability(bsdf: mi.BSDF, sample_count: int = 1 << 14, seed: int = 0):
    """eval, pdf and sample give finite values for random directions mixed
    with the hard ones: the normal, grazing (z = 0 and z = 1e-5), below the
    horizon, and wo = wi and its mirror."""
    rng = np.random.default_rng(seed)

    def directions():
        v = rng.normal(size=(sample_count, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        v[::5] = [0, 0, 1]
        v[1::10] = [1, 0, 0]  # exactly grazing
        v[6::10] = [0.99999999995, 0, 1e-5]  # just above the horizon
        v[2::5, 2] = -np.abs(v[2::5, 2])
        return v

    wi, wo = directions(), directions()
    wo[3::5] = wi[3::5]
    wo[4::5] = wi[4::5] * [-1, -1, 1]
    si = _interaction(wi)
    ctx = mi.BSDFContext()
    wo_jit = mi.Vector3f(wo.T.astype(np.float32))
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, sample_count)
    bs, weight = bsdf.sample(ctx, si, sampler.next_1d(), sampler.next_2d())
    for name, value in [("eval", bsdf.eval(ctx, si, wo_jit)), ("pdf", bsdf.pdf(ctx, si, wo_jit)),
                        ("sample weight", weight), ("sampled direction", bs.wo)]:
        if not np.all(np.isfinite(np.array(value))):
            raise AssertionError(f"{name} is not finite for some directions (grazing, normal, "
                                 f"below the horizon or mirrored)")


def check_closed_form(bsdf_dict: dict, expected, res: int = 32, tolerance: float = 5e-5):
    """Render a unit sphere with ``bsdf_dict`` through the ``course``
    integrator (one point light at (2, 3, 4) of colour 1, no ambient) at the
    pixel centres and compare with ``expected(N, V, L)`` (numpy arrays of unit
    vectors, shape (n, 3); returns the expected colours, (n, 3)) at every hit
    pixel whose normal faces the eye, within ``tolerance``."""
    from .rendering import render_pixel_centers

    eye = np.array([0.0, 0.0, 4.0])
    scene = mi.load_dict({
        "type": "scene", "integrator": {"type": "course"},
        "camera": {"type": "perspective", "fov": 40,
                   "to_world": mi.ScalarTransform4f().look_at(origin=eye.tolist(), target=[0, 0, 0],
                                                              up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res}},
        "light": {"type": "point", "position": [2.0, 3.0, 4.0]},
        "sphere": {"type": "sphere", "bsdf": bsdf_dict}})
    image = np.array(render_pixel_centers(scene), dtype=np.float64).reshape(-1, 3)
    sensor = scene.sensors()[0]
    index = np.arange(res * res)
    position = mi.Point2f(((index % res) + 0.5) / res, ((index // res) + 0.5) / res)
    ray, _ = sensor.sample_ray(0.0, 0.5, position, mi.Point2f(0.5))
    si = scene.ray_intersect(ray)
    hit = np.array(si.is_valid())
    N = np.array(si.sh_frame.n, dtype=np.float64).T
    p = np.array(si.p, dtype=np.float64).T
    V = (eye - p) / np.linalg.norm(eye - p, axis=1, keepdims=True)
    L = (np.array([2.0, 3.0, 4.0]) - p)
    L /= np.linalg.norm(L, axis=1, keepdims=True)
    facing = hit & (np.sum(N * V, axis=1) > 0.05)  # away from the silhouette
    error = np.abs(image[facing] - np.asarray(expected(N[facing], V[facing], L[facing])))
    if error.size == 0 or not np.all(error <= tolerance):  # NaN fails too
        raise AssertionError(f"rendered colour differs from the closed form by up to "
                             f"{np.nanmax(error) if error.size else 'nan'} (or is not finite)")


try:  # a pytest fixture for users' tests: `pytest_plugins = ["mitsuba_phong.testing"]`
    import pytest

    @pytest.fixture(scope="session")
    def lab():
        """The mitsuba module, with the variant set and the plugins registered."""
        import mitsuba_phong

        return mitsuba_phong.init()
except ImportError:  # pytest is only needed to test
    pass
