"""Sweeps: for each kind of parameter (shininess, diffuse colour, specular
colour through black, light position, camera orbit), a sweep of the bundled
sphere, 1 spp: wall time / Σ kernel execution time (drjit's kernel history),
ms per frame, and whether it replayed (the integrator's Python code traced
only while recording). Target from the issue: wall / Σ kernel <= 1.1 each.

    .venv/bin/python benchmarks/sweeps.py [--smoke]
"""

import math
import statistics
import time

import common
import drjit as dr

import mitsuba_phong


def kinds(mi, frames):
    """(label, sweep parameter, values) for each kind."""
    angles = [2 * math.pi * i / frames for i in range(frames)]
    half = frames // 2
    return [
        ("shininess", "shininess", [2.0 ** (10 * i / frames) for i in range(frames)]),
        ("diffuse colour", "diffuse_reflectance", [[i / frames, 0.3, 1 - i / frames] for i in range(frames)]),
        # exactly black in the middle frame (the sweep keeps the highlight's code)
        ("specular colour through black", "specular_reflectance",
         [0.8 * abs(i - half) / half for i in range(frames)]),
        ("light position", "light.position", [[5 * math.cos(a), 4.0, 5 * math.sin(a)] for a in angles]),
        ("camera orbit", "camera.to_world", [mi.ScalarTransform4f().look_at(
            origin=[4.5 * math.sin(a), 0.6, 4.5 * math.cos(a)], target=[0, 0, 0], up=[0, 1, 0])
            for a in angles]),
    ]


def main():
    args = common.arguments(__doc__)
    mi = mitsuba_phong.init()
    from mitsuba_phong.plugins import course
    from mitsuba_phong.sweep import sweep

    res, frames = (64, 8) if args.smoke else (512, 32)
    scene = mi.load_file(mitsuba_phong.scene_path("sphere"), res=str(res), spp="1")
    # the integrator's Python code runs only when a frozen render records
    traced = []
    trace = course.CourseIntegrator.trace
    course.CourseIntegrator.trace = lambda self, *a: traced.append(1) or trace(self, *a)

    def run(name, values):
        """(wall s, Σ kernel s, traces) of one whole sweep, each frame evaluated."""
        dr.kernel_history()
        del traced[:]
        start = time.perf_counter()
        for _, image in sweep(scene, name, values):
            dr.eval(image)
        wall = time.perf_counter() - start
        kernels = common.kernel_seconds()
        return wall, kernels, len(traced)

    results = []
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    for label, name, values in kinds(mi, frames):
        run(name, values)  # warm-up: compiles, fills the kernel cache
        runs = [run(name, values) for _ in range(args.repeats)]
        ratios = [wall / kernels for wall, kernels, _ in runs]
        results.append({"kind": label, "parameter": name, "frames": frames,
                        "ratio": statistics.median(ratios), "ratio_min": min(ratios), "ratio_max": max(ratios),
                        "ms_per_frame": statistics.median(wall for wall, _, _ in runs) / frames * 1e3,
                        "traces_per_sweep": max(t for _, _, t in runs)})
    dr.set_flag(dr.JitFlag.KernelHistory, False)

    rows = [[r["kind"], f"**{r['ratio']:.3f}** ({r['ratio_min']:.3f}–{r['ratio_max']:.3f})",
             f"{r['ms_per_frame']:.2f}", f"yes ({r['traces_per_sweep']} traces in {frames} frames)"
             if r["traces_per_sweep"] < frames else "no"] for r in results]
    table = (f"Sweeps of the bundled sphere, {frames} frames at {res}², 1 spp, each sweep one "
             f"`sweep()` call (recording included), median of {args.repeats}\n\n"
             + common.markdown_table(["kind", "wall / Σ kernel", "ms per frame", "frozen"], rows))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(6, 2.8))
    ax.barh([r["kind"] for r in results], [r["ratio"] for r in results])
    ax.axvline(1.1, color="k", ls=":", lw=0.8)
    ax.set_xlabel("wall time / Σ kernel execution time")
    fig.tight_layout()
    common.write_results(args, "sweeps", {"resolution": res, "frames": frames, "results": results}, table, fig)


if __name__ == "__main__":
    main()
