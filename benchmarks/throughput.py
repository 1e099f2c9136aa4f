"""Throughput: the course integrator against Mitsuba's direct integrator (with
diffuse and with plastic), against the primary-visibility floor (the aov
integrator with depth only), and per frame in sweep mode.

    .venv/bin/python benchmarks/throughput.py [--smoke]

Targets from the issue: course/direct <= 0.75 at 512², 16 spp; course/aov <= 1.3.
"""

import common
import drjit as dr

import mitsuba_phong


def scene_dict(mi, bsdf, res):
    return {"type": "scene", "integrator": {"type": "course"},
            "sensor": common.sensor(mi, res),
            "env": {"type": "hemisphere", "sky": [0.3, 0.36, 0.48], "ground": [0.12, 0.09, 0.06]},
            "light": {"type": "point", "position": [3, 4, 5]},
            "sphere": {"type": "sphere", "bsdf": bsdf}}


def main():
    args = common.arguments(__doc__)
    mi = mitsuba_phong.init()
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
    timings = {}
    for name, bsdf, integrator in cases:
        scene = mi.load_dict(scene_dict(mi, bsdf, res))
        integ = mi.load_dict(integrator)

        def frame():
            dr.eval(mi.render(scene, integrator=integ, spp=spp))
            dr.sync_thread()

        timings[name] = common.timed(frame, args.repeats)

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
        kernels = sum(k.get("execution_time", 0.0) for k in dr.kernel_history()) / 1e3
        dr.set_flag(dr.JitFlag.KernelHistory, False)
        overheads.append(wall / kernels)
    overhead = {"median": sorted(overheads)[len(overheads) // 2], "min": min(overheads),
                "max": max(overheads)}

    course = timings["course"]["median"]
    rows = [[name, f"{t['median'] * 1e3:.1f}", f"{t['min'] * 1e3:.1f}–{t['max'] * 1e3:.1f}",
             f"{course / t['median']:.2f}"] for name, t in timings.items()]
    rows.append([f"course, sweep mode, 1 spp, per frame (wall / kernel time over {frames} frames: "
                 f"{overhead['median']:.3f}, {overhead['min']:.3f}–{overhead['max']:.3f})",
                 f"{per_frame['median'] * 1e3:.2f}",
                 f"{per_frame['min'] * 1e3:.2f}–{per_frame['max'] * 1e3:.2f}", "—"])
    table = (f"Throughput at {res}², {spp} spp (median of {args.repeats} after a warm-up)\n\n"
             + common.markdown_table(["renderer", "ms", "spread (ms)", "course time / this"], rows))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.barh([name for name in timings], [t["median"] * 1e3 for t in timings.values()])
    ax.set_xlabel(f"ms per frame, {res}², {spp} spp")
    fig.tight_layout()
    common.write_results(args, "throughput", {"resolution": res, "spp": spp, "timings": timings,
                                              "sweep_per_frame": per_frame,
                                              "sweep_wall_over_kernels": overhead}, table, fig)


if __name__ == "__main__":
    main()
