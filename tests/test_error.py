"""The error of a render estimated from its own samples (mitsuba_phong.error,
mitsuba_phong.target.assess) and renders to a target error
(mitsuba_phong.target.render_to_error), held against the true error: the
distance to a converged reference."""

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
    """rendering.render_to_error (mitsuba_phong.target's loop) stops once its 95% bound is at most the
    target, with a count per batch the sampler takes and at least MIN_SPP;
    the true error exceeds 1.2 times the target in at most 3 of 8 runs (if
    it did in 5% of all runs, as the issue allows at most, 4 or more of 8
    would happen with probability 4e-4). The image is
    rendering.render(target_error=…)'s."""
    from mitsuba_phong import rendering, samplers, target

    scene = mi.load_file(str(h.SCENES / "sphere.xml"), res=str(RES), sampler="multijitter")
    for goal in (1e-2, 3e-3):
        over = 0
        for seed in range(8):
            estimate = rendering.render_to_error(scene, goal, seed=seed)
            assert estimate.reached and estimate.error <= estimate.bound <= goal
            assert estimate.sampler == "multijitter" and estimate.spp >= target.MIN_SPP
            per_batch = estimate.spp // target.BATCHES
            assert samplers.named("multijitter").rounded(per_batch) == per_batch
            over += true_error(estimate.image, reference) > 1.2 * goal
        assert over <= 3, (goal, over)
    np.testing.assert_array_equal(np.array(rendering.render(scene, target_error=3e-3, seed=5)),
                                  np.array(rendering.render_to_error(scene, 3e-3, seed=5).image))


def test03_what_it_says(mi):
    """The line a render to an error prints: the estimate, its bound, the
    target, the sampler, the samples, the rounds and the time; at max_spp
    it stops and says in one line that it cannot vouch, with the samples it
    took (65520 of a 65536 limit, not "65536" after 65,880: issue 27 §4)."""
    from mitsuba_phong import rendering

    scene = mi.load_file(str(h.SCENES / "sphere.xml"), res="16", sampler="independent")
    estimate = rendering.render_to_error(scene, 0.05)
    assert str(estimate).startswith(f"estimated RMS error {estimate.error:.3g} (target 0.05) with the "
                                    f"independent sampler, 32 samples per pixel in 1 round, ")
    assert str(estimate).endswith(f" s, 95% bound {estimate.bound:.3g}")
    estimate = rendering.render_to_error(scene, 1e-6, max_spp=64)
    assert not estimate.reached and not estimate.vouched and estimate.spp == 64
    assert str(estimate).endswith("; cannot vouch for RMS error 1e-06: its 95% bound "
                                  f"{estimate.bound:.3g} is above it after 64 samples per pixel, the limit")
    assert "\n" not in str(estimate)
    stratified = mi.load_file(str(h.SCENES / "sphere.xml"), res="16", sampler="multijitter")
    estimate = rendering.render_to_error(stratified, 1e-6, max_spp=600)
    assert estimate.spp <= 600 and f"after {estimate.spp:.6g} samples per pixel" in str(estimate)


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
    """render_to_error(adaptive=True): the image's batches are drawn after
    their counts are chosen, so the mean squared estimate equals the mean squared
    true error over 16 seeds within Z = 5 standard errors of their paired
    differences (estimating from the samples that chose the counts, as a
    first version did, reads low: true > E in 44% of 200 runs); the true
    error exceeds 1.2 times the target in at most 3 of the 16 (binomial, as
    test02: P = 0.007 at a 5% rate)."""
    from mitsuba_phong import rendering

    scene = mi.load_file(str(h.SCENES / "sphere.xml"), res=str(RES), sampler="multijitter")
    differences, squares, over = [], [], 0
    for seed in range(16):
        estimate = rendering.render_to_error(scene, 3e-3, seed=seed, adaptive=True)
        assert estimate.bound <= 3e-3 and estimate.sampler == "adaptive multijitter"
        true = true_error(estimate.image, reference)
        differences.append(estimate.error ** 2 - true ** 2)
        squares.append(estimate.error ** 2)
        over += true > 1.2 * 3e-3
    se = np.std(differences, ddof=1) / np.sqrt(len(differences))
    assert abs(np.mean(differences)) < h.Z * se, (np.mean(differences), se)
    assert over <= 3


def test07_adaptive_samples_go_where_the_error_is(mi):
    """The counts go where the rounds saw noise (one noisy row: more samples
    there and at its neighbours'), as powers of two; a pixel whose samples
    all agreed (zero variance: all on one side of an edge) is not frozen at
    its first count (issue 27 §2: it kept 1 sample a half): the prior and
    the floor give it at least FLOOR times the mean count, which grows with
    the rounds. Films it cannot serve are refused by name."""
    from mitsuba_phong import adaptive, rendering

    known = np.full((RES, RES), 32)
    variance = np.zeros((RES, RES))
    variance[RES // 2, :] = 1.0  # one noisy row
    dof, before = np.full((RES, RES), 7.0), np.full((RES, RES), 4)
    counts = adaptive._counts(variance, dof, known, 1e-2, before, cap=1 << 12)
    assert counts[RES // 2].min() >= 4 * counts[: RES // 2 - 2].max()
    assert (counts & (counts - 1) == 0).all()  # powers of two: jittered grids
    assert counts.min() >= adaptive.FLOOR * counts.mean() / 2  # a power of two at or above the floor
    assert counts[0, 0] > before[0, 0]  # zero variance, yet more samples than before
    with pytest.raises(ValueError, match="adaptive sampling needs a box filter"):
        rendering.render_to_error(mi.load_dict({"type": "scene", "integrator": {"type": "path"}, "sensor": {
            "type": "perspective", "film": {"type": "hdrfilm", "width": 4, "height": 4}}}), 0.01, adaptive=True)


@pytest.mark.parametrize("target", [1e-156, 1e-300, 5e-324, 1e-13])
def test08_targets_below_the_lower_bound_are_refused_where_they_enter(mi, target):
    """A target below MIN_TARGET (1e-12) is refused in one line, by both
    renders to an error (they overflowed, or warned then failed in numpy);
    numpy numbers are numbers."""
    from mitsuba_phong import error, rendering

    scene = mi.load_file(str(h.SCENES / "sphere.xml"), res="8")
    for adaptive in (False, True):
        for value in (target, np.float64(target)):
            with pytest.raises(ValueError, match=None) as refused:
                rendering.render_to_error(scene, value, adaptive=adaptive)
            assert str(refused.value) == (f"target_error must be a positive finite number (an RMS error in the "
                                          f"image's units, e.g. 0.01) of at least 1e-12, got {value!r}")
    assert error.check_target(np.float32(0.01)) == pytest.approx(0.01) and error.MIN_TARGET == 1e-12


def spark_scene(mi, res=16, cover=0.15, radiance=60.0):
    """A dim wall and one emitting sphere covering ``cover`` of a pixel
    (radiance 60: the pixel's mean is 9, its neighbours' 0.06): a spark
    smaller than a pixel."""
    pixel = 8 * math.tan(math.radians(20)) / res  # a pixel's width at the sphere
    return mi.load_dict({
        "type": "scene", "integrator": {"type": "direct"},
        "sensor": {"type": "perspective", "fov": 40,
                   "to_world": mi.ScalarTransform4f().look_at([0, 0, 4], [0, 0, 0], [0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                   "sampler": {"type": "multijitter", "sample_count": 4}},
        "wall": {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 0, -0.5]).scale(3),
                 "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.2}}},
        "sky": {"type": "constant", "radiance": {"type": "rgb", "value": 0.3}},
        "spark": {"type": "sphere", "center": [0.31 * pixel, 0.27 * pixel, 0],
                  "radius": pixel * math.sqrt(cover / math.pi),
                  "emitter": {"type": "area", "radiance": {"type": "rgb", "value": radiance}}}})


def test09_a_spark_does_not_fool_it(mi):
    """Issue 27 §1: a spark covering 15% of one pixel. Two 2-spp halves
    (before) both missed it in 5 of 8 seeds at E = 0.02, estimated the
    wall's noise and stopped at 28·E, saying "reached"; 8 batches and MIN_SPP = 32 miss it
    with probability 0.85^32 = 0.6% a run, and a spark seen in few batches
    widens the jackknife bound, so no run it vouches for is above 2·E (a
    miss in 4 runs has probability < 2.5%; before, 3 of these 4 seeds were
    above 2·E)."""
    from mitsuba_phong import error, rendering

    scene = spark_scene(mi)
    halves = [np.array(rendering.render(scene, spp=2048, seed=s), np.float64) for s in (1001, 1002)]
    converged, noise = (halves[0] + halves[1]) / 2, error.estimated_error(*halves)
    fooled = 0
    for seed in range(4):
        estimate = rendering.render_to_error(scene, 0.04, seed=seed)
        true = true_error(estimate.image, (converged, noise))
        fooled += estimate.vouched and true > 2 * 0.04
    assert fooled == 0


def test10_the_bound_and_the_spikes(mi):
    """target.assess on synthetic batches. Gaussian noise: the MSE estimate
    is unbiased and the 95% bound covers the true MSE in at least 90% of 400
    trials (binomial: at a true 95% rate, 90% or fewer has probability
    < 1e-4). One pixel with a sample far above its mean in one batch of 8
    holds nearly all the estimate: spikes > SPIKE_LIMIT, where the same
    spread over many pixels (an edge) is not a spike."""
    from mitsuba_phong import target

    rng = np.random.default_rng(5)
    covered = 0
    for _ in range(400):
        sigma = rng.uniform(0.5, 2.0, (8, 8, 3)) * np.where(rng.random((8, 8, 1)) < 0.1, 10, 1)
        batches = rng.normal(0, 1, (target.BATCHES, 8, 8, 3)) * sigma
        true_mse = np.mean(sigma ** 2) / target.BATCHES
        covered += target.assess(batches).bound ** 2 >= true_mse
    assert covered >= 360, covered
    batches = rng.normal(0, 0.01, (target.BATCHES, 16, 16, 3))
    assert target.assess(batches).spikes == 0
    batches[3, 5, 7] += 50.0  # a spark seen once
    assert target.assess(batches).spikes > target.SPIKE_LIMIT
    edge = rng.normal(0, 0.01, (target.BATCHES, 16, 16, 3))
    for column in (7, 8):  # one batch's sample across an edge, at each of 32 pixels
        edge[rng.integers(0, 8, 16), np.arange(16), column] += 1.0
    assert target.assess(edge).spikes == 0
