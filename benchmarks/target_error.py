"""Is a render to a target error honest? rendering.render_to_error on the
bundled scenes (their default sampler, multijitter) for several targets and
seeds, its estimated RMS error against the true one: the distance to a
converged reference (two independent 4096-spp halves, independent sampler,
whose own estimated error is taken out: the squares add). Reports how often
the true error exceeds the target and 1.2 times it, and what the renders
took.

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
    from mitsuba_phong import error, rendering

    res, seeds = (24, 2) if args.smoke else (128, 10)
    targets = [2e-2] if args.smoke else [2e-2, 1e-2, 5e-3]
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
            found = []
            for seed in range(seeds):
                estimate = rendering.render_to_error(scene, target, seed=seed)
                measured = error.rms_error(error.colour_channels(estimate.image, film), converged)
                true = math.sqrt(max(measured ** 2 - noise ** 2, 0.0))
                found.append({"scene": name, "target": target, "seed": seed, "estimate": estimate.error,
                              "true": true, "spp": estimate.spp, "rounds": estimate.rounds,
                              "seconds": estimate.seconds, "reference_error": noise})
            runs += found
            ratios = np.array([r["true"] / target for r in found])
            rows.append([name, f"{target:g}", f"{np.mean(ratios > 1):.0%}", f"{np.mean(ratios > 1.2):.0%}",
                         f"{ratios.max():.2f}", f"{np.median([r['spp'] for r in found]):.0f}",
                         f"{np.median([r['rounds'] for r in found]):.0f}",
                         f"{np.median([r['seconds'] for r in found]) * 1e3:.0f}"])
    ratios = np.array([r["true"] / r["target"] for r in runs])
    summary = {"runs": len(runs), "over_target": float(np.mean(ratios > 1)),
               "over_1.2_target": float(np.mean(ratios > 1.2)), "max_ratio": float(ratios.max())}
    table = (f"rendering.render_to_error at {res}², {seeds} seeds a target: how often the true RMS error "
             f"exceeds the target E and 1.2·E, the largest true/E, and the medians of the samples per "
             f"pixel, rounds and wall time. All {len(runs)} runs: true > E in {summary['over_target']:.0%}, "
             f"true > 1.2·E in {summary['over_1.2_target']:.0%}, largest true/E {summary['max_ratio']:.2f}."
             f"\n\n" + common.markdown_table(["scene", "E", "true > E", "true > 1.2·E", "max true/E", "spp",
                                               "rounds", "ms"], rows))
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for name, _ in SCENES:
        mine = [r for r in runs if r["scene"] == name]
        if mine:
            ax.plot([r["estimate"] for r in mine], [r["true"] for r in mine], "o", ms=3, label=name)
    low, high = min(r["true"] for r in runs) * 0.8, max(targets) * 1.5
    ax.plot([low, high], [low, high], "k-", lw=0.8, label="true = estimate")
    ax.plot([low, high], [1.2 * low, 1.2 * high], "k:", lw=0.8, label="true = 1.2 · estimate")
    common.log_axes(ax, "estimated RMS error", "true RMS error")
    fig.tight_layout()
    common.write_results(args, "target_error", {"resolution": res, "summary": summary, "runs": runs},
                         table, fig)


if __name__ == "__main__":
    main()
