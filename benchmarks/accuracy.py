"""What accuracy costs in time, on the bundled scenes: `mitsuba-phong
accuracy`'s study (mitsuba_phong.accuracy) of each, and the headline figure:
on the sphere's silhouette (the pixels within one pixel of its edge) at
512², the time to an RMS error of 1e-2 with the default sampler
(multijitter) against the independent sampler (the default before it), each
interpolated log-log between the sample counts around it.

    .venv/bin/python benchmarks/accuracy.py [--smoke]
"""

import math
import sys

import common
import numpy as np

import mitsuba_phong

import reference as ref

SCENES = ["sphere", "shininess", "metal_vs_plastic", "plane", "textured", "ambient", "sphere_on_plane"]
TARGET = 1e-2


def time_to(points, target):
    """Seconds to reach RMS error ``target`` along one sampler's points
    (sorted by samples), interpolated log-log; None if none reaches it."""
    for before, after in zip([None] + points, points):
        if after.error <= target:
            if before is None or before.error <= after.error:
                return after.seconds
            t = math.log(before.error / target) / math.log(before.error / after.error)
            return math.exp((1 - t) * math.log(before.seconds) + t * math.log(after.seconds))
    return None


def silhouette(res):
    """The sphere scene's silhouette band at res², from the float64 closed form."""
    o, d = ref.pixel_centre_rays([0, 0.6, 4.5], [0, 0, 0], [0, 1, 0], 35, res, res)
    _, hit, *_ = ref.intersect_sphere(o, d, [0, 0, 0], 1.0)
    return ref.silhouette_band(hit, 1) & ~ref.silhouette_band(np.ones_like(hit), 1)  # not the image's edge


def main():
    args = common.arguments(__doc__)
    mitsuba_phong.init()
    from mitsuba_phong import accuracy

    res, edge_res = (16, 32) if args.smoke else (128, 512)
    sizes = {"counts": (1, 2, 4), "seeds": 1, "repeats": 1, "reference_spp": 64} if args.smoke else \
        {"counts": (1, 2, 4, 8, 16, 32, 64), "seeds": 3, "repeats": args.repeats, "reference_spp": 4096}
    scenes, rows = {}, []
    for name in SCENES[:2] if args.smoke else SCENES:
        study = accuracy.Study(name, {"res": str(res)}, progress=lambda what: print(f"{name}: {what}", file=sys.stderr),
                               **sizes)
        points = study.run()
        markdown, data, _ = accuracy.report(study, points)
        scenes[name] = {**data, "summary": accuracy.summary(points)}
        rows += [[name, line] for line in accuracy.summary(points)]

    # ---------------------------------------------------------------- the silhouette at 512²
    study = accuracy.Study("sphere", {"res": str(edge_res)}, mask=silhouette(edge_res), knobs=["samples"],
                           progress=lambda what: print(f"silhouette: {what}", file=sys.stderr),
                           **{**sizes, "reference_spp": 64 if args.smoke else 2048})
    edge = study.run()
    by_sampler = {}
    for p in edge:
        by_sampler.setdefault(p.setting["sampler"], []).append(p)
    times = {name: time_to(sorted(mine, key=lambda p: p.setting["spp"]), TARGET)
             for name, mine in by_sampler.items()}
    old, new = times.get("independent"), times.get("multijitter")
    ratio = old / new if old and new else None
    headline = (f"silhouette of the sphere at {edge_res}², RMS error {TARGET:g}: multijitter "
                + (f"{new * 1e3:.0f} ms, independent {old * 1e3:.0f} ms: {ratio:.2f}× less time"
                   if ratio else "or independent did not reach it"))
    table = (f"The cheapest settings for each RMS error on each bundled scene at {res}² "
             f"(`mitsuba-phong accuracy SCENE`; every point in results/accuracy.json)\n\n"
             + common.markdown_table(["scene", "cheapest"], rows)
             + f"\n\nTime to RMS error {TARGET:g} on the {headline.split(',')[0]} (log-log interpolated):\n\n"
             + common.markdown_table(["sampler", "ms"], [[n, "—" if t is None else f"{t * 1e3:.1f}"]
                                                        for n, t in times.items()])
             + f"\n\n{headline}")
    plt = common.pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    sphere = scenes["sphere"]["points"]
    points = [accuracy.Point(**{k: v for k, v in p.items() if k != "pareto"}) for p in sphere]
    accuracy.plot(axes[0], points, {id(p) for p, q in zip(points, sphere) if q["pareto"]})
    axes[0].set_title(f"sphere, {res}², every knob", fontsize=9)
    accuracy.plot(axes[1], edge, {id(p) for p in accuracy.pareto(edge)})
    axes[1].axhline(TARGET, color="grey", lw=0.5)
    axes[1].set_title(f"sphere's silhouette, {edge_res}²: samplers × samples", fontsize=9)
    fig.tight_layout()
    common.write_results(args, "accuracy", {"resolution": res, "scenes": scenes,
                                            "silhouette": {"resolution": edge_res, "target": TARGET,
                                                           "seconds_to_target": times, "ratio": ratio}},
                         table, fig)


if __name__ == "__main__":
    main()
