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
    lines = accuracy.summary([point("ind 8", 4.0, 0.01, sampler="independent"),
                              point("mj 2", 1.0, 0.01, sampler="multijitter")], targets=(1e-2, 1e-3))
    assert lines == ["RMS error 0.01: mj 2, 1000.0 ms (independent sampler: ind 8, 4000.0 ms, 4.0× the time)",
                     "RMS error 0.001: no setting reached it"]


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
