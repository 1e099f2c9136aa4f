"""Mitsuba's samplers in the lab (mitsuba_phong.samplers): the counts each
takes, rounded before Mitsuba would, and renders split into passes without
losing the stratification of a pixel's samples."""

import warnings

import numpy as np
import pytest

import helpers as h


def test01_rounding_is_mitsubas(mi):
    """Each sampler's rounded(n) is the count Mitsuba's own sampler gives
    for n (it rounds up and warns), for every n up to 2000."""
    from mitsuba_phong import samplers

    level = mi.log_level()
    mi.set_log_level(mi.LogLevel.Error)  # Mitsuba's own warnings of each rounding
    try:
        for kind in samplers.SAMPLERS.values():
            sampler = mi.load_dict({"type": kind.name})
            assert samplers.of(sampler) is kind
            for n in range(1, 2001):
                sampler.set_sample_count(n)
                assert sampler.sample_count() == kind.rounded(n), (kind.name, n)
    finally:
        mi.set_log_level(level)


def test02_rounding_is_said(mi, tmp_path):
    """A count the sampler cannot take is rounded up in the scene file (a
    note) and in rendering.render (a RoundedCount warning), before Mitsuba
    sees it; a count it takes passes without a word."""
    from mitsuba_phong import rendering, samplers
    from mitsuba_phong.scene import SceneFile

    assert samplers.named("stratified").note(10) == ("sampler 'stratified' takes square counts "
                                                     "(1, 4, 9, 16, …): 10 samples per pixel rounded up to 16")
    # 16 is a square, 4·4 and 4²; orthogonal takes squares of primes only
    assert [kind.name for kind in samplers.SAMPLERS.values() if kind.note(16)] == ["orthogonal"]
    assert samplers.named("independent").note(10) is None
    with pytest.raises(ValueError, match="sampler 'sobol' is not one of Mitsuba's: independent, stratified"):
        samplers.named("sobol")

    scene = SceneFile("sphere", {"res": "8", "spp": "32"})  # multijitter: 32 -> 5·7
    assert scene.notes == ["sampler 'multijitter' takes counts a·b with a = ⌊√n⌋ and b = ⌈n/a⌉ "
                           "(…, 30, 35, 36, …): 32 samples per pixel rounded up to 35"]
    loaded = scene.load()
    assert loaded.sensors()[0].sampler().sample_count() == 35
    with pytest.warns(rendering.RoundedCount, match="10 samples per pixel rounded up to 12"):
        assert rendering.render(loaded, spp=10).shape == (8, 8, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rendering.render(loaded, spp=12)
    assert loaded.sensors()[0].sampler().sample_count() == 35  # left as it was


def test03_sampler_put_in_every_sensor(mi, tmp_path):
    """SceneFile(sampler=…) replaces the sensors' sampler type, keeping the
    count (rounded for the new sampler) and the seed; a sensor without a
    sampler gets one with Mitsuba's default count, 4."""
    from mitsuba_phong.scene import SceneFile

    path = tmp_path / "two.xml"
    path.write_text('<scene version="3.0.0"><integrator type="path"/>'
                    '<sensor type="perspective"><sampler type="independent">'
                    '<integer name="sample_count" value="10"/><integer name="seed" value="7"/></sampler>'
                    '<film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/>'
                    '</film></sensor><sensor type="perspective"/><shape type="sphere"/></scene>')
    scene = SceneFile(str(path), sampler="orthogonal")
    assert scene.notes == ["sampler 'orthogonal' takes squares of primes (4, 9, 25, 49, …): "
                           "10 samples per pixel rounded up to 25"]
    first, second = scene.load().sensors()
    assert (first.sampler().class_name(), first.sampler().sample_count()) == ("OrthogonalSampler", 25)
    assert (second.sampler().class_name(), second.sampler().sample_count()) == ("OrthogonalSampler", 4)
    assert 'name="seed" value="7"' in scene.xml()
    with pytest.raises(ValueError, match="sampler 'halton' is not one of Mitsuba's"):
        SceneFile(str(path), sampler="halton")


def test04_stratified_renders_split_by_rows(mi):
    """A stratified sampler's render splits into bands of rows with every
    sample (here 4 bands of 8 rows): band k is mi.render of that crop window
    with pass_seed(seed, k), bit for bit (a box filter and 16 samples:
    rendering.reproducible), so band 0 is the unsplit render's rows; the
    crop window is put back."""
    from mitsuba_phong import rendering, samplers

    scene = mi.load_file(str(h.SCENES / "sphere.xml"), res="32", spp="16", sampler="multijitter")
    sensor = scene.sensors()[0]
    split = np.array(rendering.render(scene, seed=3, max_lanes=32 * 8 * 16, pass_seconds=None))
    unsplit = np.array(rendering.render(scene, seed=3))
    assert (tuple(sensor.film().crop_offset()), tuple(sensor.film().crop_size())) == ((0, 0), (32, 32))
    params = mi.traverse(sensor)
    bands = []
    for k in range(4):
        params["film.crop_offset"], params["film.crop_size"] = mi.ScalarPoint2u(0, 8 * k), mi.ScalarVector2u(32, 8)
        params.update()
        bands.append(np.array(mi.render(scene, spp=16, seed=samplers.pass_seed(3, k))))
    params["film.crop_offset"], params["film.crop_size"] = mi.ScalarPoint2u(0, 0), mi.ScalarVector2u(32, 32)
    params.update()
    h.assert_same_pixels(scene, 16, split, np.concatenate(bands))
    h.assert_same_pixels(scene, 16, split[:8], unsplit[:8])
    assert not np.array_equal(split[8:], unsplit[8:])  # later bands have seeds of their own


def test05_split_keeps_the_stratification(mi):
    """The variance of a pixel over seeds is that of the unsplit render when
    the render is split into bands (the stratification survives), and far
    below the independent sampler's (so a split that lost it would show).
    Bound: the mean over pixels of per-pixel variances V has a standard error
    of sd(v)/√pixels (pixels draw independent streams); two means agree
    within Z = 5 standard errors of their difference."""
    from mitsuba_phong import rendering

    path, seeds = str(h.SCENES / "sphere.xml"), range(8)

    def variance(sampler, **split):
        scene = mi.load_file(path, res="48", spp="16", sampler=sampler)
        images = np.array([rendering.render(scene, seed=s, pass_seconds=None, **split) for s in seeds],
                          dtype=np.float64)
        v = images.var(axis=0, ddof=1).ravel()
        return v.mean(), v.std(ddof=1) / np.sqrt(v.size)

    (unsplit, e1), (split, e2) = variance("multijitter"), variance("multijitter", max_lanes=48 * 12 * 16)
    independent, e3 = variance("independent")
    assert abs(split - unsplit) < h.Z * np.hypot(e1, e2)
    assert independent - unsplit > h.Z * np.hypot(e1, e3)


FILTERS = ["box", "tent", "gaussian", "mitchell", "catmullrom", "lanczos"]
STRATIFYING = ["stratified", "multijitter", "orthogonal", "ldsampler"]


def filtered_scene(mi, rfilter, sampler, spp, res=32):
    """A diffuse sphere against a constant sky (edges everywhere a filter
    reaches), ``rfilter`` and ``sampler`` on the film."""
    return mi.load_dict({
        "type": "scene", "integrator": {"type": "direct"},
        "sensor": {"type": "perspective", "fov": 30,
                   "to_world": mi.ScalarTransform4f().look_at([0, 0, 4], [0, 0, 0], [0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": rfilter}},
                   "sampler": {"type": sampler, "sample_count": spp}},
        "sphere": {"type": "sphere", "bsdf": {"type": "diffuse"}}, "sky": {"type": "constant"}})


def first_band_is_the_unsplit_renders(mi, rfilter, sampler):
    """Band 0 of a render split into bands of 8 rows is the unsplit render's
    first 8 rows: the same seed, lanes and pixels, and (with the filter's
    radius of margin) every sample the filter reaches. Equal up to the
    order of the filter's float32 sums (values ~1: 1e-5 is ~100 ulp); a
    band cropped at its edges (before issue 27) was off by up to 0.03."""
    from mitsuba_phong import rendering, samplers

    spp = samplers.named(sampler).rounded(16)
    scene = filtered_scene(mi, rfilter, sampler, spp)
    split = np.array(rendering.render(scene, seed=3, max_lanes=32 * 8 * spp, pass_seconds=None))
    unsplit = np.array(rendering.render(scene, seed=3, pass_seconds=None))
    np.testing.assert_allclose(split[:8], unsplit[:8], rtol=0, atol=1e-5, err_msg=f"{rfilter} {sampler}")
    return split, unsplit


@pytest.mark.parametrize("rfilter", ["gaussian", "lanczos"])
def test06_a_split_render_is_the_unsplit_render(mi, rfilter):
    """Issue 27 §3, the default run's share (test07: every filter and
    sampler): a stratifying sampler's bands carry the filter's margin."""
    first_band_is_the_unsplit_renders(mi, rfilter, "multijitter")


def expectation_statistic(split, unsplit):
    """Mean over pixels and channels of t², t the difference of the two
    means over seeds in standard errors (sample variances of each side)."""
    se2 = split.var(0, ddof=1) / len(split) + unsplit.var(0, ddof=1) / len(unsplit)
    difference = split.mean(0) - unsplit.mean(0)
    return float(np.mean(difference ** 2 / np.maximum(se2, 1e-20)))


@pytest.mark.slow
@pytest.mark.parametrize("rfilter", FILTERS)
@pytest.mark.parametrize("sampler", ["independent", *STRATIFYING])
def test07_split_equals_unsplit_for_every_filter_and_sampler(mi, rfilter, sampler):
    """Every filter × every sampler: split into passes (independent: 12 =
    8 + 4, added as sums of weighted samples and of weights, developed once)
    or bands of 8 rows (the stratifying ones, band 0 also held as test06
    does), a split render equals the unsplit one in expectation: over 12
    seeds a side, the mean of t² over the pixels (t of 22 degrees of
    freedom: E[t²] = 22/20 = 1.1, Var[t²] ≈ 2.9) stays below 1.1 + 5
    standard errors, counting the 3 channels and a filter's ~4 neighbours as
    one (3072 values, ~256 independent: 1.1 + 5·√(2.9/256) = 1.63)."""
    from mitsuba_phong import rendering, samplers

    if sampler != "independent":
        first_band_is_the_unsplit_renders(mi, rfilter, sampler)
    spp = 12 if sampler == "independent" else samplers.named(sampler).rounded(16)
    scene = filtered_scene(mi, rfilter, sampler, spp)
    split = np.array([np.array(rendering.render(scene, seed=s, max_lanes=32 * 8 * spp if sampler != "independent"
                                                else 1 << 23, pass_seconds=None)) for s in range(12)], np.float64)
    unsplit = np.array([np.array(mi.render(scene, seed=100 + s)) for s in range(12)], np.float64)
    assert expectation_statistic(split, unsplit) < 1.63
