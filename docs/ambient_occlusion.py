"""How far the course's analytic ambient is from path-traced hemisphere light
when something occludes the environment: a sphere resting on a plane.

    .venv/bin/python docs/ambient_occlusion.py   # writes docs/ambient_occlusion.md and .png

On an unoccluded surface the two agree exactly (tests/test_hemisphere.py:
within 5 standard errors at 1024 spp): tex·mix(ground, sky, ½(N·up + 1)) is the
irradiance of the two-tone environment. Here the plane hides the ground and
part of the sky from the lower half of the sphere, and reflects some sky back.
"""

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

    lines = ["# Ambient with occlusion: a sphere on a plane", "",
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
    fig, axes = plt.subplots(1, 2, figsize=(6, 3.2))
    for ax, image, title in zip(axes, images, ["course ambient", "path traced"]):
        ax.imshow(np.clip(image, 0, 1) ** (1 / 2.2))
        ax.set_title(title)
        ax.axis("off")
    fig.tight_layout()
    write_report(HERE, "ambient_occlusion", lines, fig)


if __name__ == "__main__":
    main()
