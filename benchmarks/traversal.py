"""How Embree should get the primary rays: as coherent packets or one by
one, shape kind by shape kind. The ``lower_bound`` integrator's ``inputs``
stage (the primary hit, its shading frame, V and L: what every shading
model reads) renders each scene both ways in interleaved rounds; the ratio
is one by one / coherent, per round, and the two images must be the same
bits (the same hits, each ray's intersection the same code). The course
integrator sends them one by one where the scene holds only shapes of
``course.ONE_BY_ONE`` (the rows below 1 that are Mitsuba's analytic
shapes), else coherent.

    .venv/bin/python benchmarks/traversal.py [--smoke]
"""

import pathlib
import statistics

import common
import lower_bound
import numpy as np

import mitsuba_phong

HERE = pathlib.Path(__file__).parent
LIGHT = {"type": "point", "position": [3, 4, 5]}


def shapes(mi):
    """Scenes by name: shape kinds alone and together, each about the size of
    the course scene's sphere on screen."""
    T = mi.ScalarTransform4f
    meshes = HERE.parent / "scenes" / "meshes"
    return {
        "sphere": {"s": {"type": "sphere"}},
        "two spheres": {"s": {"type": "sphere", "center": [-0.5, 0, 0], "radius": 0.6},
                        "t": {"type": "sphere", "center": [0.6, 0, 0], "radius": 0.5}},
        "disk": {"s": {"type": "disk", "to_world": T().rotate([1, 0, 0], 30)}},
        "cylinder": {"s": {"type": "cylinder", "p0": [0, -0.8, 0], "p1": [0, 0.8, 0], "radius": 0.6}},
        "rectangle": {"s": {"type": "rectangle", "to_world": T().rotate([1, 0, 0], 30)}},
        "sphere on a rectangle": {"s": {"type": "sphere", "radius": 0.8},
                                  "p": {"type": "rectangle", "to_world": T().translate([0, -0.8, 0])
                                        .rotate([1, 0, 0], -90).scale(3)}},
        "cube (12 triangles)": {"s": {"type": "cube", "to_world": T().rotate([1, 1, 0], 30).scale(0.6)}},
        "bumpy sphere (mesh)": {"s": {"type": "obj", "filename": str(meshes / "bumpy_sphere.obj")}},
        "jerry (40k triangles)": {"s": {"type": "ply", "filename": str(meshes / "jerry.ply"),
                                        "to_world": T().scale(0.1)}},
    }


def scene_dict(mi, res, shape, coherent):
    return {"type": "scene", "integrator": {"type": "lower_bound", "stage": "inputs", "coherent": coherent},
            "sensor": common.sensor(mi, res), "light": LIGHT, **shape}


def main():
    args = common.arguments(__doc__)
    mi = mitsuba_phong.init()
    lower_bound.register(mi)
    from mitsuba_phong.plugins.course import coherent_primary_rays

    res, spp = (64, 2) if args.smoke else (512, 16)
    cases = shapes(mi)
    times = {(name, c): [] for name in cases for c in ("true", "false")}
    same = {}
    rounds = 3 * args.repeats
    for _ in range(rounds):
        for name, shape in cases.items():
            images = {}
            for coherent in ("true", "false"):
                run = common.render_alone(mi, scene_dict(mi, res, shape, coherent), spp)
                times[(name, coherent)].append(run["seconds"])
                images[coherent] = run["image"]
            same[name] = same.get(name, True) and np.array_equal(images["true"].view(np.uint32),
                                                                 images["false"].view(np.uint32))
    results = []
    for name in cases:
        ratios = [b / a for a, b in zip(times[(name, "true")], times[(name, "false")])]
        loaded = mi.load_dict(scene_dict(mi, 8, cases[name], "auto"))
        results.append({"scene": name, "coherent_ms": statistics.median(times[(name, "true")]) * 1e3,
                        "one_by_one_ms": statistics.median(times[(name, "false")]) * 1e3,
                        "ratio": statistics.median(ratios), "ratio_range": [min(ratios), max(ratios)],
                        "same_bits": same[name],
                        "course_one_by_one": not coherent_primary_rays(loaded)})
        del loaded
    rows = [[r["scene"], f"{r['coherent_ms']:.1f}", f"{r['one_by_one_ms']:.1f}",
             f"**{r['ratio']:.2f}** ({r['ratio_range'][0]:.2f}–{r['ratio_range'][1]:.2f})",
             "yes" if r["same_bits"] else "NO", "one by one" if r["course_one_by_one"] else "coherent"]
            for r in results]
    table = (f"Primary rays to Embree as coherent packets or one by one: the `lower_bound` integrator's "
             f"inputs stage (hit, shading frame, V, L) at {res}², {spp} spp, medians of {rounds} "
             f"interleaved rounds\n\n"
             + common.markdown_table(["scene", "coherent ms", "one by one ms", "one by one / coherent",
                                      "same bits", "course sends"], rows))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.barh([r["scene"] for r in results][::-1], [r["ratio"] for r in results][::-1])
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_xlabel("time one by one / coherent")
    fig.tight_layout()
    common.write_results(args, "traversal", {"resolution": res, "spp": spp, "results": results}, table, fig)


if __name__ == "__main__":
    main()
