"""The highlight's powers (mitsuba_phong.models.lobes.POWERS): the fast one
within its derived bound of float64 over s in [0, 1e6] and the whole range of
cos α, its limits, its gradients, and what it saves in the kernel."""

import numpy as np
import pytest

#: Exponents from none to the gate's largest, the sharp lobes' included.
EXPONENTS = [0.0, 1e-6, 0.01, 0.5, 1.0, 2.0, 7.3, 16.0, 64.0, 256.0, 1024.0, 4096.0, 1e5, 1e6]


def versines():
    """1 − cos α over [0, 1]: evenly, and geometrically down to 1e-12 (a sharp
    lobe's peak), float32 as the kernel holds them, and the ends."""
    v = np.concatenate([np.linspace(0.0, 1.0, 200_001), np.geomspace(1e-12, 1.0, 200_001),
                        1.0 - np.geomspace(1e-7, 0.5, 20_001), [0.0, 1.0, 1.5]])
    return v.astype(np.float32)


@pytest.mark.parametrize("s", EXPONENTS)
def test01_fast_power_within_its_bound(mi, s):
    """|fast − x^s| <= FastPower.bound(x^s)·x^s against float64 wherever x^s
    is a normal float32 (below 2^-126 drjit flushes to 0: there the fast
    power is at most 2^-126 too)."""
    from mitsuba_phong.models.lobes import FastPower

    fast = FastPower()
    v = versines()
    value = np.array(fast(mi.Float(v), mi.Float(s)), dtype=np.float64)
    x = np.maximum(1.0 - v.astype(np.float64), 0.0)
    exact = np.where(s == 0.0, 1.0, np.where(x > 0, x ** s, 0.0))
    normal = exact >= 2.0 ** -126
    error = np.abs(value - exact)
    assert np.all(np.isfinite(value))
    assert np.all(error[normal] <= fast.bound(exact[normal]) * exact[normal]), \
        (s, float(np.max(error[normal] / (fast.bound(exact[normal]) * exact[normal]))))
    assert np.all(value[~normal] <= 2.0 ** -126)


def test02_fast_power_limits_and_gradients(mi):
    """x^0 = 1 everywhere (also at x <= 0), 0^s = 0 for s > 0, exactly 1 at
    the mirror direction; d/ds finite everywhere (no log(0) in the graph) and
    about ln(x)·x^s."""
    import drjit as dr

    from mitsuba_phong.models.lobes import FastPower

    fast = FastPower()
    assert np.array(fast(mi.Float([0.0, 0.3, 1.0, 2.0]), mi.Float(0.0))).tolist() == [1.0, 1.0, 1.0, 1.0]
    assert np.array(fast(mi.Float([1.0, 1.5]), mi.Float(3.0))).tolist() == [0.0, 0.0]
    assert np.array(fast(mi.Float([0.0]), mi.Float(1e6))).tolist() == [1.0]
    s = mi.Float(8.0)
    dr.enable_grad(s)
    v = mi.Float([0.0, 0.1, 0.5, 1.0])
    y = fast(v, s)
    dr.backward(dr.sum(y))
    grad = np.array(dr.grad(s), dtype=np.float64)
    x = 1.0 - np.array([0.0, 0.1, 0.5, 1.0])
    expected = np.sum(np.where(x > 0, np.log(np.where(x > 0, x, 1.0)) * x ** 8.0, 0.0))
    assert np.isfinite(grad).all() and abs(float(grad[0]) - expected) <= 1e-3 * abs(expected)


def test03_the_fast_highlight_is_a_smaller_kernel_of_the_same_image(mi):
    """course_phong's highlight="fast": the render kernel has fewer operations
    than "exact"'s (a kernel switch, like the lobe), and every pixel lies
    within the fast power's bound of the exact render (the highlight is at
    most the plastic specular colour times x^s, plus float32 rounding of the
    sum: 2^-22 of the pixel)."""
    import drjit as dr

    from mitsuba_phong.models.lobes import FastPower

    import helpers as h

    def render(highlight):
        bsdf = {"type": "course_phong", "shininess": 48.0, "highlight": highlight}
        scene = mi.load_dict(h.scene(mi, [{"type": "sphere", "bsdf": bsdf}], width=32, height=32))
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        try:
            dr.kernel_history()
            image = np.array(mi.render(scene), dtype=np.float64)
            operations = max(k.get("operation_count", 0) for k in dr.kernel_history())
        finally:
            dr.set_flag(dr.JitFlag.KernelHistory, False)
        return image, operations

    (exact, exact_ops), (fast, fast_ops) = render("exact"), render("fast")
    assert fast_ops < exact_ops
    bound = FastPower().bound(1e-30) * np.max(exact) + 2.0 ** -22 * exact
    assert np.all(np.abs(fast - exact) <= bound)
