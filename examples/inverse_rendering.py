"""Inverse rendering: recover the shininess and the diffuse colour of a sphere
from a target image by gradient descent through the course integrator.

    python examples/inverse_rendering.py [--res 64] [--iterations 150] [--out DIR]

Starts far from the truth (s = 2, grey) and writes the loss curve as a PNG.
The shininess is optimized as log s, so that steps are relative."""

import argparse
import pathlib

import drjit as dr
import numpy as np

import mitsuba_phong

TRUTH = {"shininess": 40.0, "colour": [0.8, 0.25, 0.1]}
START = {"shininess": 2.0, "colour": [0.5, 0.5, 0.5]}


def recover(res=64, iterations=150, learning_rate=0.1, seed=0):
    """(history of losses, recovered shininess, recovered colour)."""
    mi = mitsuba_phong.init()
    scene = mi.load_file(mitsuba_phong.scene_path("sphere"),
                         res=str(res), spp="4", shininess=str(TRUTH["shininess"]))
    params = mi.traverse(scene)
    colour_key, shininess_key = "sphere.bsdf.diffuse_reflectance.value", "sphere.bsdf.shininess"
    params[colour_key] = mi.Color3f(TRUTH["colour"])
    params.update()
    target = mi.render(scene, spp=64, seed=1000)

    optimizer = mi.ad.Adam(lr=learning_rate)
    optimizer["log_s"] = mi.Float(np.log(START["shininess"]))
    optimizer["colour"] = mi.Color3f(START["colour"])
    losses = []
    for i in range(iterations):
        params[shininess_key] = dr.exp(optimizer["log_s"])
        params[colour_key] = optimizer["colour"]
        params.update()
        image = mi.render(scene, params, spp=4, seed=seed + i)
        loss = dr.mean(dr.square(image - target), axis=None)
        dr.backward(loss)
        optimizer.step()
        optimizer["colour"] = dr.clip(optimizer["colour"], 0.0, 1.0)  # a reflectance stays in [0, 1]
        losses.append(float(np.array(loss).ravel()[0]))
    shininess = float(dr.exp(optimizer["log_s"])[0])
    colour = [float(c) for c in np.array(optimizer["colour"]).ravel()]
    return losses, shininess, colour


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--res", type=int, default=64)
    p.add_argument("--iterations", type=int, default=150)
    p.add_argument("--out", default="out")
    args = p.parse_args()
    losses, shininess, colour = recover(args.res, args.iterations)
    print(f"shininess {shininess:.2f} (truth {TRUTH['shininess']}), colour "
          f"{', '.join(f'{c:.3f}' for c in colour)} (truth {TRUTH['colour']})")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3))
    ax.semilogy(losses)
    ax.set_xlabel("iteration")
    ax.set_ylabel("image MSE")
    fig.tight_layout()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "inverse_rendering_loss.png", dpi=80)
    print(out / "inverse_rendering_loss.png")


if __name__ == "__main__":
    main()
