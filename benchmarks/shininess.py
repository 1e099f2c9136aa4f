"""Shininess: s = 1, 2, 4, …, 4096.

(a) Time per frame of the course integrator (should be flat: s is a kernel
    input, x^s costs the same for every s).
(b) Monte Carlo: Mitsuba's path integrator on a glossy sphere (energy
    normalization, so the highlight keeps its energy as it sharpens) under the
    hemisphere emitter, RMSE against a converged reference, at a fixed sample
    count and at a fixed time, for cosine-only sampling and for the lobe
    mixture.

    .venv/bin/python benchmarks/shininess.py [--smoke]
"""

import common
import drjit as dr
import numpy as np

import mitsuba_phong


def sphere_scene(mi, s, sampling, res, integrator):
    return mi.load_dict({
        "type": "scene", "integrator": integrator,
        "sensor": common.sensor(mi, res, fov=30),
        "env": {"type": "hemisphere", "sky": [1.0, 0.95, 0.9], "ground": [0.05, 0.05, 0.08]},
        "light": {"type": "point", "position": [3, 4, 5]},
        "sphere": {"type": "sphere", "bsdf": {
            "type": "course_phong", "shininess": float(s), "normalization": "energy",
            "sampling": sampling, "diffuse_reflectance": {"type": "rgb", "value": [0.2, 0.2, 0.25]},
            "specular_reflectance": {"type": "rgb", "value": [0.7, 0.7, 0.7]}}}})


def course_times(mi, exponents, res, repeats):
    """(a) {s: timing} of the course integrator at 16 spp: one scene,
    shininess through traverse/update. The scene is gone when this returns:
    path's virtual BSDF calls in (b) would carry its BSDF too."""
    scene = sphere_scene(mi, 1, "mixture", res, {"type": "course"})
    params = mi.traverse(scene)
    frame_times = {}
    for s in exponents:
        params["sphere.bsdf.shininess"] = float(s)
        params.update()
        frame_times[s] = common.timed(lambda: (dr.eval(mi.render(scene, spp=16)), dr.sync_thread()), repeats)
    return frame_times


def main():
    args = common.arguments(__doc__)
    mi = mitsuba_phong.init()
    exponents = [2 ** k for k in range(0, 13, 4 if args.smoke else 1)]
    res_time, res_mc = (64, 16) if args.smoke else (512, 64)
    spp, ref_spp = (4, 64) if args.smoke else (16, 4096)
    path = {"type": "path", "max_depth": 2}

    frame_times = course_times(mi, exponents, res_time, args.repeats)

    # (b) Monte Carlo error of path tracing, cosine against mixture sampling
    mc = {}
    for s in exponents:
        reference = np.array(mi.render(sphere_scene(mi, s, "mixture", res_mc, path), spp=ref_spp, seed=99))
        mc[s] = {}
        for sampling in ["cosine", "mixture"]:
            scene_s = sphere_scene(mi, s, sampling, res_mc, path)
            image = np.array(mi.render(scene_s, spp=spp, seed=1))
            cost = common.timed(lambda: (dr.eval(mi.render(scene_s, spp=spp, seed=1)), dr.sync_thread()),
                                args.repeats)
            per_spp = cost["median"] / spp
            mc[s][sampling] = {"rmse_fixed_spp": float(np.sqrt(np.mean((image - reference) ** 2))),
                               "seconds_per_spp": per_spp}
        # fixed time: both get the time the mixture takes for `spp` samples
        budget = mc[s]["mixture"]["seconds_per_spp"] * spp
        for sampling in ["cosine", "mixture"]:
            n = max(1, int(round(budget / mc[s][sampling]["seconds_per_spp"])))
            image = np.array(mi.render(sphere_scene(mi, s, sampling, res_mc, path), spp=n, seed=2))
            mc[s][sampling]["rmse_fixed_time"] = float(np.sqrt(np.mean((image - reference) ** 2)))
            mc[s][sampling]["spp_fixed_time"] = n

    base = frame_times[exponents[0]]["median"]
    rows = []
    for s in exponents:
        t = frame_times[s]
        rows.append([s, f"{t['median'] * 1e3:.2f}", f"{t['median'] / base:.2f}",
                     f"{mc[s]['cosine']['rmse_fixed_spp']:.4f}", f"{mc[s]['mixture']['rmse_fixed_spp']:.4f}",
                     f"{mc[s]['cosine']['rmse_fixed_time']:.4f}", f"{mc[s]['mixture']['rmse_fixed_time']:.4f}"])
    table = (f"(a) course integrator, {res_time}², 16 spp: ms per frame (median of {args.repeats}) and "
             f"ratio to s = 1. (b) path integrator, {res_mc}², RMSE against {ref_spp} spp, at "
             f"{spp} spp and at the time the mixture takes for {spp} spp\n\n"
             + common.markdown_table(["s", "course ms", "/ s=1", "cosine RMSE", "mixture RMSE",
                                      "cosine RMSE, same time", "mixture RMSE, same time"], rows))
    plt = common.pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.5))
    a.plot(exponents, [frame_times[s]["median"] * 1e3 for s in exponents], "o-")
    a.set_xscale("log", base=2)
    a.set_ylim(bottom=0)
    a.set_xlabel("shininess s")
    a.set_ylabel("course ms per frame")
    for sampling in ["cosine", "mixture"]:
        b.plot(exponents, [mc[s][sampling]["rmse_fixed_spp"] for s in exponents], "o-",
               label=f"{sampling}, {spp} spp")
        b.plot(exponents, [mc[s][sampling]["rmse_fixed_time"] for s in exponents], "s--",
               label=f"{sampling}, same time")
    common.log_axes(b, "shininess s", "RMSE against the reference", xbase=2)
    fig.tight_layout()
    common.write_results(args, "shininess", {"frame_times": frame_times, "monte_carlo": mc}, table, fig)


if __name__ == "__main__":
    main()
