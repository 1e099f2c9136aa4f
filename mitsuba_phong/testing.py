"""The lab's checks as functions, for tests of the plugins and of users' models."""

from __future__ import annotations

from collections.abc import Callable, Sequence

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
                       ctx: mi.BSDFContext | None = None) -> tuple[np.ndarray, np.ndarray]:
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
                     spp: int, seed: int = 0) -> np.ndarray:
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


def check_sampling(bsdf_dict: dict, incidence_degrees: Sequence[float] = (0, 45, 80), res: int = 101,
                   ires: int = 16) -> None:
    """Mitsuba's χ² test of ``sample`` against ``pdf`` at each incidence.
    Quiet: nothing is printed and no chi2_data.py is written (the working
    folder is left alone). Raises AssertionError naming the incidence that
    fails, with mitsuba.chi2's messages."""
    import mitsuba.chi2 as chi2

    for theta in incidence_degrees:
        t = np.radians(theta)
        sample, pdf = chi2.BSDFAdapter(bsdf_dict["type"], bsdf_dict,
                                       wi=[float(np.sin(t)), 0.0, float(np.cos(t))])
        test = chi2.ChiSquareTest(domain=chi2.SphericalDomain(), sample_func=sample, pdf_func=pdf,
                                  sample_dim=3, res=res, ires=ires)
        # quiet=True: ChiSquareTest.run neither prints its messages nor dumps
        # the tables to ./chi2_data.py (it does both only when not quiet)
        if not test.run(quiet=True):
            messages = test.messages.replace(
                ' Target density and histogram were written to "chi2_data.py".', "").replace(
                ' Target density and histogram were written to "chi2_data.py', "")
            raise AssertionError(f"sampling does not match pdf at {theta}° incidence: "
                                 f"{' '.join(messages.split())}")


def check_energy(bsdf: mi.BSDF, claims_conservation: bool,
                 incidence_degrees: Sequence[float] = (0, 30, 60, 85), sample_count: int = 1 << 17,
                 ctx: mi.BSDFContext | None = None) -> np.ndarray:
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


def check_stability(bsdf: mi.BSDF, sample_count: int = 1 << 14, seed: int = 0) -> None:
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


def check_closed_form(bsdf_dict: dict, expected: Callable[..., np.ndarray], res: int = 32,
                      tolerance: float = 5e-5) -> None:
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


# ---------------------------------------------------------------- the whole harness on a model

#: Relative tolerance of reciprocity, f(wi, wo)/cos θo = f(wo, wi)/cos θi: both
#: sides are the same formula of the same float32 inputs, evaluated in another
#: order, so they differ by rounding only: 2^10 ulps of float32 (2^-24) leaves
#: room for a few dozen operations whose error an exponent amplifies (a
#: highlight x^s multiplies the relative error of x by s·|log x|, up to ~30
#: where x^s is still above e^-30 of the peak; below that the absolute term,
#: RECIPROCITY_RTOL × the largest value, takes over). A false claim is off by
#: O(1) (e.g. 1/cos θo against 1/cos θi).
RECIPROCITY_RTOL = 2.0 ** -14
#: Central differences: step h = GRADIENT_STEP · scale, the scale |θ| (1 at
#: θ = 0): a roughness of 0.1 varies the model on a scale of 0.1, not 1 (a
#: step of 2^-7 there was 8% of Ward's α and off by 1.5%). The error is
#: truncation h²/6 · (third derivative of Q) plus rounding: Q is a float64 mean
#: of float32 evals of relative error k·2^-24 (k ~ 100 for sharp lobes), so the
#: difference quotient carries ~k·2^-24·|Q|/h. h = 2^-7 of the scale balances
#: them: truncation ~1e-5 of the gradient times the curvature (scale² · third
#: derivative / first), rounding ~2^-17·k ≈ 1e-3 of |Q|/scale.
GRADIENT_STEP = 2.0 ** -7
#: |AD − FD| <= GRADIENT_RTOL·max(|AD|, |FD|) + GRADIENT_ATOL·|Q|/scale: 1% for
#: the truncation, with room for 1000× a quadratic's curvature, and 2^-10 of
#: the quantity per unit of relative change for the rounding above. A wrong
#: gradient — a detached term, a missing factor — is off by far more.
GRADIENT_RTOL = 1e-2
GRADIENT_ATOL = 2.0 ** -10
#: Direction pairs of the reciprocity and gradient checks (upper hemisphere,
#: cos θ >= 0.02: the horizon's cut is the stability check's business).
PAIR_COUNT = 4096


def _model_of(model):
    """(name, class, registered here?) for a registered name or a ShadingModel subclass."""
    from .models import MODELS, ShadingModel, register_model

    if isinstance(model, str):
        if model not in MODELS:
            raise ValueError(f"check_model: unknown model '{model}'; registered: "
                             f"{', '.join(sorted(MODELS))}")
        return model, MODELS[model], False
    if not (isinstance(model, type) and issubclass(model, ShadingModel)):
        raise TypeError(f"check_model: expected a model name or a ShadingModel subclass, got {model!r}")
    for name, cls in MODELS.items():
        if cls is model:
            return name, cls, False
    name = f"_check_model.{model.__module__}.{model.__qualname__}"
    register_model(name, model)  # checks the declaration; removed again after the checks
    return name, model, True


def _property(value):
    """A plugin property from a check_model keyword: RGB triples become rgb textures."""
    if isinstance(value, (tuple, list)) and len(value) == 3:
        return {"type": "rgb", "value": [float(v) for v in value]}
    return value


def _rgb(value):
    """A grey colour of any magnitude (Mitsuba's rgb texture refuses channels above 1)."""
    return {"type": "uniform", "value": float(value)}


def _pairs(count: int, seed: int):
    """``count`` (wi, wo) pairs, uniform on the upper hemisphere with cos θ >=
    0.02, rounded to float32 (the values eval sees)."""
    rng = np.random.default_rng(seed)

    def directions():
        z = rng.uniform(0.02, 1.0, count)
        phi = rng.uniform(0, 2 * np.pi, count)
        r = np.sqrt(1 - z * z)
        v = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
        return v.astype(np.float32).astype(np.float64)

    return directions(), directions()


def _eval(bsdf, wi, wo):
    """eval(wi, wo) (BSDF × cos θo) as float64, shape (n, 3)."""
    value = bsdf.eval(mi.BSDFContext(), _interaction(wi), mi.Vector3f(wo.T.astype(np.float32)))
    return np.array(value, dtype=np.float64).T.reshape(len(wi), 3)


def check_reciprocity(bsdf: mi.BSDF, count: int = PAIR_COUNT, seed: int = 3) -> None:
    """f(wi, wo)/cos θo == f(wo, wi)/cos θi over random direction pairs of the
    upper hemisphere, within :data:`RECIPROCITY_RTOL` (eval is f·cos θo)."""
    wi, wo = _pairs(count, seed)
    forward = _eval(bsdf, wi, wo) / wo[:, 2:]
    backward = _eval(bsdf, wo, wi) / wi[:, 2:]
    if not (np.all(np.isfinite(forward)) and np.all(np.isfinite(backward))):
        raise AssertionError("eval is not finite for some directions of the upper hemisphere")
    scale = max(np.abs(forward).max(), np.abs(backward).max())
    error = np.abs(forward - backward)
    bound = RECIPROCITY_RTOL * (np.maximum(np.abs(forward), np.abs(backward)) + scale) + 1e-30
    if np.any(error > bound):
        k = np.unravel_index(np.argmax(error / bound), error.shape)[0]
        relative = error[k].max() / max(np.abs(forward[k]).max(), np.abs(backward[k]).max())
        raise AssertionError(
            f"f(wi, wo)/cos θo = {forward[k, 0]:.6g} but f(wo, wi)/cos θi = {backward[k, 0]:.6g} "
            f"at wi = {np.round(wi[k], 4).tolist()}, wo = {np.round(wo[k], 4).tolist()} "
            f"(relative difference {relative:.2g}, tolerance {RECIPROCITY_RTOL:.2g}) for a model "
            f"that claims reciprocity")


def _float32_within(value: float, lo: float = -np.inf, hi: float = np.inf) -> float:
    """The float32 nearest ``value`` that lies in [lo, hi]: a parameter is
    stored as a float32, and the plugin's gate compares that to the bounds
    (float32(1.6) > 1.6)."""
    v = np.float32(value)
    if float(v) > hi:  # compared as float64 (numpy would compare float32 with a float in float32)
        v = np.nextafter(v, np.float32(-np.inf))
    if float(v) < lo:
        v = np.nextafter(v, np.float32(np.inf))
    return float(v)


def _scale(theta: float) -> float:
    """The scale a parameter varies the model on: its magnitude (1 at 0)."""
    return abs(theta) or 1.0


def _derivative(quantity, theta: float, bounds):
    """d quantity/dθ by central differences (one-sided, second order, where a
    bound leaves no room on one side); the step as in :data:`GRADIENT_STEP`."""
    lo, hi = bounds
    h = GRADIENT_STEP * _scale(theta)

    def at(t):  # the parameter is a float32: difference the values it takes
        t = _float32_within(t, lo, hi)
        return t, quantity(t)

    if theta - h >= lo and theta + h <= hi:
        (a, qa), (b, qb) = at(theta - h), at(theta + h)
        return (qb - qa) / (b - a)
    if hi - theta >= theta - lo:  # forward: three points from θ up
        h = min(h, (hi - theta) / 2)
    else:
        h = -min(h, (theta - lo) / 2)
    (t0, q0), (_, q1), (t2, q2) = at(theta), at(theta + h), at(theta + 2 * h)
    step = (t2 - t0) / 2  # h, as the float32 values taken have it
    return (-3 * q0 + 4 * q1 - q2) / (2 * step) if step else 0.0


def check_gradients(bsdf: mi.BSDF, keys: Sequence[str], bounds: dict | None = None,
                    count: int = PAIR_COUNT, seed: int = 5) -> dict:
    """For each traversed parameter in ``keys`` (a float or a constant
    colour, moved along (1, 1, 1)), the AD derivative of Q = mean over fixed
    random direction pairs of the sum of eval's channels against central
    differences (:data:`GRADIENT_STEP`, :data:`GRADIENT_RTOL`,
    :data:`GRADIENT_ATOL`). ``bounds``: key -> (min, max) the steps stay
    within. Returns key -> (AD, FD)."""
    bounds = bounds or {}
    params = mi.traverse(bsdf)
    wi, wo = _pairs(count, seed)
    si = _interaction(wi)
    wo_jit = mi.Vector3f(wo.T.astype(np.float32))
    results = {}
    for key in keys:
        original = type(params[key])(params[key])
        theta = float(np.array(original, dtype=np.float64).ravel()[0])

        def quantity(t):
            params[key] = type(original)(original + (t - theta))
            params.update()
            return float(_eval(bsdf, wi, wo).sum(axis=1).mean())

        try:
            q = quantity(theta)
            fd = _derivative(quantity, theta, bounds.get(key, (-np.inf, np.inf)))
            value = type(original)(original)
            dr.enable_grad(value)
            params[key] = value
            params.update()
            out = bsdf.eval(mi.BSDFContext(), si, wo_jit)
            # AllowNoGrad: a parameter eval does not read (specular_reflectance of
            # a diffuse-only model) has derivative 0, which the differences confirm
            dr.backward(dr.sum(out[0] + out[1] + out[2]) / count,
                        flags=dr.ADFlag.Default | dr.ADFlag.AllowNoGrad)
            ad = float(np.sum(np.array(dr.grad(value), dtype=np.float64)))
        finally:
            params[key] = type(original)(original)  # the value, detached, again
            params.update()
        results[key] = (ad, fd)
        scale = _scale(theta)
        if not (np.isfinite(ad) and abs(ad - fd) <= GRADIENT_RTOL * max(abs(ad), abs(fd))
                + GRADIENT_ATOL * abs(q) / scale):
            raise AssertionError(f"d/d {key} of the mean of eval is {ad:.6g} by AD but {fd:.6g} by "
                                 f"central differences (at {key} = {theta:g}, mean {q:.6g})")
    return results


def check_model(model: str | type, /, **parameters) -> list[str]:
    """The whole harness on a shading model (a registered name or a
    ShadingModel subclass, registered for the checks under a private name if
    it is not). ``parameters``: plugin properties — the model's parameters
    (floats, RGB triples or texture dicts) and options — at which to check it.

    Checks, in order, each raising AssertionError whose message starts with
    ``check_model('name'): <check>:``

    - ``sampling``: χ² of ``sample`` against ``pdf`` at 0°, 45°, 80° incidence;
    - ``energy``: sampled and uniform white-furnace albedos agree and, where
      the model claims ``energy_conserving``, stay <= 1 — with white diffuse
      0.5 + specular 0.5, and each component alone at 1, where both exist;
    - ``reciprocity``: where the model claims ``reciprocal`` (nothing where it
      does not): :func:`check_reciprocity`;
    - ``stability``: finite eval, pdf and sample at grazing, near-grazing,
      normal, mirrored and below-horizon directions, at the given values,
      with black reflectances, and with each float or RGB parameter at its
      lower and upper bound (and 0 where allowed);
    - ``gradient``: AD against central differences (:func:`check_gradients`)
      for both reflectances and every declared parameter not in the model's
      ``nondifferentiable`` (those traversed as one value, not textures).

    Returns the names of the checks run, e.g. ``["sampling", "energy",
    "stability", "gradient"]``."""
    name, cls, registered_here = _model_of(model)
    label = f"check_model({model!r})" if isinstance(model, str) else f"check_model({cls.__name__})"
    try:
        return _check_model(name, cls, label, {k: _property(v) for k, v in parameters.items()})
    finally:
        if registered_here:
            from .models import MODELS

            MODELS.pop(name, None)


def _check_model(name, cls, label, properties):
    from .models.base import bounds_of

    def failing(check, run):
        try:
            return run()
        except AssertionError as error:
            raise AssertionError(f"{label}: {check}: {error}") from None
        except Exception as error:  # a model that raises, or rejects a value within its bounds
            raise AssertionError(f"{label}: {check}: {type(error).__name__}: {error}") from error

    def bsdf_dict(diffuse, specular, **extra):
        return dict({"type": "shading_model", "model": name, "diffuse_reflectance": _rgb(diffuse),
                     "specular_reflectance": _rgb(specular)}, **dict(properties, **extra))

    nondifferentiable = tuple(getattr(cls, "nondifferentiable", ()))
    undeclared = set(nondifferentiable) - set(cls.parameters)
    if undeclared:
        raise AssertionError(f"{label}: declaration: nondifferentiable names undeclared "
                             f"parameters {sorted(undeclared)}")
    both = len(cls.components()) == 2
    white = bsdf_dict(0.5, 0.5) if both else bsdf_dict(1.0, 1.0)
    bsdf = failing("load", lambda: mi.load_dict(white))
    claims = bsdf.m_model  # per instance: CoursePhong's claims follow its options
    run = []

    failing("sampling", lambda: check_sampling(white))
    run.append("sampling")

    def energy():
        for diffuse, specular in [(0.5, 0.5), (1.0, 0.0), (0.0, 1.0)] if both else [(1.0, 1.0)]:
            try:
                check_energy(mi.load_dict(bsdf_dict(diffuse, specular)), bool(claims.energy_conserving))
            except AssertionError as error:
                raise AssertionError(f"{error} (diffuse {diffuse:g}, specular {specular:g})") from None

    failing("energy", energy)
    run.append("energy")

    if claims.reciprocal:
        failing("reciprocity", lambda: check_reciprocity(bsdf))
        run.append("reciprocity")

    def stability():
        cases = [("the given values", {}),
                 ("black reflectances", {"diffuse_reflectance": _rgb(0.0), "specular_reflectance": _rgb(0.0)})]
        for key, default in cls.parameters.items():
            lo, hi = bounds_of(cls, key)
            for v in [v for v in (lo, hi) if np.isfinite(v)] + ([0.0] if lo < 0.0 < hi else []):
                v = _float32_within(v, lo, hi)  # the bound, as a float32 parameter holds it
                cases.append((f"{key} = {v:g}", {key: float(v) if isinstance(default, (int, float))
                                                  else _rgb(v)}))
        for what, extra in cases:
            try:
                check_stability(mi.load_dict(dict(white, **extra)))
            except AssertionError as error:
                raise AssertionError(f"{error}, at {what}") from None

    failing("stability", stability)
    run.append("stability")

    def gradients():
        params = mi.traverse(bsdf)
        keys, key_bounds = [], {}
        candidates = [("diffuse_reflectance", (0.0, np.inf)), ("specular_reflectance", (0.0, np.inf))] + \
            [(k, bounds_of(cls, k)) for k in cls.parameters if k not in nondifferentiable]
        for key, key_range in candidates:
            # a float parameter is traversed as `key`, a constant colour as
            # `key.value`; a texture with several values has no one value to step
            for traversed in (key, f"{key}.value"):
                if traversed in params.keys() and \
                        len(set(np.array(params[traversed]).ravel().tolist())) == 1:
                    keys.append(traversed)
                    key_bounds[traversed] = key_range
                    break
        return check_gradients(bsdf, keys, key_bounds)

    failing("gradient", gradients)
    run.append("gradient")
    return run


try:  # a pytest fixture for users' tests: `pytest_plugins = ["mitsuba_phong.testing"]`
    import pytest

    @pytest.fixture(scope="session")
    def lab():
        """The mitsuba module, with the variant set and the plugins registered."""
        import mitsuba_phong

        return mitsuba_phong.init()
except ImportError:  # pytest is only needed to test
    pass
