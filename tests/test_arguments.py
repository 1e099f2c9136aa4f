"""The library's entry points' arguments (mitsuba_phong.arguments): the same
one-line ValueErrors the command line gives, numpy numbers taken as
numbers, bools refused; and the render's size checked before any pass is
planned."""

import subprocess
import sys

import numpy as np
import pytest


def small_scene(mi, sampler="independent", spp=1, width=8, height=8, integrator=True):
    return mi.load_dict({
        "type": "scene", **({"integrator": {"type": "course"}} if integrator else {}),
        "sensor": {"type": "perspective", "film": {"type": "hdrfilm", "width": width, "height": height,
                                                   "rfilter": {"type": "box"}},
                   "sampler": {"type": sampler, "sample_count": spp}},
        "env": {"type": "hemisphere"}, "sphere": {"type": "sphere"}})


def entry_points():
    from mitsuba_phong import rendering

    return {"render": rendering.render, "render_to_error": lambda s, **k: rendering.render_to_error(s, 0.5, **k),
            "adaptive": lambda s, **k: rendering.render_to_error(s, 0.5, adaptive=True, **k),
            "pixel centres": lambda s, **k: rendering.render(s, pixel_centers=True, **k)}


@pytest.mark.parametrize("keywords, message", [
    ({"seed": -1}, "seed must be an integer from 0 to 2^32 - 1, got -1"),
    ({"seed": 2 ** 32}, "seed must be an integer from 0 to 2^32 - 1, got 4294967296"),
    ({"seed": True}, "seed must be an integer from 0 to 2^32 - 1, got True"),
    ({"seed": 1.0}, "seed must be an integer from 0 to 2^32 - 1, got 1.0"),
    ({"integrator": "path"}, "integrator must be a Mitsuba integrator (e.g. mi.load_dict({'type': 'path'})), "
                             "got str 'path'"),
])
def test01_every_entry_point_refuses_a_bad_argument_by_name(mi, keywords, message):
    scene = small_scene(mi)
    for name, call in entry_points().items():
        with pytest.raises(ValueError, match=None) as error:
            call(scene, **keywords)
        assert str(error.value) == message, name


def test02_no_scene_and_no_integrator_are_said(mi):
    """scene=None and a scene without an integrator: not AttributeErrors."""
    for name, call in entry_points().items():
        with pytest.raises(ValueError, match=r"^scene must be a Mitsuba scene \(mitsuba_phong.load\(...\), "
                                             r"mi.load_file\(...\)\), got NoneType None$"):
            call(None)
        with pytest.raises(ValueError, match=r"^the scene has no integrator; add an <integrator> "):
            call(small_scene(mi, integrator=False))
        assert call(small_scene(mi, integrator=False), integrator=mi.load_dict({"type": "path"})) is not None, name


def test03_numpy_numbers_are_numbers_and_bools_are_not(mi):
    from mitsuba_phong import rendering

    scene = small_scene(mi)
    assert rendering.render(scene, spp=np.int64(4), seed=np.uint32(3)).shape == (8, 8, 3)
    assert rendering.render_to_error(scene, np.float32(0.5), seed=np.int32(1)).reached
    for spp, shown in [(True, "True"), (np.bool_(True), "np.True_"), (4.0, "4.0"), (2 ** 31, "2147483648")]:
        with pytest.raises(ValueError, match=None) as error:
            rendering.render(scene, spp=spp)
        assert str(error.value).startswith("spp must be a positive integer") and str(error.value).endswith(shown)


def test04_a_film_too_large_is_refused_before_passes_are_planned(tmp_path):
    """A stratifying sampler used to plan a pass a row first (minutes, 100 MB/s):
    refused as the independent sampler's render is (a subprocess: a hang guard)."""
    for res in ("99999999", "20000000"):
        result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "render", "shininess", "-D", f"res={res}",
                                 "-o", str(tmp_path / "big.exr")], capture_output=True, text=True, timeout=120)
        assert result.returncode == 1 and "more than drjit's 32-bit sizes allow (4,294,967,295)" in result.stderr


def test05_the_memory_refusal_says_the_passes_it_would_render(mi, monkeypatch):
    """Not "about 40.0 GiB" for any count: the largest pass's samples, and
    "at least" where Mitsuba would split it into wavefronts of 2^32."""
    from mitsuba_phong import memory, rendering

    monkeypatch.setattr(memory, "available_memory", lambda: 2 ** 30)
    with pytest.raises(ValueError, match=None) as error:
        rendering.render(small_scene(mi, sampler="stratified", width=768, height=4), spp=46340 ** 2)
    assert str(error.value).startswith("rendering a 768×4 film with 3 channels needs at least 40.0 GiB of memory")
    assert str(error.value).endswith(f"(its largest pass: {768 * 46340 ** 2:,} pixel samples, rendered in "
                                     f"wavefronts of 2^32)")
