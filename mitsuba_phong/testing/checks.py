"""The lab's single checks of a BSDF, for tests of the plugins and of users' models:
Monte Carlo estimates (white-furnace albedo, radiance samples), χ² sampling,
energy, stability, the terminator, a closed form, reciprocity."""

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
    A sample counts where its ``pdf`` is positive: one where eval happens to
    be 0 (weight 0: wrap lighting beyond its reach, a toon highlight's step)
    is still a draw of the density (mitsuba.chi2's own adapter drops samples
    of weight 0). Quiet: nothing is printed and no chi2_data.py is written
    (the working folder is left alone). Raises AssertionError naming the
    incidence that fails, with mitsuba.chi2's messages."""
    import mitsuba.chi2 as chi2

    bsdf = mi.load_dict(bsdf_dict)
    for theta in incidence_degrees:
        t = np.radians(theta)
        wi = [float(np.sin(t)), 0.0, float(np.cos(t))]
        _, pdf = chi2.BSDFAdapter(bsdf_dict["type"], bsdf_dict, wi=wi)

        def sample(u, *_, wi=wi):  # as chi2.BSDFAdapter's, with its pdf's interaction
            si = dr.zeros(mi.SurfaceInteraction3f, dr.width(u))
            si.wi, si.uv = wi, [0.5, 0.5]
            bs, _ = bsdf.sample(mi.BSDFContext(), si, u[0], mi.Vector2f(u[1], u[2]))
            return bs.wo, dr.select(bs.pdf > 0.0, 1.0, 0.0)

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
                 ctx: mi.BSDFContext | None = None, past_terminator: bool = False) -> np.ndarray:
    """White furnace. The albedo from the BSDF's own sampler must equal an
    independent estimate (2π·eval over uniform directions of the upper
    hemisphere; 4π·eval over the sphere, ``past_terminator``) within Z standard
    errors — a sampler that misses part of eval or mis-weights shows here —
    and, where the model claims conservation, stay <= 1 + Z standard errors.
    ``ctx`` selects components. Returns the albedo per incidence (RGB)."""
    ctx = ctx or mi.BSDFContext()
    theta = np.radians(incidence_degrees)
    sampled, sampled_error = directional_albedo(bsdf, theta, sample_count, ctx=ctx)
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(11, len(theta) * sample_count)
    # a model that shades past the terminator reflects light from below the
    # horizon too: the whole sphere (else the upper hemisphere, where all of
    # a one-sided BSDF's values are)
    if past_terminator:
        wo, solid_angle = mi.warp.square_to_uniform_sphere(sampler.next_2d()), 4 * np.pi
    else:
        wo, solid_angle = mi.warp.square_to_uniform_hemisphere(sampler.next_2d()), 2 * np.pi
    si = _interaction(_incidences(theta, sample_count))
    value = np.array(bsdf.eval(ctx, si, wo), dtype=np.float64).T.reshape(len(theta), -1, 3)
    uniform = solid_angle * value.mean(axis=1)
    uniform_error = solid_angle * value.std(axis=1, ddof=1) / np.sqrt(sample_count)
    if not (np.all(np.isfinite(sampled)) and np.all(np.isfinite(uniform))):
        raise AssertionError(f"albedo is not finite: {sampled[:, 0]} (sampled), {uniform[:, 0]} (uniform)")
    gap = np.abs(sampled - uniform) - Z * np.hypot(sampled_error, uniform_error)
    if np.any(gap > 1e-6):
        raise AssertionError(f"sampled albedo {sampled[:, 0]} disagrees with the uniform estimate "
                             f"{uniform[:, 0]} at incidences {list(incidence_degrees)}")
    if claims_conservation and np.any(sampled > 1 + Z * sampled_error + 2.0 ** -20):
        raise AssertionError(f"albedo {sampled.max():.4f} > 1 for a model that claims to conserve energy")
    return sampled


def hard_pairs(rng, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` (wi, wo) pairs of unit directions, random mixed with the hard
    ones, in a cycle of ten: the normal (0, 5), exactly grazing (1), below the
    horizon (2, 7), wo = wi (3, 8), wo the mirror of wi (4), just above the
    horizon (6: z = 1e-5), near grazing and mirrored (9: z log-uniform in
    [1e-7, 1e-2], where a lobe at the mirror direction peaks)."""
    def directions():
        v = rng.normal(size=(count, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        v[::5] = [0, 0, 1]
        v[1::10] = [1, 0, 0]  # exactly grazing
        v[6::10] = [0.99999999995, 0, 1e-5]  # just above the horizon
        v[2::5, 2] = -np.abs(v[2::5, 2])
        z = np.exp(rng.uniform(np.log(1e-7), np.log(1e-2), len(v[9::10])))
        azimuth = rng.uniform(0, 2 * np.pi, len(z))
        r = np.sqrt(1 - z * z)
        v[9::10] = np.stack([r * np.cos(azimuth), r * np.sin(azimuth), z], axis=1)
        return v

    wi, wo = directions(), directions()
    wo[3::5] = wi[3::5]
    wo[4::5] = wi[4::5] * [-1, -1, 1]
    return wi, wo


def check_stability(bsdf: mi.BSDF, sample_count: int = 1 << 14, seed: int = 0, largest: float | None = None) -> None:
    """eval, pdf and sample give finite values for random directions mixed
    with the hard ones: the normal, grazing (z = 0 and z = 1e-5), below the
    horizon, and wo = wi and its mirror; eval, pdf and the sample weight are
    never negative (light adds: a renderer's clamps and sums assume it), and
    eval is at most ``largest`` (default: the gate's float32 budget,
    ``validate.MAX_EVAL``, for reflectances up to 1)."""
    from ..validate import MAX_EVAL

    largest = MAX_EVAL if largest is None else largest
    wi, wo = hard_pairs(np.random.default_rng(seed), sample_count)
    si = _interaction(wi)
    ctx = mi.BSDFContext()
    wo_jit = mi.Vector3f(wo.T.astype(np.float32))
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, sample_count)
    bs, weight = bsdf.sample(ctx, si, sampler.next_1d(), sampler.next_2d())
    values = {"eval": np.array(bsdf.eval(ctx, si, wo_jit)), "pdf": np.array(bsdf.pdf(ctx, si, wo_jit)),
              "sample weight": np.array(weight), "sampled direction": np.array(bs.wo)}
    for name, value in values.items():
        if not np.all(np.isfinite(value)):
            raise AssertionError(f"{name} is not finite for some directions (grazing, normal, "
                                 f"below the horizon or mirrored)")
        if name != "sampled direction" and np.any(value < 0):
            raise AssertionError(f"{name} is negative ({value.min():.3g}) for some directions: light only adds")
    if np.any(values["eval"] > largest):
        raise AssertionError(f"eval reaches {values['eval'].max():.3g}, above {largest:g}, the largest a BSDF "
                             f"may be per unit reflectance (products with a light overflow float32 beyond it)")


def check_terminator(bsdf: mi.BSDF, claims_past: bool, sample_count: int = 1 << 14, seed: int = 1) -> None:
    """Light from below the horizon (N·L < 0), the eye above: eval must be 0
    for every such pair, unless the model claims to shade past the
    terminator — then it must not be 0 for all of them (a claim that changes
    nothing is a wrong one) and must be finite."""
    rng = np.random.default_rng(seed)

    value = _eval(bsdf, _hemisphere(rng, 1.0, sample_count), _hemisphere(rng, -1.0, sample_count))
    if not np.all(np.isfinite(value)):
        raise AssertionError("eval is not finite for some lights below the horizon")
    _hold_claim(value, claims_past, "shade past the terminator", "lights below the horizon")


def check_turned_away(bsdf: mi.BSDF, claims_turned_away: bool, sample_count: int = 1 << 14, seed: int = 2) -> None:
    """The eye below the horizon (N·V < 0: an interpolated normal turned away
    at a silhouette), the light above, in the lecture's view (the course
    integrator's context, ``plugins._plugin.lecture_view``): eval must be
    finite and non-negative everywhere; not 0 for all of them where the model
    claims ``shades_turned_away``, 0 for all of them where it does not."""
    from ..plugins._plugin import lecture_view

    rng = np.random.default_rng(seed)

    # every 7th eye grazing, as at the silhouette itself
    value = _eval(bsdf, _hemisphere(rng, -1.0, sample_count, grazing_every=7), _hemisphere(rng, 1.0, sample_count),
                  lecture_view(mi.BSDFContext()))
    if not np.all(np.isfinite(value)) or np.any(value < 0):
        raise AssertionError("eval is not finite and non-negative for some eyes below the horizon "
                             "(the lecture's view of a silhouette)")
    _hold_claim(value, claims_turned_away, "shade where the normal turns away from the eye", "eyes below the horizon")


def _hold_claim(value: np.ndarray, claimed: bool, behaviour: str, cases: str) -> None:
    """eval ``value`` (n, 3) at the ``cases`` where a model shades only if it
    claims the ``behaviour``: not 0 for all of them where claimed (a claim
    that changes nothing is a wrong one), 0 for all of them where not."""
    nonzero = np.any(value != 0.0, axis=1)
    if claimed and not nonzero.any():
        raise AssertionError(f"the model claims to {behaviour}, but eval is 0 for every one of {len(value)} {cases}")
    if not claimed and nonzero.any():
        raise AssertionError(f"eval is not 0 for {int(nonzero.sum())} {cases}, for a model that does not "
                             f"{behaviour}")


def _hemisphere(rng, sign: float, count: int, grazing_every: int = 0) -> np.ndarray:
    """``count`` random unit directions on the hemisphere of z's ``sign``
    (|z| >= 1e-3; every ``grazing_every``-th at |z| = 1e-9)."""
    v = rng.normal(size=(count, 3))
    v[:, 2] = sign * np.maximum(np.abs(v[:, 2]), 1e-3)
    if grazing_every:
        v[::grazing_every, 2] = sign * 1e-9
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def check_closed_form(bsdf_dict: dict, expected: Callable[..., np.ndarray], res: int = 32,
                      tolerance: float = 5e-5) -> None:
    """Render a unit sphere with ``bsdf_dict`` through the ``course``
    integrator (one point light at (2, 3, 4) of colour 1, no ambient) at the
    pixel centres and compare with ``expected(N, V, L)`` (numpy arrays of unit
    vectors, shape (n, 3); returns the expected colours, (n, 3)) at every hit
    pixel whose normal faces the eye, within ``tolerance``."""
    from ..rendering import render_pixel_centers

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


#: Relative tolerance of reciprocity, f(wi, wo)/cos θo = f(wo, wi)/cos θi: both
#: sides are the same formula of the same float32 inputs, evaluated in another
#: order, so they differ by rounding only: 2^10 ulps of float32 (2^-24) leaves
#: room for a few dozen operations whose error an exponent amplifies (a
#: highlight x^s multiplies the relative error of x by s·|log x|, up to ~30
#: where x^s is still above e^-30 of the peak; below that the absolute term,
#: RECIPROCITY_RTOL × the largest value, takes over). A false claim is off by
#: O(1) (e.g. 1/cos θo against 1/cos θi).
RECIPROCITY_RTOL = 2.0 ** -14
#: Direction pairs of the reciprocity and gradient checks (upper hemisphere,
#: cos θ >= 0.02: the horizon's cut is the stability check's business).
PAIR_COUNT = 4096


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


def _eval(bsdf, wi, wo, ctx=None):
    """eval(wi, wo) (BSDF × cos θo) as float64, shape (n, 3)."""
    value = bsdf.eval(ctx or mi.BSDFContext(), _interaction(wi), mi.Vector3f(wo.T.astype(np.float32)))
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
