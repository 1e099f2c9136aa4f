"""What accuracy costs (mitsuba_phong.accuracy, ``mitsuba-phong accuracy``):
the knobs a scene calls for, the Pareto front, a study's report."""

import json
import math

import numpy as np
import pytest

from mitsuba_phong import accuracy


def point(label, seconds, err, reference="scene", **setting):
    return accuracy.Point("samples", label, seconds, err, reference, setting)


def test01_only_the_knobs_a_scene_calls_for(mi):
    """The highlight knob needs course_phong's option and a point light; the
    ambient-rays knob the course integrator and a hemisphere (defines are
    substituted first: sphere_on_plane's integrator is ``$integrator``)."""
    cases = {("sphere", ()): ["samples", "pixel centres", "ambient rays", "highlight"],
             ("sphere_on_plane", ()): ["samples", "pixel centres", "ambient rays"],
             ("sphere_on_plane", (("integrator", "path"),)): ["samples", "pixel centres"]}
    for (name, defines), knobs in cases.items():
        study = accuracy.Study(name, {"res": "8", **dict(defines)})
        assert [knob.name for knob in study.knobs] == knobs, (name, defines)


def test02_pareto_front_and_cheapest():
    """The front keeps the points no other beats in both time and error,
    fastest first; cheapest() is the fastest meeting a target."""
    a, b, c, d = point("a", 1, 0.1), point("b", 2, 0.2), point("c", 3, 0.01), point("d", 3, 0.05)
    assert accuracy.pareto([b, c, a, d]) == [a, c]
    assert accuracy.cheapest([a, b, c, d], 0.05) is d or accuracy.cheapest([a, b, c, d], 0.05) is c
    assert accuracy.cheapest([a, b, c, d], 0.1) is a
    assert accuracy.cheapest([a, b, c, d], 1e-3) is None
    overhead = [point("ind 1", 4.0, 0.02, sampler="independent", spp=1),
                point("ind 8", 4.1, 0.01, sampler="independent", spp=8)]  # 4 s of launch, 0.1 s of samples
    assert accuracy.summary(overhead) == ["no pick: at the most samples, the samples take at most 0.03× the "
                                          "launch's fixed time: the image is too small for the times to rank "
                                          "settings"]


def ladder(sampler, scale, k, ms_per_sample, counts=(1, 2, 4, 8, 16, 32, 64)):
    """Points of a sampler whose error is exactly scale·spp^−k and whose
    time is 1 ms + ms_per_sample·spp, at the counts it takes."""
    from mitsuba_phong import samplers

    kind = samplers.named(sampler)
    return [point(f"{sampler} {n} spp", (1 + ms_per_sample * n) / 1e3, scale * n ** -k, sampler=sampler, spp=n)
            for n in sorted({kind.rounded(c) for c in counts})]


def test06_the_pick_comes_from_the_fitted_curves():
    """Issue 27 §4: multijitter reaches 1e-2 at 17.8 spp (0.1·spp^−0.8,
    taken as 20), between its ladder's 16 (0.0109) and 35; stratified
    (0.1·spp^−0.7) at 26.8, taken as 36. The ladder's pick (before: the
    cheapest point measured under the threshold) is stratified 36 spp, 3.9
    ms; the fits pick multijitter 20 spp at 3.0 ms (log-log between its
    measured times), with k and the spread, and say they are confident."""
    points = ladder("multijitter", 0.1, 0.8, 0.1) + ladder("stratified", 0.1, 0.7, 0.08)
    assert accuracy.cheapest(points, 1e-2).label == "stratified 36 spp"
    best, spp, seconds, confidence = accuracy.pick(points, 1e-2)
    assert (best.sampler, spp) == ("multijitter", 20) and seconds < 3.1e-3
    assert best.k == pytest.approx(0.8) and best.spread == pytest.approx(0, abs=1e-9)
    assert confidence.startswith("confident")
    line = accuracy.summary(points, targets=(1e-2,))[0]
    assert line.startswith("RMS error 0.01: multijitter 20 spp, 3.0 ms predicted (error ∝ spp^−0.80"), line
    # two samplers alike within noise (±10%): the pick says it is uncertain
    rng = np.random.default_rng(1)
    twins = [point(p.label, p.seconds, p.error * rng.uniform(0.9, 1.1), sampler=p.setting["sampler"],
                   spp=p.setting["spp"]) for p in ladder("multijitter", 0.1, 0.8, 0.1) + ladder("ldsampler", 0.1, 0.8, 0.1)]
    assert "uncertain" in accuracy.pick(twins, 1e-2)[3]
    assert accuracy.pick(points, 1e-4) is None  # past the measured counts: no extrapolation


def test07_too_small_to_mean_anything(mi):
    """A 1-pixel image: every error is 0 and the study names no cheapest
    sampler; times are never less at more samples (timing noise sent the
    curves back before); the chart's legend is beside the axes, the exact
    highlight (error 0) is drawn on the floor and the ambient-rays line
    names its other reference."""
    study = accuracy.Study("sphere", {"res": "1"}, counts=(1, 2, 4), seeds=1, repeats=1, reference_spp=16,
                           knobs=["samples"])
    points = study.run()
    # one pixel: its error is 0 once the reference's own is taken out, or its
    # times are launch overhead (they do not double from 1 to 4 spp)
    (line,) = accuracy.summary(points)
    assert line.startswith("no pick: ") and line.endswith(("mean anything", "rank settings")), line
    assert accuracy.too_small([point("a", 1e-3, 0.0, sampler="independent", spp=1)]).startswith("every error is 0")
    for name in {p.setting["sampler"] for p in points}:
        times = [p.seconds for p in sorted(points, key=lambda p: p.setting["spp"]) if p.setting["sampler"] == name]
        assert times == sorted(times)
    shown = [point("mj 1", 1e-3, 0.1, sampler="multijitter", spp=1), point("mj 4", 2e-3, 0.05, sampler="multijitter", spp=4),
             accuracy.Point("highlight", "exact x^s", 1e-3, 0.0, "exact highlight", {}),
             accuracy.Point("ambient rays", "4 AO rays", 1e-3, 0.02, "occlusion", {})]
    figure = accuracy.figure(shown, set())
    labels = [text.get_text() for text in figure.axes[0].get_legend().get_texts()]
    assert any(label.endswith("on the floor: exact x^s 0.0e+00") for label in labels), labels
    assert "ambient rays (against the occlusion reference)" in labels
    legend = figure.axes[0].get_legend()
    assert legend.get_bbox_to_anchor().x0 > figure.axes[0].bbox.x1 - 1  # beside the axes, not on the data


def test03_a_small_study_and_its_report(mi):
    """A study of the sphere at 8² (every knob): errors finite and >= 0; the
    exact highlight against itself (pixel centres, one pass: the same kernel
    and lanes) is 0 and the fast one within FastPower's bound of it; the
    report has a row a point, JSON that round-trips, a log-log chart."""
    from mitsuba_phong.models import lobes

    study = accuracy.Study("sphere", {"res": "8"}, counts=(1, 2), seeds=1, repeats=1, reference_spp=64)
    points = study.run()
    assert {p.knob for p in points} == {"samples", "pixel centres", "ambient rays", "highlight"}
    assert all(math.isfinite(p.error) and p.error >= 0 and p.seconds > 0 for p in points)
    highlight = {p.setting["highlight"]: p.error for p in points if p.knob == "highlight"}
    assert highlight["exact"] == 0
    # every pixel's highlight is 0.6 (the specular reflectance) · 1 (the
    # light's intensity; a falloff only lowers it) · x^s, whose absolute error
    # is at most max over values v of v · bound(v)
    values = np.geomspace(1e-30, 1.0, 4001)
    assert highlight["fast"] <= 0.6 * float(np.max(values * lobes.FastPower().bound(values)))
    markdown, data, figure = accuracy.report(study, points)
    assert markdown.count("\n| ") == len(points) + 1  # the header, a row a point
    assert json.loads(json.dumps(data))["points"][0]["knob"] == "samples"
    axes = figure.axes[0]
    assert (axes.get_xscale(), axes.get_yscale()) == ("log", "log")


def test04_options_set_by_name_are_checked_when_loading(mi):
    """SceneFile.set_option reaches every BSDF with the option, and the model
    refuses a bad value by name; an integrator property needs an integrator."""
    from mitsuba_phong.scene import SceneFile

    scene_file = SceneFile("shininess", {"res": "8"})
    holders = scene_file.option_holders("highlight")
    assert holders >= 2
    scene_file.set_option("highlight", "sloppy")
    with pytest.raises(ValueError, match="highlight"):
        scene_file.load()
    scene_file = SceneFile("sphere_on_plane", {"res": "8", "integrator": "path"})
    scene_file.root.remove(scene_file.root.find("integrator"))
    with pytest.raises(ValueError, match="has no <integrator> whose 'ambient_samples' could be set"):
        scene_file.set_integrator_property("integer", "ambient_samples", 4)


def test05_a_study_parses_its_file_once(mi, monkeypatch):
    """The scene file is read and parsed once for a whole study, every knob
    of it: each setting (a sampler, the ambient rays, the highlight's
    precision) is a copy of that tree edited by the scene layer (before:
    the file was parsed again per setting)."""
    from mitsuba_phong.scene import limits as scene_limits

    parsed, real_parse = [], scene_limits.parse
    monkeypatch.setattr(scene_limits, "parse", lambda text, lines: parsed.append(1) or real_parse(text, lines))
    study = accuracy.Study("sphere", {"res": "4"}, counts=(1,), seeds=1, repeats=1, reference_spp=4)
    loaded = study.load(sampler="stratified", ambient_samples=4, highlight="fast")
    assert loaded.sensors()[0].sampler().class_name() == "StratifiedSampler"
    assert 'name="ambient_samples" value="4"' not in study.file.xml()  # the study's own tree stays
    points = study.run()
    assert {p.knob for p in points} == {"samples", "pixel centres", "ambient rays", "highlight"}
    assert len(parsed) == 1
