"""The lean film (mitsuba_phong.film): Mitsuba's image bit for bit where it
applies, with fewer operations, and the same bits under any scheduling."""

import threading

import numpy as np
import pytest


def kernels(fn):
    """Operation counts of the kernels ``fn`` launches (its second call: the
    first compiles)."""
    import drjit as dr

    dr.eval(fn())
    dr.sync_thread()
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()
        dr.eval(fn())
        dr.sync_thread()
        return [k["operation_count"] for k in dr.kernel_history() if "operation_count" in k]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)


def scene_dict(mi, integrator, width=48, height=32, spp=4, film=None, rfilter="box"):
    return {"type": "scene", "integrator": integrator,
            "sensor": {"type": "perspective", "fov": 35,
                       "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0.6, 4.5], target=[0, 0, 0],
                                                                  up=[0, 1, 0]),
                       "film": {"type": "hdrfilm", "width": width, "height": height,
                                "rfilter": {"type": rfilter}, **(film or {})},
                       "sampler": {"type": "independent", "sample_count": spp}},
            "light": {"type": "point", "position": [3, 4, 5]},
            "env": {"type": "hemisphere", "sky": [0.3, 0.36, 0.48], "ground": [0.12, 0.09, 0.06]},
            "sphere": {"type": "sphere", "bsdf": {"type": "course_phong", "shininess": 32.0}},
            "plane": {"type": "rectangle", "bsdf": {"type": "diffuse"},
                      "to_world": mi.ScalarTransform4f().translate([0, -1, 0]).rotate([1, 0, 0], -90).scale(3)}}


CASES = {
    "course": ({"type": "course"}, {"pixel_format": "rgb"}),
    "course, shadows, inverse square": ({"type": "course", "shadows": True, "falloff": "inverse_square"},
                                        {"pixel_format": "rgb"}),
    "course, crop window": ({"type": "course"}, {"pixel_format": "rgb", "crop_offset_x": 5, "crop_offset_y": 3,
                                                 "crop_width": 30, "crop_height": 20}),
    "direct (C++)": ({"type": "direct"}, {"pixel_format": "rgb"}),
}


@pytest.mark.parametrize("spp", [1, 4, 16])
@pytest.mark.parametrize("case", list(CASES))
def test01_bitwise_mitsubas_image(mi, case, spp):
    """film.render gives mi.render's image bit for bit (same seed, same
    count), a crop window too."""
    from mitsuba_phong import film

    integrator, film_props = CASES[case]
    scene = mi.load_dict(scene_dict(mi, integrator, film=film_props))
    assert film.applies(scene, spp=spp)
    expected = np.array(mi.render(scene, spp=spp, seed=7))
    image = np.array(film.render(scene, spp=spp, seed=7))
    assert image.shape == expected.shape
    assert np.count_nonzero(expected) > expected.size // 4  # not an empty comparison
    np.testing.assert_array_equal(image, expected)
    assert scene.sensors()[0].sampler().sample_count() == spp  # as mi.render leaves it


def test02_applies_exactly_where_renders_are_reproducible(mi):
    """Box filter and a power-of-two count up to drjit's block (the
    condition of rendering.reproducible) on an rgb film without AOVs;
    elsewhere film.render refuses (callers use mi.render)."""
    from mitsuba_phong import film, rendering

    for rfilter, spp in [("box", 1), ("box", 8), ("box", 3), ("box", 12), ("gaussian", 4), ("tent", 1),
                         ("box", 2 * rendering.BLOCK_LANES)]:
        scene = mi.load_dict(scene_dict(mi, {"type": "course"}, rfilter=rfilter, film={"pixel_format": "rgb"}))
        assert film.applies(scene, spp=spp) == rendering.reproducible(scene, spp), (rfilter, spp)
    for integrator, film_props in [({"type": "course", "aovs": "normal"}, {"pixel_format": "rgb"}),
                                   ({"type": "course"}, {"pixel_format": "rgba"}),
                                   ({"type": "course"}, {"pixel_format": "luminance"})]:
        scene = mi.load_dict(scene_dict(mi, integrator, film=film_props))
        assert rendering.reproducible(scene, 4) and not film.applies(scene, spp=4)
        with pytest.raises(ValueError, match="lean film"):
            film.render(scene, spp=4)
    for rfilter, spp in [("box", 3), ("gaussian", 4)]:
        scene = mi.load_dict(scene_dict(mi, {"type": "course"}, rfilter=rfilter))
        if not film.applies(scene, spp=spp):
            with pytest.raises(ValueError, match="lean film"):
                film.render(scene, spp=spp)


def test03_fewer_operations(mi):
    """The lean film's render kernel has fewer operations than Mitsuba's
    (no weight channel), and its develop is one multiply."""
    from mitsuba_phong import film

    scene = mi.load_dict(scene_dict(mi, {"type": "course"}, spp=4, film={"pixel_format": "rgb"}))
    mitsuba = kernels(lambda: mi.render(scene, spp=4))
    lean = kernels(lambda: film.render(scene, spp=4))
    assert max(lean) < max(mitsuba)
    assert sum(lean) < sum(mitsuba)


@pytest.mark.parametrize("renderer", ["mi.render", "film.render"])
def test04_same_bits_under_threads(mi, renderer):
    """The claim behind rendering.reproducible, checked rather than
    assumed: the same render (two BSDFs: a virtual call) repeated from four
    Python threads at once (each its own scene; drjit's workers shared
    between them, so blocks land on whichever thread is free) and with
    drjit on one worker, 16 spp at 128²: every image bit-identical to the
    first."""
    import drjit as dr

    from mitsuba_phong import film

    render = mi.render if renderer == "mi.render" else film.render
    d = scene_dict(mi, {"type": "course", "shadows": True}, width=128, height=128, spp=16,
                   film={"pixel_format": "rgb"})
    first = np.array(render(mi.load_dict(d), spp=16, seed=1))
    images, errors = [], []
    # loaded here: a scene loading in one thread while another traces can
    # put a half-made BSDF among the live instances a virtual call traces
    scenes = [mi.load_dict(d) for _ in range(4)]

    def work(scene):
        try:
            for _ in range(3):
                images.append(np.array(render(scene, spp=16, seed=1)))
        except Exception as error:  # reported below, not lost in the thread
            errors.append(error)

    threads = [threading.Thread(target=work, args=(scene,)) for scene in scenes]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors and len(images) == 12
    count = dr.thread_count()
    dr.set_thread_count(1)
    try:
        images.append(np.array(render(mi.load_dict(d), spp=16, seed=1)))
    finally:
        dr.set_thread_count(count)
    for image in images:
        np.testing.assert_array_equal(image, first)
