"""What accuracy costs in time: RMSE against wall time, on one log-log chart.

(a) Antialiasing: the course integrator at 1…256 spp around a sphere's
    silhouette, against a 4096-spp reference.
(b) Ambient: the analytic two-tone ambient (no rays) against Monte Carlo
    ambient occlusion (ambient_samples = 1…1024 rays) on a sphere resting on a
    plane, both against a converged path-traced reference at the pixel
    centres (path, max_depth 2: the occluded environment light itself).
(c) Precision: the float32 render against the float64 closed form
    (tests/reference.py) at the pixel centres.

    .venv/bin/python benchmarks/accuracy.py [--smoke]
"""


import common
import drjit as dr
import numpy as np

import mitsuba_phong

import reference as ref

SCENES = common.HERE.parent / "scenes"


def timed_render(fn, repeats):
    image = fn()  # compile, and the image
    t = common.timed(lambda: (dr.eval(fn()), dr.sync_thread()), repeats, warmup=0)
    return np.array(image, dtype=np.float64), t["median"]


def rmse(a, b, mask=None):
    d = (a - b) ** 2
    return float(np.sqrt(np.mean(d[mask] if mask is not None else d)))


def main():
    args = common.arguments(__doc__)
    mi = mitsuba_phong.init()
    from mitsuba_phong.rendering import render

    res = 32 if args.smoke else 128
    series = {}

    # (a) antialiasing around the silhouette
    scene = mi.load_file(str(SCENES / "sphere.xml"), res=str(res))
    reference_aa = np.array(render(scene, spp=256 if args.smoke else 4096, seed=7), dtype=np.float64)
    o, d = ref.pixel_centre_rays([0, 0.6, 4.5], [0, 0, 0], [0, 1, 0], 35, res, res)
    _, hit, *_ = ref.intersect_sphere(o, d, [0, 0, 0], 1.0)
    edge = ref.silhouette_band(hit, 1) & ~ref.silhouette_band(np.ones_like(hit), 1)
    series["antialiasing"] = []
    for spp in [1, 4, 16] if args.smoke else [1, 2, 4, 8, 16, 32, 64, 128, 256]:
        image, seconds = timed_render(lambda: render(scene, spp=spp, seed=1), args.repeats)
        series["antialiasing"].append({"spp": spp, "seconds": seconds,
                                       "rmse": rmse(image, reference_aa, edge)})

    # (b) analytic ambient against Monte Carlo ambient occlusion, at pixel centres
    scene = mi.load_file(str(SCENES / "sphere_on_plane.xml"), res=str(res))
    path = mi.load_dict({"type": "path", "max_depth": 2})
    runs = 16 if args.smoke else 4096  # its noise: ~7e-2/sqrt(runs), 1.1e-3 at 4096
    reference_ao = sum(np.array(render(scene, pixel_centers=True, seed=1000 + k, integrator=path),
                                dtype=np.float64) for k in range(runs)) / runs
    series["ambient occlusion"] = []
    for n in [0] + ([1, 16] if args.smoke else [1, 4, 16, 64, 256, 1024]):
        integrator = mi.load_dict({"type": "course", "ambient_samples": n})
        image, seconds = timed_render(
            lambda: render(scene, pixel_centers=True, seed=3, integrator=integrator), args.repeats)
        series["ambient occlusion"].append({"rays": n, "seconds": seconds,
                                            "rmse": rmse(image, reference_ao)})

    # (c) float32 against the float64 closed form at pixel centres
    scene = mi.load_file(str(SCENES / "sphere.xml"), res=str(res))
    image, seconds = timed_render(lambda: render(scene, pixel_centers=True), args.repeats)
    _, hit, p, N, _ = ref.intersect_sphere(o, d, [0, 0, 0], 1.0)
    material = ref.Material(tex=np.array([0.75, 0.22, 0.12]), spec=np.full(3, 0.6), shininess=32)
    exact = ref.shade(p, N, np.array([0, 0.6, 4.5]), material, [([3, 4, 5], [1, 1, 1])],
                      sky=[0.30, 0.36, 0.48], ground=[0.12, 0.09, 0.06])
    interior = hit & ~ref.silhouette_band(hit)
    series["float32 vs float64"] = [{"seconds": seconds, "rmse": rmse(image, exact, interior)}]

    rows = [["antialiasing", f"{r['spp']} spp", f"{r['seconds'] * 1e3:.1f}", f"{r['rmse']:.2e}"]
            for r in series["antialiasing"]]
    rows += [["ambient", "analytic" if r["rays"] == 0 else f"{r['rays']} AO rays",
              f"{r['seconds'] * 1e3:.1f}", f"{r['rmse']:.2e}"] for r in series["ambient occlusion"]]
    rows += [["precision", "float32 render", f"{r['seconds'] * 1e3:.1f}", f"{r['rmse']:.2e}"]
             for r in series["float32 vs float64"]]
    table = (f"RMSE against a converged reference and median wall time, {res}² "
             f"(antialiasing: silhouette pixels only; precision: interior pixels)\n\n"
             + common.markdown_table(["what", "setting", "ms", "RMSE"], rows))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for name, marker in [("antialiasing", "o-"), ("ambient occlusion", "s-"), ("float32 vs float64", "^")]:
        ax.plot([r["seconds"] * 1e3 for r in series[name]], [r["rmse"] for r in series[name]], marker,
                label=name)
    analytic = series["ambient occlusion"][0]
    ax.annotate("analytic ambient (no rays)", (analytic["seconds"] * 1e3, analytic["rmse"]), fontsize=8)
    common.log_axes(ax, "wall time per frame (ms)", "RMSE")
    fig.tight_layout()
    common.write_results(args, "accuracy", {"resolution": res, "series": series}, table, fig)


if __name__ == "__main__":
    main()
