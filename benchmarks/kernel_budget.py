"""Where the render kernel's operations go: the course integrator's kernel on
the course scene (sphere, point light, hemisphere) against the colour
floor, Mitsuba's C++ ``aov`` integrator writing the shading normal (camera
ray, intersection, a colour to the film: the least any colour costs), with
the stages switched on one after another by scene variations, so each
stage's operations show as the difference to the row above; then stages
switched on or off one at a time from the full scene. Operation counts
from drjit's kernel history (the largest kernel of a render); times as
ratios to the floor, measured in one run. Last, lower bounds
(``lower_bound.py``): what a Python integrator pays before any shading, so
the target can be set against what is possible.

    .venv/bin/python benchmarks/kernel_budget.py [--smoke]

A lean film (each sample added straight into an (H, W, 3) image inside
the render kernel, bit for bit Mitsuba's film where it must be: atomic adds
in lane order) had 11 fewer operations than Mitsuba's film on the course
scene but took 1.18× its time on the AMD EPYC (84.5 against 71.5 ms at
512², 16 spp, quiet; a block sum instead: 74 ms and no longer bit for
bit), so the lab renders through Mitsuba's film (issue 28).

Target (issue 20): course / colour floor <= 1.15 on the course scene. (The
depth-only floor writes 2 values a sample where any colour
writes 4: it is shown among the bounds, below what a colour can cost.)
"""

import statistics

import common
import lower_bound

import mitsuba_phong

LIGHT = {"type": "point", "position": [3, 4, 5]}
ENV = {"type": "hemisphere", "sky": [0.3, 0.36, 0.48], "ground": [0.12, 0.09, 0.06]}


def scene_dict(mi, res, integrator, light=True, env=True, specular=True, bsdf_type="course_phong",
               highlight="exact"):
    bsdf = {"type": bsdf_type}
    if bsdf_type == "course_phong":
        bsdf["shininess"] = 32.0
        bsdf["highlight"] = highlight
        if not specular:
            bsdf["specular_reflectance"] = {"type": "rgb", "value": [0, 0, 0]}
    d = {"type": "scene", "integrator": integrator, "sensor": common.sensor(mi, res),
         "sphere": {"type": "sphere", "bsdf": bsdf}}
    if light:
        d["light"] = LIGHT
    if env:
        d["env"] = ENV
    return d


FLOOR = {"type": "aov", "aovs": "nn:sh_normal"}
DEPTH = {"type": "aov", "aovs": "dd.y:depth"}
COURSE = {"type": "course"}
#: (stage, scene arguments): each row adds one stage to the row above
CUMULATIVE = [
    ("colour floor: aov sh_normal", dict(integrator=FLOOR, light=False, env=False)),
    ("course: two-tone ambient and background", dict(integrator=COURSE, light=False)),
    ("+ point light, diffuse (black specular)", dict(integrator=COURSE, specular=False)),
    ("+ highlight x^s (the course scene)", dict(integrator=COURSE)),
    ("+ shadow ray", dict(integrator=dict(COURSE, shadows=True))),
    ("+ falloff inverse_square", dict(integrator=dict(COURSE, shadows=True, falloff="inverse_square"))),
]
#: from the course scene, one stage changed
ALONE = [
    ("course scene without the hemisphere", dict(integrator=COURSE, env=False)),
    ("course scene, point light only, diffuse", dict(integrator=COURSE, env=False, specular=False)),
    ("course scene, falloff inverse_square", dict(integrator=dict(COURSE, falloff="inverse_square"))),
    ("course scene, Mitsuba's diffuse BSDF", dict(integrator=COURSE, bsdf_type="diffuse")),
    ("course scene, highlight fast", dict(integrator=COURSE, highlight="fast")),
]
#: what any Python integrator pays on the course scene, no shading at all
BOUNDS = [
    ("aov depth only: 2 values a sample, not a colour's 4", dict(integrator=DEPTH, light=False, env=False)),
    ("Python integrator, a constant colour on hits",
     dict(integrator={"type": "lower_bound", "stage": "hit"})),
    ("+ the BSDF's inputs (shading frame, V, L)",
     dict(integrator={"type": "lower_bound", "stage": "inputs"})),
]


def main():
    args = common.arguments(__doc__)
    mi = mitsuba_phong.init()
    lower_bound.register(mi)
    res, spp = (64, 2) if args.smoke else (512, 16)
    cases = CUMULATIVE + ALONE + BOUNDS
    # Interleaved rounds: every case is timed in each round, so slow phases of
    # the shared machine hit all alike; ratios to the floor per round. Each
    # render has its scene to itself (common.render_alone)
    ops, wall, exec_ms = [0] * len(cases), [[] for _ in cases], [[] for _ in cases]
    rounds = 3 * args.repeats  # a slow phase of the shared machine moves a 5-round median by 0.1
    for _ in range(rounds):
        for i, (_, case) in enumerate(cases):
            run = common.render_alone(mi, scene_dict(mi, res, **case), spp)
            ops[i] = run["operations"]
            wall[i].append(run["seconds"])
            exec_ms[i].append(run["kernel_ms"])
    results = []
    for i, (name, _) in enumerate(cases):
        ratios = [w / f for w, f in zip(wall[i], wall[0])]
        results.append({"stage": name, "operations": ops[i],
                        "added": ops[i] - ops[i - 1] if 0 < i < len(CUMULATIVE) else None,
                        "wall_ms": statistics.median(wall[i]) * 1e3,
                        "kernel_ms": statistics.median(exec_ms[i]),
                        "wall_over_floor": statistics.median(ratios),
                        "wall_over_floor_range": [min(ratios), max(ratios)]})
    rows = [[r["stage"], r["operations"], "—" if r["added"] is None else f"{r['added']:+d}",
             f"{r['kernel_ms']:.1f}", f"{r['wall_ms']:.1f}",
             f"{r['wall_over_floor']:.2f} ({r['wall_over_floor_range'][0]:.2f}–"
             f"{r['wall_over_floor_range'][1]:.2f})"] for r in results]
    rows.insert(len(CUMULATIVE), ["*one change from the course scene:*", "", "", "", "", ""])
    rows.insert(len(CUMULATIVE) + len(ALONE) + 1,
                ["*lower bounds, no shading (`lower_bound.py`):*", "", "", "", "", ""])
    table = (f"Render kernel budget at {res}², {spp} spp: sphere, point light, hemisphere "
             f"(medians of {rounds} interleaved rounds, each render after an untimed one)\n\n"
             + common.markdown_table(["stage", "operations", "added", "kernel ms", "render ms",
                                      "render / floor"], rows))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.barh([r["stage"] for r in results][::-1], [r["operations"] for r in results][::-1])
    ax.set_xlabel("operations in the render kernel")
    fig.tight_layout()
    common.write_results(args, "kernel_budget", {"resolution": res, "spp": spp, "results": results},
                         table, fig)


if __name__ == "__main__":
    main()
