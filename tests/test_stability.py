"""Hard cases: values and gradients stay finite, and take the documented limits."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

import helpers as h

COMBOS = [(mode, lobe, norm) for mode in ["plastic", "metal"] for lobe in ["phong", "blinn_phong"]
          for norm in ["course", "energy"]]
SPECIAL_S = [0.0, 1e-6, 1.0, 1e4, 1e6]


def finite(*values):
    return all(np.all(np.isfinite(np.array(v))) for v in values)


def model_outputs(mi, wi, wo, tex, spec, s, u1, u2, mode, lobe, norm, mode_ad):
    """eval, pdf and a sampled direction of the maths, with AD on the
    reflectances, the shininess and both directions (per lane)."""
    import drjit as dr
    from mitsuba_phong import model

    wi, wo = mi.Vector3f(wi.T), mi.Vector3f(wo.T)
    tex, spec, s = mi.Color3f(tex.T), mi.Color3f(spec.T), mi.Float(s)
    inputs = [wi, wo, tex, spec, s]
    dr.enable_grad(*inputs)
    options = dict(specular_mode=mode, lobe=lobe, normalization=norm)
    value = model.course_phong_eval(wi, wo, tex, spec, s, **options)
    pdf = model.course_phong_pdf(wi, wo, tex, spec, s, **options)
    sampled, _ = model.course_phong_sample(wi, mi.Float(u1), mi.Point2f(u2.T), tex, spec, s, **options)
    outputs = [value, pdf, sampled]
    if mode_ad == "reverse":
        dr.backward(dr.sum(value) + pdf + dr.sum(sampled))
        grads = [dr.grad(x) for x in inputs]
    else:
        grads = []
        for x in inputs:
            dr.forward(x, dr.ADFlag.ClearEdges if x is inputs[-1] else dr.ADFlag.ClearInterior)
            grads += [dr.grad(o) for o in outputs]
    return outputs, grads


unit = st.floats(-1, 1, allow_nan=False, width=32)
directions_strategy = arrays(np.float64, (1000, 3), elements=st.one_of(
    st.sampled_from([0.0, 1.0, -1.0, 1e-7, -1e-7]), unit))


@settings(max_examples=10, derandomize=True, deadline=None)
@given(wi=directions_strategy, wo=directions_strategy,
       s=arrays(np.float64, 1000, elements=st.one_of(st.sampled_from(SPECIAL_S),
                                                     st.floats(0, 1e6, allow_nan=False))),
       colours=arrays(np.float64, (1000, 6), elements=st.floats(0, 1)),
       u=arrays(np.float64, (1000, 3), elements=st.floats(0, 1, exclude_max=True)))
def test01_randomized_sweep_is_finite(mi, wi, wo, s, colours, u):
    """10 examples × 1000 lanes × 8 models, forward and reverse: no NaN or Inf
    in eval, pdf, sampled directions, or any of their gradients. A third of
    the wo lanes are set to the exact mirror of wi, a few more to V·R just
    outside [−1, 1] from rounding, and zero vectors stay as they come."""
    def unitize(v):
        n = np.linalg.norm(v, axis=1, keepdims=True)
        return np.where(n > 0, v / np.where(n > 0, n, 1), 0)
    wi = unitize(wi).astype(np.float32)
    wo = unitize(wo).astype(np.float32)
    wo[::3] = wi[::3] * np.array([-1, -1, 1], np.float32)  # exact mirror: V = R
    wo[1::7] *= np.float32(1 + 2 ** -22)  # |wo| a few ulps above 1
    for mode, lobe, norm in COMBOS:
        for mode_ad in ["reverse", "forward"]:
            outputs, grads = model_outputs(mi, wi, wo, colours[:, :3], colours[:, 3:], s,
                                           u[:, 0], u[:, 1:], mode, lobe, norm, mode_ad)
            assert finite(*outputs), (mode, lobe, norm, "values")
            assert finite(*grads), (mode, lobe, norm, mode_ad, "gradients")
