"""The error of a render estimated from its own samples (mitsuba_phong.error)
and renders to a target error (rendering.render_to_error), held against the
true error: the distance to a converged reference."""

import math

import numpy as np
import pytest

import helpers as h

RES = 48


@pytest.fixture(scope="module")
def reference(mi):
    """The sphere scene converged: two independent 4096-spp halves, their
    mean and its own estimated error (about 2e-4 at 48²)."""
    from mitsuba_phong import error, rendering

    scene = mi.load_file(str(h.SCENES / "sphere.xml"), res=str(RES), sampler="independent")
    a, b = (np.array(rendering.render(scene, spp=4096, seed=s), dtype=np.float64) for s in (1001, 1002))
    return (a + b) / 2, error.estimated_error(a, b)


def true_error(image, reference):
    """The RMS error of ``image`` against the converged reference, less the
    reference's own (independent of the image's: their squares add)."""
    from mitsuba_phong import error

    converged, noise = reference
    return math.sqrt(max(error.rms_error(np.asarray(image), converged) ** 2 - noise ** 2, 0.0))


@pytest.mark.parametrize("sampler", ["independent", "multijitter"])
def test01_estimate_is_unbiased(mi, reference, sampler):
    """RMS((A − B)/2) of two independent 4-spp halves estimates the RMS error
    of (A + B)/2: over 24 seeds the mean squared estimate equals the mean
    squared true error within Z = 5 standard errors of their paired
    differences (a halved or doubled estimate, or halves that share seeds,
    fail it: the standard error is under a tenth of the mean)."""
    from mitsuba_phong import error, rendering

    scene = mi.load_file(str(h.SCENES / "sphere.xml"), res=str(RES), sampler=sampler)
    differences, squares = [], []
    for seed in range(24):
        a, b = (np.array(rendering.render(scene, spp=4, seed=2 * seed + k), dtype=np.float64) for k in (0, 1))
        estimate = error.estimated_error(a, b) ** 2
        differences.append(estimate - true_error((a + b) / 2, reference) ** 2)
        squares.append(estimate)
    se = np.std(differences, ddof=1) / np.sqrt(len(differences))
    assert se < 0.1 * np.mean(squares)
    assert abs(np.mean(differences)) < h.Z * se


def test02_render_to_error_meets_its_target(mi, reference):
    """rendering.render_to_error stops once its estimate is at most the
    target, with a count the sampler takes; the true error exceeds 1.2 times
    the target in at most 3 of 8 runs (if it did in 5% of all runs, as the
    issue allows at most, 4 or more of 8 would happen with probability
    4e-4). The image is rendering.render(target_error=…)'s."""
    from mitsuba_phong import rendering, samplers

    scene = mi.load_file(str(h.SCENES / "sphere.xml"), res=str(RES), sampler="multijitter")
    for target in (1e-2, 3e-3):
        over = 0
        for seed in range(8):
            estimate = rendering.render_to_error(scene, target, seed=seed)
            assert estimate.reached and estimate.error <= target and estimate.sampler == "multijitter"
            assert samplers.named("multijitter").rounded(estimate.spp // 2) == estimate.spp // 2
            over += true_error(estimate.image, reference) > 1.2 * target
        assert over <= 3, (target, over)
    np.testing.assert_array_equal(np.array(rendering.render(scene, target_error=3e-3, seed=5)),
                                  np.array(rendering.render_to_error(scene, 3e-3, seed=5).image))


def test03_what_it_says(mi, monkeypatch):
    """The line a render to an error prints: the estimate, the target, the
    sampler, the samples, the rounds and the time; at MAX_SPP it stops and
    says the target was not reached."""
    from mitsuba_phong import rendering

    scene = mi.load_file(str(h.SCENES / "sphere.xml"), res="16", sampler="independent")
    estimate = rendering.render_to_error(scene, 0.05)
    assert str(estimate).startswith(f"estimated RMS error {estimate.error:.3g} (target 0.05) with the "
                                    f"independent sampler, {estimate.spp} samples per pixel in 1 round, ")
    monkeypatch.setattr(rendering, "MAX_SPP", 8)
    estimate = rendering.render_to_error(scene, 1e-6)
    assert not estimate.reached and estimate.spp == 8
    assert str(estimate).endswith("(the target 1e-06 not reached at 8 spp)")


@pytest.mark.parametrize("target", [0, -1e-2, math.nan, math.inf, True, "0.01"])
def test04_bad_targets_refused(mi, target):
    from mitsuba_phong import rendering

    scene = mi.load_file(str(h.SCENES / "sphere.xml"), res="8")
    with pytest.raises(ValueError, match="target_error must be a positive finite number .an RMS error"):
        rendering.render(scene, target_error=target)


def test05_target_error_chooses_the_samples(mi):
    from mitsuba_phong import rendering

    scene = mi.load_file(str(h.SCENES / "sphere.xml"), res="8")
    for extra in ({"spp": 4}, {"pixel_centers": True}):
        with pytest.raises(ValueError, match="target_error chooses the samples itself"):
            rendering.render(scene, target_error=0.01, **extra)


def test06_adaptive_estimate_is_honest(mi, reference):
    """adaptive.render_to_error: the image's halves are drawn after their
    counts are chosen, so the mean squared estimate equals the mean squared
    true error over 16 seeds within Z = 5 standard errors of their paired
    differences (estimating from the samples that chose the counts, as a
    first version did, reads low: true > E in 44% of 200 runs); the true
    error exceeds 1.2 times the target in at most 3 of the 16 (binomial, as
    test02: P = 0.007 at a 5% rate)."""
    from mitsuba_phong import adaptive

    scene = mi.load_file(str(h.SCENES / "sphere.xml"), res=str(RES), sampler="multijitter")
    differences, squares, over = [], [], 0
    for seed in range(16):
        estimate = adaptive.render_to_error(scene, 3e-3, seed=seed)
        assert estimate.error <= 3e-3 and estimate.sampler == "adaptive multijitter"
        true = true_error(estimate.image, reference)
        differences.append(estimate.error ** 2 - true ** 2)
        squares.append(estimate.error ** 2)
        over += true > 1.2 * 3e-3
    se = np.std(differences, ddof=1) / np.sqrt(len(differences))
    assert abs(np.mean(differences)) < h.Z * se, (np.mean(differences), se)
    assert over <= 3


def test07_adaptive_samples_go_where_the_error_is(mi):
    """The counts go where the pilot saw noise (one noisy row: more samples
    there and its neighbours', 1 elsewhere), as powers of two. Films it
    cannot serve are refused by name."""
    from mitsuba_phong import adaptive

    known = np.full((RES, RES), 2)
    squared = np.zeros((RES, RES))
    squared[RES // 2, :] = 1e-4  # one noisy row
    counts = adaptive._counts(squared, known, 1e-3, np.zeros((RES, RES), np.int64))
    assert counts[RES // 2].min() > 1 and counts[: RES // 2 - 2].max() == 1 and counts[RES // 2 + 2:].max() == 1
    assert (counts & (counts - 1) == 0).all()  # powers of two: jittered grids
    with pytest.raises(ValueError, match="adaptive sampling needs a box filter"):
        adaptive.render_to_error(mi.load_dict({"type": "scene", "sensor": {
            "type": "perspective", "film": {"type": "hdrfilm", "width": 4, "height": 4}}}), 0.01)


@pytest.mark.parametrize("target", [1e-156, 1e-300, 5e-324, 1e-13])
def test08_targets_below_the_lower_bound_are_refused_where_they_enter(mi, target):
    """A target below MIN_TARGET (1e-12) is refused in one line, by both
    renders to an error (they overflowed, or warned then failed in numpy);
    numpy numbers are numbers."""
    from mitsuba_phong import adaptive, error, rendering

    scene = mi.load_file(str(h.SCENES / "sphere.xml"), res="8")
    for render_to_error in (rendering.render_to_error, adaptive.render_to_error):
        for value in (target, np.float64(target)):
            with pytest.raises(ValueError, match=None) as refused:
                render_to_error(scene, value)
            assert str(refused.value) == (f"target_error must be a positive finite number (an RMS error in the "
                                          f"image's units, e.g. 0.01) of at least 1e-12, got {value!r}")
    assert error.check_target(np.float32(0.01)) == pytest.approx(0.01) and error.MIN_TARGET == 1e-12
