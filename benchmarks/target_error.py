"""Can a render to a target error be fooled? mitsuba_phong.rendering's
render_to_error (uniform, and adaptive where the film allows) on hard scenes
of this script's own, for several targets E and seeds, its verdict against
the true error: the distance to a converged reference (two independent
halves, whose own estimated error is taken out: the squares add).

The scenes (32², built-in Mitsuba plugins, each with another filter):
sparks (three emitting spheres covering 5–10% of a pixel, radiance 30, on
a dim wall: sub-pixel sparks, box filter), hdr (a radiance-50 panel beside a
0.05 wall: HDR contrast, gaussian), border (a bright square cut by the
image's top and left edges, lanczos), path (a closed diffuse box lit by a
small panel, path traced, tent), and edges under mitchell and catmullrom
(a checkered pair of panels). For each scene: how often the true error
exceeds E and 1.2·E among the runs the lab vouched for, the largest
true/E among them, how often it said it could not vouch, and over all
runs how often the true error exceeded 2·E without a word. A time cap
(``max_spp``) keeps each run short.

    .venv/bin/python benchmarks/target_error.py [--smoke]
"""

import math
import time

import common
import numpy as np

import mitsuba_phong

RES = 32


def camera(mi, res, rfilter, sampler="multijitter"):
    return {"type": "perspective", "fov": 40,
            "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 4], target=[0, 0, 0], up=[0, 1, 0]),
            "film": {"type": "hdrfilm", "width": res, "height": res, "pixel_format": "rgb",
                     "rfilter": {"type": rfilter}},
            "sampler": {"type": sampler, "sample_count": 4}}


def panel(mi, x, y, size, radiance=None, reflectance=0.5, z=0.0):
    shape = {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([x, y, z]).scale(size),
             "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": reflectance}}}
    if radiance is not None:
        shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": radiance}}
    return shape


def scenes(mi, res):
    """name -> (scene dict, targets, whether adaptive applies)."""
    # a pixel is 2·4·tan(20°)/res = 0.091 units wide at the wall (res 32)
    pixel = 8 * math.tan(math.radians(20)) / res
    sparks = {"type": "scene", "integrator": {"type": "direct"}, "sensor": camera(mi, res, "box"),
              "wall": panel(mi, 0, 0, 3, reflectance=0.2, z=-0.5),
              "light": {"type": "constant", "radiance": {"type": "rgb", "value": 0.3}}}
    for i, (x, y, cover) in enumerate([(-0.7, 0.3, 0.10), (0.4, -0.5, 0.07), (0.9, 0.8, 0.05)]):
        sparks[f"spark{i}"] = {"type": "sphere", "center": [x * 1.0, y, 0],
                               "radius": pixel * math.sqrt(cover / math.pi),
                               "emitter": {"type": "area", "radiance": {"type": "rgb", "value": 30}}}
    hdr = {"type": "scene", "integrator": {"type": "direct"}, "sensor": camera(mi, res, "gaussian"),
           "wall": panel(mi, 0, 0, 3, reflectance=0.05, z=-0.5),
           "window": panel(mi, 0.3, 0.1, 0.45, radiance=50),
           "light": {"type": "constant", "radiance": {"type": "rgb", "value": 1.0}}}
    border = {"type": "scene", "integrator": {"type": "direct"}, "sensor": camera(mi, res, "lanczos"),
              "square": panel(mi, -1.3, 1.3, 0.8, radiance=5), "wall": panel(mi, 0, 0, 3, z=-0.5),
              "light": {"type": "constant", "radiance": {"type": "rgb", "value": 0.5}}}
    t = mi.ScalarTransform4f
    box = {"type": "scene", "integrator": {"type": "path", "max_depth": 4},
           "sensor": camera(mi, res, "tent", sampler="independent"),
           "back": panel(mi, 0, 0, 1.5, z=-1.5), "lamp": {"type": "rectangle", "to_world": t().translate(
               [0, 1.45, 0]).rotate([1, 0, 0], 90).scale(0.3), "emitter": {"type": "area", "radiance": {
                   "type": "rgb", "value": 15}}}}
    for name, rot in {"floor": ([1, 0, 0], -90, [0, -1.5, 0]), "ceiling": ([1, 0, 0], 90, [0, 1.5, 0]),
                      "left": ([0, 1, 0], 90, [-1.5, 0, 0]), "right": ([0, 1, 0], -90, [1.5, 0, 0])}.items():
        box[name] = {"type": "rectangle", "to_world": t().translate(rot[2]).rotate(rot[0], rot[1]).scale(1.5),
                     "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.6}}}
    box["ball"] = {"type": "sphere", "center": [0.3, -0.9, -0.5], "radius": 0.6, "bsdf": {"type": "diffuse"}}
    found = {"sparks": (sparks, (0.04, 0.02, 0.01), True), "hdr": (hdr, (0.2, 0.1, 0.05), False),
             "border": (border, (0.04, 0.02, 0.01), False), "path": (box, (0.04, 0.02, 0.01), False)}
    for rfilter in ("mitchell", "catmullrom"):
        edges = {"type": "scene", "integrator": {"type": "direct"}, "sensor": camera(mi, res, rfilter),
                 "a": panel(mi, -0.5, 0.5, 0.5, radiance=2), "b": panel(mi, 0.5, -0.5, 0.5, radiance=2),
                 "wall": panel(mi, 0, 0, 3, z=-0.5),
                 "light": {"type": "constant", "radiance": {"type": "rgb", "value": 0.3}}}
        found[f"edges ({rfilter})"] = (edges, (0.02, 0.01, 0.005), False)
    return found


def main():
    args = common.arguments(__doc__)
    mi = mitsuba_phong.init()
    from mitsuba_phong import error, rendering

    res, seeds, reference_spp = (16, 2, 1024) if args.smoke else (RES, 10, 16384)
    max_spp = 1024 if args.smoke else 8192
    runs, rows = [], []
    chosen = list(scenes(mi, res).items())
    for name, (description, targets, adaptive_too) in chosen[:2] if args.smoke else chosen:
        scene = mi.load_dict(description)
        film = scene.sensors()[0].film()
        halves = [error.colour_channels(rendering.render(scene, spp=reference_spp // 2, seed=s), film)
                  for s in (1001, 1002)]
        converged, noise = (halves[0] + halves[1]) / 2, error.estimated_error(*halves)
        for method in ("uniform", "adaptive") if adaptive_too else ("uniform",):
            for goal in targets[:1] if args.smoke else targets:
                found = []
                for seed in range(seeds):
                    start = time.perf_counter()
                    estimate = rendering.render_to_error(scene, goal, seed=seed, adaptive=method == "adaptive",
                                                      max_spp=max_spp)
                    measured = error.rms_error(error.colour_channels(estimate.image, film), converged)
                    true = math.sqrt(max(measured ** 2 - noise ** 2, 0.0))
                    found.append({"scene": name, "method": method, "target": goal, "seed": seed,
                                  "estimate": estimate.error, "bound": estimate.bound, "true": true,
                                  "vouched": estimate.vouched, "why": estimate.why, "spp": estimate.spp,
                                  "rounds": estimate.rounds, "seconds": time.perf_counter() - start,
                                  "reference_error": noise})
                runs += found
        mine = [r for r in runs if r["scene"] == name]
        for method in sorted({r["method"] for r in mine}, reverse=True):
            rows.append(row(name, method, [r for r in mine if r["method"] == method], noise))
    vouched = [r for r in runs if r["vouched"]]
    ratios = np.array([r["true"] / r["target"] for r in vouched]) if vouched else np.zeros(1)
    words = (f"{len(runs)} runs, {len(vouched)} vouched for: true > E in {np.mean(ratios > 1):.0%}, "
             f"> 1.2·E in {np.mean(ratios > 1.2):.1%}, largest true/E {ratios.max():.2f}; "
             f"true > 2·E without a word in {sum(r['true'] > 2 * r['target'] and r['vouched'] for r in runs)}")
    table = (f"Renders to a target error on this script's hard scenes at {res}², {seeds} seeds × "
             f"{1 if args.smoke else 3} targets a scene and method, at most {max_spp} spp a run, against "
             f"references of {reference_spp} spp (their own error taken out). Columns over the runs the lab "
             f"vouched for: how often the true RMS error exceeded E and 1.2·E, the largest true/E; then the "
             f"runs it said it could not vouch for, and over all runs true > 2·E with no word. {words}.\n\n"
             + common.markdown_table(["scene", "method", "runs", "vouched", "true > E", "true > 1.2·E",
                                      "max true/E", "cannot vouch", "> 2·E silent", "median spp", "median ms",
                                      "reference error"], rows))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for name in dict(chosen):
        mine = [r for r in runs if r["scene"] == name]
        if mine:
            ax.plot([r["true"] / r["target"] for r in mine], [r["spp"] for r in mine],
                    "o", ms=3, label=name, alpha=0.7)
    ax.axvline(1.2, color="k", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("true RMS error / target")
    ax.set_ylabel("samples per pixel")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1))
    fig.tight_layout()
    common.write_results(args, "target_error", {"resolution": res, "max_spp": max_spp, "runs": runs}, table, fig)


def row(name, method, runs, noise):
    vouched = [r for r in runs if r["vouched"]]
    ratios = np.array([r["true"] / r["target"] for r in vouched])
    silent = sum(r["vouched"] and r["true"] > 2 * r["target"] for r in runs)
    share = (lambda mask: f"{np.mean(mask):.0%}") if vouched else (lambda mask: "—")
    return [name, method, len(runs), len(vouched), share(ratios > 1), share(ratios > 1.2),
            f"{ratios.max():.2f}" if vouched else "—", len(runs) - len(vouched), silent,
            f"{np.median([r['spp'] for r in runs]):.0f}",
            f"{np.median([r['seconds'] for r in runs]) * 1e3:.0f}", f"{noise:.1e}"]


if __name__ == "__main__":
    main()
