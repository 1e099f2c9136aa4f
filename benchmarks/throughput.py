"""Throughput: the course integrator against Mitsuba's direct integrator (with
diffuse and with plastic), against the primary-visibility floor (the aov
integrator with depth only), and per frame in sweep mode. Then equal work
(issue 12): ``course`` with shadows and the inverse-square falloff against
``direct`` with one emitter sample and no BSDF sample on a sphere resting on
a plane under a point light (the images are checked equal), and ``course``
against ``direct`` + ``diffuse`` under a point light only; each pair also
with a lower bound (``lower_bound.py``) in place of ``course``: the rays
alone, and the BSDF's inputs alone: what no shading code can go below
that traces with Mitsuba and shades through its BSDF interface.

    .venv/bin/python benchmarks/throughput.py [--smoke]

Targets from the issues: course/direct <= 0.75 at 512², 16 spp; course/aov <= 1.3
(issue 12: <= 1.15); equal work: course/direct <= 0.85; point light only,
course/(direct + diffuse) <= 0.75. The renderers are timed in turn, each
with its scene to itself (see in_turn), over three times --repeats rounds.
"""

import statistics

import common
import drjit as dr
import lower_bound
import numpy as np

import mitsuba_phong

COURSE_BSDF = {"type": "course_phong", "shininess": 32.0}
LIGHT = {"type": "point", "position": [3, 4, 5], "intensity": {"type": "rgb", "value": [20, 20, 20]}}
EQUAL_WORK = {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}
SHADOWED = {"type": "course", "shadows": True, "falloff": "inverse_square"}
RAYS = {"type": "lower_bound", "stage": "rays"}
INPUTS = {"type": "lower_bound", "stage": "inputs"}


def scene_dict(mi, bsdf, res):
    return {"type": "scene", "integrator": {"type": "course"},
            "sensor": common.sensor(mi, res),
            "env": {"type": "hemisphere", "sky": [0.3, 0.36, 0.48], "ground": [0.12, 0.09, 0.06]},
            "light": {"type": "point", "position": [3, 4, 5]},
            "sphere": {"type": "sphere", "bsdf": bsdf}}


def sphere_on_plane(mi, res, shared):
    """A sphere resting on a plane under a point light, one course_phong BSDF
    for both (``shared``: the course integrator calls it directly) or one each."""
    d = {"type": "scene", "sensor": common.sensor(mi, res), "light": LIGHT,
         "sphere": {"type": "sphere", "center": [0, 0, 0], "radius": 0.8},
         "plane": {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, -0.8, 0])
                   .rotate([1, 0, 0], -90).scale(3)}}
    if shared:
        d["material"] = dict(COURSE_BSDF, id="material")
        d["sphere"]["bsdf"] = d["plane"]["bsdf"] = {"type": "ref", "id": "material"}
    else:
        d["sphere"]["bsdf"] = dict(COURSE_BSDF, specular_mode="metal", lobe="blinn_phong")
        d["plane"]["bsdf"] = dict(COURSE_BSDF, shininess=8.0)
    return d


def in_turn(mi, cases, rounds, spp):
    """Each (scene dict, integrator dict) case rendered in turn for
    ``rounds`` rounds, each render with its scene to itself
    (common.render_alone). Returns per case its {"median", "min", "max"}
    in ms and "operations" (of its largest kernel), the median of the
    per-round ratios of the first case's time to each case's, and each
    case's last image."""
    runs = [[common.render_alone(mi, scene_d, spp, integrator_d) for scene_d, integrator_d in cases]
            for _ in range(rounds)]
    times = [[r[k]["seconds"] for r in runs] for k in range(len(cases))]
    stats = [{"median": statistics.median(t) * 1e3, "min": min(t) * 1e3, "max": max(t) * 1e3,
              "operations": run["operations"]} for t, run in zip(times, runs[-1])]
    return (stats, [statistics.median(a / b for a, b in zip(times[0], t)) for t in times],
            [run["image"] for run in runs[-1]])


def equal_work(mi, args, res, spp):
    """{pair: (course ms, other ms, course / other, largest image difference
    or None, course operations, other operations)}: course against direct on
    equal work, whose images must agree, and against direct + diffuse under
    a point light only."""
    light_only = {"type": "scene", "sensor": common.sensor(mi, res), "light": LIGHT}
    one, two = sphere_on_plane(mi, res, True), sphere_on_plane(mi, res, False)
    course_lit = dict(light_only, sphere={"type": "sphere", "bsdf": COURSE_BSDF})
    diffuse_lit = dict(light_only, sphere={"type": "sphere", "bsdf": {"type": "diffuse"}})
    pairs = {
        "sphere on plane, one BSDF": [(one, SHADOWED), (one, EQUAL_WORK)],
        "sphere on plane, two BSDFs": [(two, SHADOWED), (two, EQUAL_WORK)],
        "sphere on plane, lower bound: the rays alone": [(one, RAYS), (one, EQUAL_WORK)],
        "point light only": [(course_lit, {"type": "course"}), (diffuse_lit, {"type": "direct"})],
        "point light only, lower bound: the BSDF's inputs alone": [(course_lit, INPUTS),
                                                                   (diffuse_lit, {"type": "direct"})],
    }
    results = {}
    for name, cases in pairs.items():
        # three times the rounds: the pairs' ratios are the issue's targets,
        # and a slow phase of the shared machine moves a 5-round median by 0.1
        (course, other), (_, ratio), (course_image, other_image) = in_turn(mi, cases, 3 * args.repeats, spp)
        difference = None
        if cases[0][1] is SHADOWED:
            assert np.count_nonzero(other_image) > course_image.size // 10
            # the same operations on the same float32 inputs: equal up to a few ulps
            np.testing.assert_allclose(course_image, other_image, rtol=4 * 2.0 ** -23, atol=1e-7)
            difference = float(np.abs(course_image - other_image).max())
        results[name] = (course["median"], other["median"], ratio, difference,
                         course["operations"], other["operations"])
    return results


def main():
    args = common.arguments(__doc__)
    mi = mitsuba_phong.init()
    lower_bound.register(mi)
    from mitsuba_phong.sweep import sweep

    res, spp = (64, 2) if args.smoke else (512, 16)
    course_bsdf = {"type": "course_phong", "shininess": 32.0}
    cases = [
        ("course", course_bsdf, {"type": "course"}),
        ("direct + diffuse", {"type": "diffuse"}, {"type": "direct"}),
        ("direct + plastic", {"type": "plastic"}, {"type": "direct"}),
        ("aov depth only", {"type": "diffuse"}, {"type": "aov", "aovs": "dd.y:depth"}),
        ("direct + course_phong", course_bsdf, {"type": "direct"}),
    ]
    # in turn, as the pairs below: the ratios to course are the targets
    times, ratios, _ = in_turn(mi, [(scene_dict(mi, bsdf, res), integrator) for _, bsdf, integrator in cases],
                               3 * args.repeats, spp)
    timings = {name: {**t, "course_over_this": r} for (name, _, _), t, r in zip(cases, times, ratios)}
    pairs = equal_work(mi, args, res, spp)  # before the sweep's scene is loaded (see in_turn)

    # Sweep mode: one frozen frame function, a new shininess each frame, 1 spp
    scene = mi.load_dict(scene_dict(mi, course_bsdf, res))
    frames = 8 if args.smoke else 32
    values = [float(v) for v in range(1, frames + 1)]

    def run_sweep():
        for _, image in sweep(scene, "shininess", values, spp=1):
            dr.eval(image)
        dr.sync_thread()

    sweep_time = common.timed(run_sweep, args.repeats)
    per_frame = {k: v / frames for k, v in sweep_time.items() if k != "runs"}
    # Re-tracing overhead: wall time of a whole sweep / the kernels' execution time
    overheads = []
    for _ in range(args.repeats):
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history()
        wall = common.timed(run_sweep, 1, warmup=0)["median"]
        kernels = common.kernel_seconds()
        dr.set_flag(dr.JitFlag.KernelHistory, False)
        overheads.append(wall / kernels)
    overhead = {"median": sorted(overheads)[len(overheads) // 2], "min": min(overheads),
                "max": max(overheads)}

    rows = [[name, t["operations"], f"{t['median']:.1f}", f"{t['min']:.1f}–{t['max']:.1f}",
             f"{t['course_over_this']:.2f}"] for name, t in timings.items()]
    rows.append([f"course, sweep mode, 1 spp, per frame (wall / kernel time over {frames} frames: "
                 f"{overhead['median']:.3f}, {overhead['min']:.3f}–{overhead['max']:.3f})", "",
                 f"{per_frame['median'] * 1e3:.2f}",
                 f"{per_frame['min'] * 1e3:.2f}–{per_frame['max'] * 1e3:.2f}", "—"])
    pair_rows = [[name, "`direct + diffuse`" if name.startswith("point") else "`direct`", f"{c:.1f}",
                  f"{d:.1f}", f"{ratio:.2f}", f"{ops_c} / {ops_d}", f"{difference:.1e}" if difference is not None
                  else "— (a bound)" if "bound" in name else "— (not equal work)"]
                 for name, (c, d, ratio, difference, ops_c, ops_d) in pairs.items()]
    table = (f"Throughput at {res}², {spp} spp ({3 * args.repeats} rounds, each renderer in turn "
             f"with its scene to itself: medians)\n\n"
             + common.markdown_table(["renderer", "operations", "ms", "spread (ms)",
                                      "course time / this, per round"], rows)
             + "\n\nEqual work: `course` with shadows and falloff inverse_square against `direct` "
             "(emitter_samples 1, bsdf_samples 0), images equal to float32 rounding; and the "
             "course scene under a point light only; each with a lower bound in course's place\n\n"
             + common.markdown_table(["scene", "against", "course ms", "other ms",
                                      "course (or bound) / other, per round", "operations",
                                      "max image difference"], pair_rows))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.barh([name for name in timings], [t["median"] for t in timings.values()])
    ax.set_xlabel(f"ms per frame, {res}², {spp} spp")
    fig.tight_layout()
    common.write_results(args, "throughput", {"resolution": res, "spp": spp, "timings": timings,
                                              "sweep_per_frame": per_frame,
                                              "sweep_wall_over_kernels": overhead,
                                              "equal_work": {name: dict(zip(
                                                  ("course_or_bound_ms", "other_ms", "ratio", "max_difference",
                                                           "course_or_bound_operations", "other_operations"), v))
                                                  for name, v in pairs.items()}}, table, fig)


if __name__ == "__main__":
    main()
