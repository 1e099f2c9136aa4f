"""Thread scaling: the throughput scene (sphere, point light, hemisphere,
512², 16 spp, the course integrator) rendered with drjit's thread pool at
1, 2, … threads (up to the machine's cores, at least 2): the speed-up over
one thread of a plain ``mi.render`` (which traces the integrator's Python
code each frame, on one thread), of a ``dr.freeze`` render (replayed: no
tracing, as in a sweep) and of the kernels alone (drjit's kernel history).
Target from the issue: two threads >= 1.8× one thread.

    .venv/bin/python benchmarks/scaling.py [--smoke]
"""

import os
import statistics
import time

import common
import drjit as dr
from throughput import scene_dict

import mitsuba_phong
from mitsuba_phong.frozen import FrozenRenderer


def main():
    args = common.arguments(__doc__)
    mi = mitsuba_phong.init()
    res, spp = (64, 2) if args.smoke else (512, 16)
    scene = mi.load_dict(scene_dict(mi, {"type": "course_phong", "shininess": 32.0}, res))
    counts = list(range(1, max(2, os.cpu_count() or 1) + 1))
    default = dr.thread_count()

    def plain():
        return mi.render(scene, spp=spp)

    # One frozen function per count, and no plain render between its replays:
    # a replay after a thread-count change and a plain render of the same
    # scene crashed drjit 1.5 (segmentation fault)
    frozen = {n: FrozenRenderer() for n in counts}

    def frame(render):
        """(wall s, Σ kernel s) of one evaluated frame."""
        dr.kernel_history()
        start = time.perf_counter()
        dr.eval(render())
        dr.sync_thread()
        wall = time.perf_counter() - start
        return wall, common.kernel_seconds()

    runs = {(name, n): [] for name in ("plain", "frozen") for n in counts}
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        for name in ("plain", "frozen"):
            for n in counts:  # warm-up: compile, record, size each pool
                dr.set_thread_count(n)
                for _ in range(2):
                    frame(plain if name == "plain" else lambda: frozen[n](scene, spp))
            # rounds over all counts, so that a noisy neighbour hits each alike
            for _ in range(args.repeats):
                for n in counts:
                    dr.set_thread_count(n)
                    runs[name, n].append(frame(plain if name == "plain" else lambda: frozen[n](scene, spp)))
    finally:
        dr.set_thread_count(default)
        dr.set_flag(dr.JitFlag.KernelHistory, False)

    def median(name, n, which):
        return statistics.median(r[which] for r in runs[name, n])

    results = [{"threads": n, "plain_ms": median("plain", n, 0) * 1e3, "frozen_ms": median("frozen", n, 0) * 1e3,
                "kernel_ms": median("frozen", n, 1) * 1e3,
                "plain_speedup": median("plain", 1, 0) / median("plain", n, 0),
                "frozen_speedup": median("frozen", 1, 0) / median("frozen", n, 0),
                "kernel_speedup": median("frozen", 1, 1) / median("frozen", n, 1)} for n in counts]
    rows = [[r["threads"], f"{r['plain_ms']:.1f}", f"{r['plain_speedup']:.2f}", f"{r['frozen_ms']:.1f}",
             f"**{r['frozen_speedup']:.2f}**", f"{r['kernel_ms']:.1f}", f"{r['kernel_speedup']:.2f}"]
            for r in results]
    table = (f"`course` on the throughput scene, {res}², {spp} spp, by `dr.set_thread_count` "
             f"(ms: median of {args.repeats}, rounds over all counts; speed-up vs 1 thread)\n\n"
             + common.markdown_table(["threads", "mi.render ms", "speed-up", "frozen ms", "speed-up",
                                      "Σ kernel ms", "speed-up"], rows))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    for which in ("plain", "frozen", "kernel"):
        ax.plot(counts, [r[f"{which}_speedup"] for r in results], "o-", label=which)
    ax.plot(counts, counts, "k:", lw=0.8, label="linear")
    ax.set_xlabel("threads")
    ax.set_ylabel("speed-up vs 1 thread")
    ax.set_xticks(counts)
    ax.legend(fontsize=8)
    fig.tight_layout()
    common.write_results(args, "scaling", {"resolution": res, "spp": spp, "results": results}, table, fig)


if __name__ == "__main__":
    main()
