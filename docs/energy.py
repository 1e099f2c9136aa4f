"""White furnace: the directional albedo of course_phong's highlight against
incidence and shininess, for both normalizations and both lobes.

    .venv/bin/python docs/energy.py      # writes docs/energy.md and docs/energy.png

The albedo of the whole BSDF is diffuse + spec·(the highlight's albedo below)
for plastic (tex·spec·… for metal): Lambert reflects exactly its reflectance.
"""

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from report import write_report  # noqa: E402

import mitsuba_phong  # noqa: E402

HERE = pathlib.Path(__file__).parent
SHININESS = [1, 4, 16, 64, 256, 1024]
TABLE_ANGLES = [0, 30, 60, 80, 89]
PLOT_ANGLES = np.linspace(0, 89, 45)
SAMPLES = 1 << 18


def main():
    mi = mitsuba_phong.init()
    from mitsuba_phong.testing import directional_albedo

    def highlight_albedo(lobe, normalization, s, angles):
        bsdf = mi.load_dict({"type": "course_phong", "shininess": float(s), "lobe": lobe,
                             "normalization": normalization,
                             "diffuse_reflectance": {"type": "rgb", "value": [0, 0, 0]},
                             "specular_reflectance": {"type": "rgb", "value": [1, 1, 1]}})
        albedo, error = directional_albedo(bsdf, np.radians(angles), SAMPLES)
        return albedo[:, 0], error[:, 0]

    cases = [(lobe, norm) for norm in ["course", "energy"] for lobe in ["phong", "blinn_phong"]]
    lines = ["# Energy: the directional albedo of the highlight", "",
             "White furnace (a white environment, radiance 1): the radiance `course_phong`'s",
             "highlight reflects, with diffuse = 0 and spec = 1, against the incidence angle",
             f"θi and the shininess s. Each value is the mean of {SAMPLES:,} importance-sampled",
             "weights (`mitsuba_phong.testing.directional_albedo`); the largest standard error",
             "in each table is given under it. The whole BSDF reflects diffuse + spec × this",
             "(plastic). Made by `docs/energy.py`.", ""]
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.8), sharey=False)
    for ax, (lobe, norm) in zip(axes, cases):
        header = "| s | " + " | ".join(f"θi = {a}°" for a in TABLE_ANGLES) + " |"
        lines += [f"## {lobe}, {norm} normalization", "", header,
                  "|---|" + "---|" * len(TABLE_ANGLES)]
        worst = 0.0
        for s in SHININESS:
            albedo, error = highlight_albedo(lobe, norm, s, TABLE_ANGLES)
            worst = max(worst, error.max())
            lines.append(f"| {s} | " + " | ".join(f"{a:.4f}" for a in albedo) + " |")
            curve, _ = highlight_albedo(lobe, norm, s, PLOT_ANGLES)
            ax.plot(PLOT_ANGLES, curve, label=f"s = {s}")
        lines += ["", f"Largest standard error: {worst:.1e}.", ""]
        ax.axhline(1.0, color="k", lw=0.8, ls=":")
        ax.set_title(f"{lobe}, {norm}")
        ax.set_xlabel("incidence θi (degrees)")
        ax.set_ylim(0, 2.05 if norm == "course" else 1.1)
    axes[0].set_ylabel("albedo of the highlight (spec = 1)")
    axes[-1].legend(fontsize=8)
    fig.tight_layout()

    write_report(HERE, "energy", lines, fig)


if __name__ == "__main__":
    main()
