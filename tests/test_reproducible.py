"""rendering.reproducible's claim, checked rather than assumed: under its
condition (a box filter, a power-of-two count up to drjit's block) the same
render gives the same bits whichever threads run it."""

import threading

import numpy as np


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



def test01_same_bits_under_threads(mi):
    """The claim behind rendering.reproducible, checked rather than
    assumed: the same render (two BSDFs: a virtual call) repeated from four
    Python threads at once (each its own scene; drjit's workers shared
    between them, so blocks land on whichever thread is free) and with
    drjit on one worker, 16 spp at 128²: every image bit-identical to the
    first."""
    import drjit as dr

    from mitsuba_phong import rendering

    d = scene_dict(mi, {"type": "course", "shadows": True}, width=128, height=128, spp=16,
                   film={"pixel_format": "rgb"})
    first = np.array(mi.render(mi.load_dict(d), spp=16, seed=1))
    images, errors = [], []
    # loaded here: a scene loading in one thread while another traces can
    # put a half-made BSDF among the live instances a virtual call traces
    scenes = [mi.load_dict(d) for _ in range(4)]

    def work(scene):
        try:
            for _ in range(3):
                images.append(np.array(mi.render(scene, spp=16, seed=1)))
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
        images.append(np.array(mi.render(mi.load_dict(d), spp=16, seed=1)))
    finally:
        dr.set_thread_count(count)
    assert rendering.reproducible(mi.load_dict(d), 16)  # the condition the claim is made under
    for image in images:
        np.testing.assert_array_equal(image, first)
