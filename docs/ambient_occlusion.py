"""How far the course's analytic ambient is from path-traced hemisphere light
when something occludes the environment: a sphere resting on a plane; and
how close the lab's ambient-occlusion rays come to the ambient-occlusion map
Keenan Crane baked for his Jerry the Ogre (public domain), per pixel.

    .venv/bin/python docs/ambient_occlusion.py   # writes docs/ambient_occlusion.md and .png

The Jerry section reads the author's map from ../shared/data/jerry/ beside
the repository ($JERRY_DATA elsewhere) and is left out, saying so, without it.

On an unoccluded surface the two agree exactly (tests/test_hemisphere.py:
within 5 standard errors at 1024 spp): tex·mix(ground, sky, ½(N·up + 1)) is the
irradiance of the two-tone environment. Here the plane hides the ground and
part of the sky from the lower half of the sphere, and reflects some sky back.
"""

import os
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from report import write_report  # noqa: E402

import mitsuba_phong  # noqa: E402

HERE = pathlib.Path(__file__).parent
SCENE = HERE.parent / "scenes" / "sphere_on_plane.xml"
ANGLES = [5, 15, 30, 45, 60, 90, 120, 150, 170]  # from the contact point, degrees
SPP = 4096
LUMINANCE = np.array([0.212671, 0.715160, 0.072169])
JERRY_DATA = pathlib.Path(os.environ.get("JERRY_DATA", HERE.parent.parent / "shared" / "data" / "jerry"))
JERRY_RES, JERRY_RAYS = 320, 1024
#: White light from everywhere, no point light, no highlight: a white surface
#: then reflects its ambient-occlusion value (1 where nothing occludes).
WHITE = {"sky": "1, 1, 1", "ground": "1, 1, 1", "light": "0, 0, 0", "specular": "0, 0, 0"}


def uniform_occlusion(mi, scene, rays: int, seed: int = 1) -> np.ndarray:
    """The fraction of ``rays`` uniformly distributed directions of the shading
    normal's hemisphere that reach the environment, at each pixel centre's hit
    (height, width; 0 where the pixel centre misses): occlusion weighted
    uniformly, where the course integrator's rays weigh it by cos θ."""
    import drjit as dr

    from mitsuba_phong.rendering import pixel_center_rays

    sensor = scene.sensors()[0]
    width, height = (int(v) for v in sensor.film().crop_size())
    ray, _ = pixel_center_rays(sensor)
    si = scene.ray_intersect(ray)
    hit = si.is_valid()
    rng = mi.PCG32(width * height, seed)
    visible = dr.zeros(mi.Float, width * height)
    for _ in range(rays):
        local = mi.warp.square_to_uniform_hemisphere(mi.Point2f(rng.next_float32(), rng.next_float32()))
        d = si.sh_frame.to_world(local)
        visible += dr.select(hit & ~scene.ray_test(si.spawn_ray(d), hit), 1.0, 0.0)
        dr.eval(visible, rng)
    return (np.array(visible) / rays).reshape(height, width)


def jerry(mi):
    """(markdown lines, [(title, image)]) of the lab's ambient-occlusion rays
    on Jerry against the author's baked map, both at the pixel centres of the
    bundled scene's camera; None without the map."""
    from mitsuba_phong.gallery import jerry_scene
    from mitsuba_phong.rendering import render

    baked_file = JERRY_DATA / "ao_rest.png"
    if not baked_file.is_file():
        print(f"note: {baked_file} is missing: the Jerry section is left out")
        return None

    def grey(scene):
        return np.array(render(scene, pixel_centers=True), dtype=np.float64).mean(axis=2)

    # covered: a 0.5 grey Jerry in front of the white background
    covered = grey(jerry_scene(JERRY_RES, [0.5, 0.5, 0.5], **WHITE)) < 0.75
    lab = grey(jerry_scene(JERRY_RES, [1, 1, 1], ambient_samples=JERRY_RAYS, **WHITE))
    # the map as the diffuse colour under white light from everywhere: the
    # pixel shows the map's value at the uv it sees (bilinear)
    maps = {raw: grey(jerry_scene(JERRY_RES, str(baked_file), raw=raw, **WHITE)) for raw in (True, False)}
    uniform = uniform_occlusion(mi, jerry_scene(JERRY_RES, [1, 1, 1], **WHITE), JERRY_RAYS)
    baked = maps[True]

    def row(name, value, noise):
        d = (value - baked)[covered]
        return (f"| {name} | {value[covered].mean():.3f} | {d.mean():+.3f} | {np.sqrt(np.mean(d ** 2)):.3f} | "
                f"{np.percentile(np.abs(d), 99):.3f} | {np.corrcoef(value[covered], baked[covered])[0, 1]:.4f} | "
                f"{noise} |")

    def noise(value):  # the RMS standard error of a mean of JERRY_RAYS visibilities
        return f"{np.sqrt(np.mean(value[covered] * (1 - value[covered]) / JERRY_RAYS)):.4f}"

    srgb = maps[False][covered]
    d = (lab - baked)[covered]
    crease, open_ = covered & (baked < 0.7), covered & (baked >= 0.95)
    # the power of the lab's value that fits the map best (least squares, grid of 0.01)
    gammas = np.arange(0.5, 3.0, 0.01)
    fits = [np.sqrt(np.mean((lab[covered] ** g - baked[covered]) ** 2)) for g in gammas]
    gamma, fit = gammas[int(np.argmin(fits))], min(fits)
    lines = ["## Jerry: the lab's ambient-occlusion rays against the author's baked map", "",
             "Jerry the Ogre is Keenan Crane's model (public domain; `scenes/meshes/JERRY.md`). His",
             "archive holds an ambient-occlusion map he baked for the rest shape (`ao_rest.png`, 1024²,",
             "grey levels; how it was baked is not documented). Both are shown from the bundled `jerry`",
             f"scene's camera at {JERRY_RES}², one ray per pixel centre, under white light from everywhere",
             "(sky = ground = 1, no point light) on a white surface: **lab** is the `course` integrator",
             f"with `ambient_samples = {JERRY_RAYS}` (cosine-distributed rays, unbounded), **baked** the",
             "map as the diffuse colour (a bitmap texture read as linear values, bilinear) under the",
             "analytic ambient, so each pixel shows the map at the uv it sees. Over the",
             f"{covered.sum():,} pixels Jerry covers (difference = row − baked):", "",
             "| AO | mean | mean difference | RMS difference | 99th percentile abs. | correlation | MC noise (RMS) |",
             "|---|---|---|---|---|---|---|",
             row(f"lab: `course`, {JERRY_RAYS} cosine rays", lab, noise(lab)),
             row(f"{JERRY_RAYS} uniform rays (this script's)", uniform, noise(uniform)),
             f"| baked map | {baked[covered].mean():.3f} | | | | | |", "",
             f"The lab's rays agree closely with the map: correlation "
             f"{np.corrcoef(lab[covered], baked[covered])[0, 1]:.3f}, RMS difference {np.sqrt(np.mean(d ** 2)):.3f}",
             f"(the rays' own noise is {noise(lab)}), the lab {d.mean():+.3f} lighter on average. On open",
             f"surface they agree (map ≥ 0.95, {open_.sum():,} pixels: mean difference "
             f"{(lab - baked)[open_].mean():+.3f});",
             "where they differ is the creases — the nostrils, around the eye, the lips, the folds of",
             f"the cheeks and ears — which the map makes darker (map below 0.7, {crease.sum():,} pixels:",
             f"the lab {(lab - baked)[crease].mean():+.3f} lighter). The map has more contrast than",
             f"cosine-weighted visibility: lab^γ fits it best at γ = {gamma:.2f} (RMS {fit:.3f}). It is not",
             "uniformly weighted visibility either, which darkens the open surface as well (the uniform",
             "row: further from the map on every measure). Read as sRGB-encoded instead of linear, the",
             f"map is far darker than both (mean {srgb.mean():.3f}, correlation with the lab",
             f"{np.corrcoef(lab[covered], srgb)[0, 1]:.3f}): it stores linear values.", ""]
    rows, cols = np.nonzero(covered)
    box = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
    panels = [(title, image[box], covered[box]) for title, image in [
        ("lab AO (course)", lab), ("baked map", baked), ("lab − baked", lab - baked),
        ("uniform − baked", uniform - baked)]]
    return lines, panels


def main():
    mi = mitsuba_phong.init()
    from mitsuba_phong.testing import radiance_samples

    scene = mi.load_file(str(SCENE))
    emitter = next(e for e in scene.emitters() if hasattr(e, "ambient"))
    albedo = 0.5  # the scene's grey
    angles = np.radians(ANGLES)
    N = np.stack([np.sin(angles), -np.cos(angles), np.zeros(len(angles))], axis=1)
    p = np.array([0.0, 1.0, 0.0]) + N
    view = np.array([1.0, 0.0, 0.0])  # the ray from p + 3x enters the sphere at p
    samples = radiance_samples(scene, mi.load_dict({"type": "path", "max_depth": 8}),
                               p + 3 * view, np.broadcast_to(-view, p.shape), spp=SPP)
    path = samples @ LUMINANCE
    path_mean, path_error = path.mean(1), path.std(1, ddof=1) / np.sqrt(SPP)
    course = albedo * np.array(emitter.ambient(mi.Vector3f(N.T.astype(np.float32)))).T @ LUMINANCE

    lines = ["# Ambient with occlusion", "", "## A sphere on a plane", "",
             "Luminance of the light reflected by the sphere of `scenes/sphere_on_plane.xml`",
             "at points at an angle from its contact with the plane: the course's analytic",
             f"ambient against Mitsuba's `path` integrator (max_depth 8, {SPP} samples; ± one",
             "standard error). Made by `docs/ambient_occlusion.py`.", "",
             "| angle from contact | course ambient | path traced | path / course |",
             "|---|---|---|---|"]
    for a, c, m, e in zip(ANGLES, course, path_mean, path_error):
        lines.append(f"| {a}° | {c:.4f} | {m:.4f} ± {e:.4f} | {m / c:.2f} |")
    lines += ["", "Without the plane the ratio is 1 everywhere (to Monte Carlo error).", ""]

    images = [np.array(mi.render(mi.load_file(str(SCENE), integrator=name, res="192"), spp=spp))
              for name, spp in [("course", 4), ("path", 256)]]
    section = jerry(mi)
    fig = plt.figure(figsize=(8, 6.0 if section else 3.2))
    for k, (image, title) in enumerate(zip(images, ["course ambient", "path traced"])):
        ax = fig.add_subplot(2 if section else 1, 2, k + 1)
        ax.imshow(np.clip(image, 0, 1) ** (1 / 2.2))
        ax.set_title(title)
        ax.axis("off")
    if section:
        lines += section[0]
        for k, (title, image, covered) in enumerate(section[1]):
            ax = fig.add_subplot(2, 4, 5 + k)
            difference = "−" in title
            shown = ax.imshow(np.where(covered, image, np.nan), cmap="RdBu_r" if difference else "gray",
                              vmin=-0.2 if difference else 0, vmax=0.2 if difference else 1)
            ax.set_title(f"Jerry: {title}", fontsize=8)
            ax.axis("off")
            if difference:
                fig.colorbar(shown, ax=ax, fraction=0.046, pad=0.02)
        fig.text(0.5, 0.01, "Jerry the Ogre: Keenan Crane (public domain)", ha="center", fontsize=7)
    fig.tight_layout()
    write_report(HERE, "ambient_occlusion", lines, fig)


if __name__ == "__main__":
    main()
