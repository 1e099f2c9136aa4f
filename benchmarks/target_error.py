"""Is a render to a target error honest, and what does adaptive sampling
save? rendering.render_to_error (uniform) and adaptive.render_to_error (per
pixel) on the bundled scenes (their default sampler, multijitter) for
several targets and seeds, the estimated RMS error against the true one:
the distance to a converged reference (two independent 4096-spp halves,
independent sampler, whose own estimated error is taken out: the squares
add). Reports how often the true error exceeds the target and 1.2 times
it, and what the renders took.

    .venv/bin/python benchmarks/target_error.py [--smoke]
"""

import math

import common
import numpy as np

import mitsuba_phong

#: (scene, its defines): the course scenes, and path-traced ambient occlusion
SCENES = [("sphere", {}), ("shininess", {}), ("ambient", {}), ("textured", {}),
          ("sphere_on_plane", {"integrator": "path"})]


def main():
    args = common.arguments(__doc__)
    mitsuba_phong.init()
    from mitsuba_phong import adaptive, error, rendering

    methods = {"uniform": rendering.render_to_error, "adaptive": adaptive.render_to_error}

    res, seeds = (24, 2) if args.smoke else (128, 10)
    targets = [2e-2] if args.smoke else [2e-2, 1e-2, 5e-3, 2e-3]
    runs, rows = [], []
    for name, defines in SCENES[:2] if args.smoke else SCENES:
        reference_scene = mitsuba_phong.load(name, sampler="independent", res=res, **defines)
        halves = [np.array(rendering.render(reference_scene, spp=256 if args.smoke else 4096, seed=s),
                           dtype=np.float64) for s in (1001, 1002)]
        film = reference_scene.sensors()[0].film()
        halves = [error.colour_channels(half, film) for half in halves]
        converged, noise = (halves[0] + halves[1]) / 2, error.estimated_error(*halves)
        scene = mitsuba_phong.load(name, res=res, **defines)
        for target in targets:
            for method, render_to_error in methods.items():
                render_to_error(scene, target, seed=10_000)  # compiles (not timed)
                found = []
                for seed in range(seeds):
                    estimate = render_to_error(scene, target, seed=seed)
                    measured = error.rms_error(error.colour_channels(estimate.image, film), converged)
                    true = math.sqrt(max(measured ** 2 - noise ** 2, 0.0))
                    found.append({"scene": name, "method": method, "target": target, "seed": seed,
                                  "estimate": estimate.error, "true": true, "spp": estimate.spp,
                                  "rounds": estimate.rounds, "seconds": estimate.seconds,
                                  "reference_error": noise})
                runs += found
                ratios = np.array([r["true"] / target for r in found])
                rows.append([name, f"{target:g}", method, f"{np.mean(ratios > 1):.0%}",
                             f"{np.mean(ratios > 1.2):.0%}", f"{ratios.max():.2f}",
                             f"{np.median([r['spp'] for r in found]):.1f}",
                             f"{np.median([r['rounds'] for r in found]):.0f}",
                             f"{np.median([r['seconds'] for r in found]) * 1e3:.0f}"])
    summary = {}
    for method in methods:
        mine = [r for r in runs if r["method"] == method]
        ratios = np.array([r["true"] / r["target"] for r in mine])
        summary[method] = {"runs": len(mine), "over_target": float(np.mean(ratios > 1)),
                           "over_1.2_target": float(np.mean(ratios > 1.2)), "max_ratio": float(ratios.max())}
    words = "; ".join(f"{method}, {m['runs']} runs: true > E in {m['over_target']:.0%}, true > 1.2·E in "
                      f"{m['over_1.2_target']:.0%}, largest true/E {m['max_ratio']:.2f}"
                      for method, m in summary.items())
    table = (f"Renders to a target error at {res}², {seeds} seeds a target and method: how often the true "
             f"RMS error exceeds the target E and 1.2·E, the largest true/E, and the medians of the "
             f"samples per pixel (adaptive: the mean over the pixels), rounds and wall time. {words}."
             f"\n\n" + common.markdown_table(["scene", "E", "method", "true > E", "true > 1.2·E",
                                               "max true/E", "spp", "rounds", "ms"], rows))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for name, _ in SCENES:
        for method, marker in (("uniform", "o"), ("adaptive", "x")):
            mine = [r for r in runs if r["scene"] == name and r["method"] == method]
            if mine:
                ax.plot([r["estimate"] for r in mine], [r["true"] for r in mine], marker, ms=3,
                        label=f"{name}, {method}")
    low, high = min(r["true"] for r in runs) * 0.8, max(targets) * 1.5
    ax.plot([low, high], [low, high], "k-", lw=0.8, label="true = estimate")
    ax.plot([low, high], [1.2 * low, 1.2 * high], "k:", lw=0.8, label="true = 1.2 · estimate")
    common.log_axes(ax, "estimated RMS error", "true RMS error")
    fig.tight_layout()
    common.write_results(args, "target_error", {"resolution": res, "summary": summary, "runs": runs},
                         table, fig)


if __name__ == "__main__":
    main()
