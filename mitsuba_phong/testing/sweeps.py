"""The harness's checks over a model's declared space, one random setting
per lane (:meth:`ShadingModelBSDF.lanes`, :func:`.space.random_values`):
stability, reciprocity, the terminator and the eye turned away. A failure
names the lane's parameters and directions."""

from __future__ import annotations

import mitsuba as mi
import numpy as np

from . import space
from .checks import RECIPROCITY_RTOL, _hemisphere, _hold_claim, _interaction, _pairs, hard_pairs

#: Reflectances (diffuse, specular) the lanes cycle through: both, each term
#: alone (one below 0 can hide under the other in the sum), and black.
REFLECTANCES = ((0.5, 0.5), (1.0, 0.0), (0.0, 1.0), (0.0, 0.0))


def lanes(cls, rng, count: int, fixed: dict) -> tuple[dict, dict]:
    """(per-lane drjit values for :meth:`lanes`, the same as numpy arrays):
    random settings (``fixed``: name -> value, held), each lane with one of
    REFLECTANCES at random."""
    drawn = space.random_values(cls, rng, count)
    for key, value in fixed.items():
        drawn[key] = np.broadcast_to(np.asarray(value, dtype=np.float64), drawn[key].shape).copy()
    # drawn, not cycled: a cycle would meet the hard directions' cycle of ten
    # in a few phases only (lanes 9 mod 10 with the specular term never on)
    cycle = np.array(REFLECTANCES)[rng.integers(0, len(REFLECTANCES), count)]
    drawn["diffuse_reflectance"], drawn["specular_reflectance"] = cycle[:, 0], cycle[:, 1]

    result = {}
    for key, values in drawn.items():
        values = np.asarray(values, dtype=np.float32)
        colour = key.endswith("reflectance") or values.ndim == 2
        if colour:
            values = np.broadcast_to(values[:, None], (count, 3)) if values.ndim == 1 else values
            result[key] = mi.Color3f(mi.Float(values[:, 0]), mi.Float(values[:, 1]), mi.Float(values[:, 2]))
        else:
            result[key] = mi.Float(values)
    return result, drawn


def where(drawn: dict, k: int, **directions) -> str:
    """The setting and directions of lane ``k``, in words."""
    shown = [f"{key} = {space._shown(float(v[k]) if np.ndim(v[k]) == 0 else tuple(map(float, v[k])))}"
             for key, v in drawn.items()]
    shown += [f"{name} = ({', '.join(f'{x:.6g}' for x in d[k])})" for name, d in directions.items()]
    return ", ".join(shown)


def stability(bsdf, cls, count: int, seed: int, fixed: dict) -> None:
    """Finite, non-negative eval, pdf and sample weight, and eval <= the
    gate's budget (``validate.MAX_EVAL``), at ``count`` lanes of random
    settings and :func:`hard_pairs` directions."""
    from ..validate import MAX_EVAL

    rng = np.random.default_rng(seed)
    values, drawn = lanes(cls, rng, count, fixed)
    wi, wo = hard_pairs(rng, count)
    si = _interaction(wi)
    wo_jit = mi.Vector3f(wo.T.astype(np.float32))
    u = rng.random((3, count), dtype=np.float32)
    ctx = mi.BSDFContext()
    with bsdf.lanes(values):
        bs, weight = bsdf.sample(ctx, si, mi.Float(u[0]), mi.Point2f(mi.Float(u[1]), mi.Float(u[2])))
        found = {"eval": bsdf.eval(ctx, si, wo_jit), "pdf": bsdf.pdf(ctx, si, wo_jit), "sample weight": weight,
                 "sampled direction": bs.wo}
        found = {k: np.array(v, dtype=np.float64).reshape(-1, count).T for k, v in found.items()}
    sampled = found["sampled direction"]
    for name, value in found.items():
        bad = ~np.all(np.isfinite(value), axis=1)
        what = "is not finite"
        if not bad.any() and name != "sampled direction":
            bad, what = np.any(value < 0, axis=1), "is negative"
        if not bad.any() and name == "eval":
            bad, what = np.any(value > MAX_EVAL, axis=1), f"exceeds {MAX_EVAL:g}, the largest a BSDF may be"
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            shown = f"{value[k].max():.3g}" if np.isfinite(value[k]).all() else "not finite"
            extra = {"wo": wo} if name in ("eval", "pdf") else {"sampled wo": sampled}
            raise AssertionError(f"{name} {what} ({shown}) at {int(bad.sum())} of {count} random settings "
                                 f"and directions, e.g. at {where(drawn, k, wi=wi, **extra)}"
                                 + (" (per unit reflectance: products with a light overflow float32 beyond it)"
                                    if "exceeds" in what else ""))


def reciprocity(bsdf, cls, settings: int, pairs: int, seed: int, fixed: dict) -> None:
    """f(wi, wo)/cos θo == f(wo, wi)/cos θi (RECIPROCITY_RTOL, the absolute
    term scaled by the largest value at the same setting) for ``settings``
    random settings × ``pairs`` upper-hemisphere pairs."""
    rng = np.random.default_rng(seed)
    values, drawn = lanes(cls, rng, settings, fixed)
    drawn = {k: np.repeat(v, pairs, axis=0) for k, v in drawn.items()}
    values = lanes_repeat(values, pairs)
    wi, wo = _pairs(settings * pairs, seed)
    ctx = mi.BSDFContext()
    with bsdf.lanes(values):
        forward = np.array(bsdf.eval(ctx, _interaction(wi), mi.Vector3f(wo.T.astype(np.float32))), np.float64).T
        backward = np.array(bsdf.eval(ctx, _interaction(wo), mi.Vector3f(wi.T.astype(np.float32))), np.float64).T
    forward, backward = forward / wo[:, 2:], backward / wi[:, 2:]
    if not (np.all(np.isfinite(forward)) and np.all(np.isfinite(backward))):
        raise AssertionError("eval is not finite for some directions of the upper hemisphere")
    largest = np.maximum(np.abs(forward), np.abs(backward)).max(axis=1)
    scale = np.repeat(largest.reshape(settings, pairs).max(axis=1), pairs)[:, None]
    error = np.abs(forward - backward)
    bound = RECIPROCITY_RTOL * (np.maximum(np.abs(forward), np.abs(backward)) + scale) + 1e-30
    if np.any(error > bound):
        k = int(np.argmax((error / bound).max(axis=1)))
        raise AssertionError(f"f(wi, wo)/cos θo = {forward[k, 0]:.6g} but f(wo, wi)/cos θi = {backward[k, 0]:.6g} "
                             f"(tolerance {RECIPROCITY_RTOL:.2g} relative) at {where(drawn, k, wi=wi, wo=wo)}, "
                             f"for a model that claims reciprocity")


def lanes_repeat(values: dict, times: int) -> dict:
    """Per-lane drjit values, each lane repeated ``times`` times in place."""
    import drjit as dr

    width = dr.width(next(iter(values.values())))
    index = mi.UInt32(np.repeat(np.arange(width), times))
    return {k: dr.gather(type(v), v, index) for k, v in values.items()}


def claims(bsdf, cls, count: int, seed: int, fixed: dict, past: bool, turned_away: bool) -> None:
    """The terminator (light below the horizon: eval 0 unless the model
    shades past it) and the eye turned away (the lecture's view: finite,
    non-negative, 0 unless the model ``shades_turned_away``) at ``count``
    random settings."""
    from ..plugins._plugin import lecture_view

    rng = np.random.default_rng(seed)
    values, drawn = lanes(cls, rng, count, fixed)
    with bsdf.lanes(values):
        eye, light = _hemisphere(rng, 1.0, count), _hemisphere(rng, -1.0, count)
        below = np.array(bsdf.eval(mi.BSDFContext(), _interaction(eye), mi.Vector3f(light.T.astype(np.float32))),
                         np.float64).T
        away, lit = _hemisphere(rng, -1.0, count, grazing_every=7), _hemisphere(rng, 1.0, count)
        turned = np.array(bsdf.eval(lecture_view(mi.BSDFContext()), _interaction(away),
                                    mi.Vector3f(lit.T.astype(np.float32))), np.float64).T
    if not np.all(np.isfinite(below)):
        k = int(np.flatnonzero(~np.all(np.isfinite(below), axis=1))[0])
        raise AssertionError(f"eval is not finite for a light below the horizon at {where(drawn, k, wi=eye, wo=light)}")
    try:
        _hold_claim(below, past, "shade past the terminator", "lights below the horizon")
    except AssertionError as error:
        k = int(np.flatnonzero(np.any(below != 0, axis=1))[0]) if not past else 0
        raise AssertionError(f"terminator: {error}"
                             + ("" if past else f", e.g. at {where(drawn, k, wi=eye, wo=light)}")) from None
    bad = ~np.all(np.isfinite(turned), axis=1) | np.any(turned < 0, axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise AssertionError(f"turned away: eval is not finite and non-negative for an eye below the horizon "
                             f"(the lecture's view of a silhouette) at {where(drawn, k, wi=away, wo=lit)}")
    try:
        _hold_claim(turned, turned_away, "shade where the normal turns away from the eye", "eyes below the horizon")
    except AssertionError as error:
        raise AssertionError(f"turned away: {error}") from None


def world(bsdf, cls, count: int, seed: int, fixed: dict) -> None:
    """The world-space evaluation (what the ``course`` integrator runs where a
    model offers one: ``value_world`` from N, V and L) against eval in the
    local frame, at ``count`` lanes of random settings, directions and
    normals. The two round differently (each direction a few float32 ulps,
    2^-24 relative, apart): each lane may differ by twice the sum of what a
    change of each coordinate of its directions by 2^-20 (16 ulps) changes
    eval by, plus 2^-20 of the value."""
    from ..plugins._shading import world_evaluation

    evaluate = world_evaluation(bsdf)
    rng = np.random.default_rng(seed)
    values, drawn = lanes(cls, rng, count, fixed)
    wi, wo = _pairs(count, seed)
    normal = rng.normal(size=(count, 3))
    frame = mi.Frame3f(mi.Vector3f((normal / np.linalg.norm(normal, axis=1, keepdims=True)).T.astype(np.float32)))
    s, t, n = (np.array(axis, dtype=np.float64).T for axis in (frame.s, frame.t, frame.n))

    def to_world(v):
        return mi.Vector3f((v[:, :1] * s + v[:, 1:2] * t + v[:, 2:] * n).T.astype(np.float32))

    def local_eval(a, b):
        return np.array(bsdf.eval(ctx, _interaction(a), mi.Vector3f(b.T.astype(np.float32))), np.float64)

    ctx = mi.BSDFContext()
    with bsdf.lanes(values):
        si = _interaction(wi)
        si.sh_frame = frame
        found = np.array(evaluate(ctx, si, to_world(wi), to_world(wo), mi.Bool(True)), np.float64)
        expected = local_eval(wi, wo)
        steps = [(wi, wo)] * 6
        moved = [local_eval(*(_unit(v + 2.0 ** -20 * np.eye(3)[k % 3] * (k // 3 == j)) for j, v in enumerate(pair)))
                 for k, pair in enumerate(steps)]
    found, expected = found.reshape(-1, count).T, expected.reshape(-1, count).T
    slack = 2 * np.sum([np.abs(m.reshape(-1, count).T - expected) for m in moved], axis=0) + 2.0 ** -20 * expected
    bad = np.any(~np.isfinite(found) | (np.abs(found - expected) > slack), axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise AssertionError(f"value_world is {found[k].max():.6g} where eval in the local frame is "
                             f"{expected[k].max():.6g}, at {int(bad.sum())} of {count} random settings and "
                             f"directions, e.g. at {where(drawn, k, wi=wi, wo=wo)} (local frame)")


def _unit(v):
    """Rows of ``v`` scaled to length 1."""
    return v / np.linalg.norm(v, axis=1, keepdims=True)
