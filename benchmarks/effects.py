"""Only the effects a scene calls for: the course integrator's render kernel
for every combination of five terms (shadows, texture, highlight, point
light, ambient), with drjit's kernel history: operation count and execution
time of the render kernel.

    .venv/bin/python benchmarks/effects.py [--smoke]
"""

import itertools
import statistics

import common
import drjit as dr

import mitsuba_phong

TERMS = ["shadows", "texture", "highlight", "point light", "ambient"]


def scene_dict(mi, on, res):
    bsdf = {"type": "course_phong", "shininess": 32.0,
            "specular_reflectance": {"type": "rgb", "value": [0.6, 0.6, 0.6] if on["highlight"] else [0, 0, 0]}}
    if on["texture"]:
        bsdf["diffuse_reflectance"] = {"type": "checkerboard", "to_uv": mi.ScalarTransform4f().scale([8, 8, 1])}
    d = {"type": "scene", "integrator": {"type": "course", "shadows": on["shadows"]},
         "sensor": common.sensor(mi, res),
         "sphere": {"type": "sphere", "bsdf": bsdf}}
    if on["point light"]:
        d["light"] = {"type": "point", "position": [3, 4, 5]}
    if on["ambient"]:
        d["env"] = {"type": "hemisphere", "sky": [0.3, 0.36, 0.48], "ground": [0.12, 0.09, 0.06]}
    return d


def main():
    args = common.arguments(__doc__)
    mi = mitsuba_phong.init()
    res, spp = (64, 2) if args.smoke else (512, 16)
    results = []
    for flags in itertools.product([True, False], repeat=len(TERMS)):
        on = dict(zip(TERMS, flags))
        scene = mi.load_dict(scene_dict(mi, on, res))
        mi.render(scene, spp=spp)  # compile
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        ops, times = 0, []
        for _ in range(args.repeats):
            dr.kernel_history()
            dr.eval(mi.render(scene, spp=spp))
            kernel = max(dr.kernel_history(), key=lambda k: k.get("operation_count", 0))
            ops = kernel["operation_count"]
            times.append(kernel["execution_time"])
        dr.set_flag(dr.JitFlag.KernelHistory, False)
        results.append({"terms": [t for t in TERMS if on[t]], "operations": ops,
                        "ms": statistics.median(times), "ms_min": min(times), "ms_max": max(times)})
    results.sort(key=lambda r: -r["operations"])
    rows = [[", ".join(r["terms"]) or "(none)", r["operations"], f"{r['ms']:.2f}"] for r in results]
    table = (f"Render kernel of the course integrator for each combination of terms, {res}², {spp} spp "
             f"(execution time: median of {args.repeats})\n\n"
             + common.markdown_table(["terms in the scene", "operations", "kernel ms"], rows))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.scatter([r["operations"] for r in results], [r["ms"] for r in results])
    ax.set_xlabel("operations in the render kernel")
    ax.set_ylabel("kernel execution (ms)")
    fig.tight_layout()
    common.write_results(args, "effects", {"resolution": res, "spp": spp, "results": results}, table, fig)


if __name__ == "__main__":
    main()
