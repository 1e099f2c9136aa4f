"""What accuracy costs in time, for any scene (``mitsuba-phong accuracy``):
wall time against RMS error (:mod:`mitsuba_phong.error`) for the knobs the
scene calls for, each against a converged reference it computes, with the
cheapest settings (the Pareto front) marked.

The knobs (:data:`KNOBS`), each shown only where the scene uses what it
turns:

- ``samples``: every Mitsuba sampler × samples per pixel, against the scene
  converged (two halves of ``reference_spp`` samples, multijitter);
- ``pixel centres``: one sample at each pixel centre (the rasterizer's
  image), against the same reference: its error is aliasing;
- ``ambient rays``: the course integrator's analytic ambient against N
  ambient-occlusion rays (where the scene has a ``hemisphere`` under the
  ``course`` integrator), against the ambient converged with occlusion;
- ``highlight``: ``course_phong``'s exact and fast x^s (where a BSDF has
  that option), at the pixel centres (no noise) against the exact one.

Errors are RMS over pixels and colour channels, averaged over ``seeds`` as
the root of the mean squared error, the reference's own (estimated from its
halves) taken out in quadrature; times are medians of ``repeats`` renders
after one untimed (``rendering.render``, tracing included, as a script
calls it)."""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from . import error, rendering, samplers
from .scene import SceneFile

__all__ = ["KNOBS", "Point", "Study", "cheapest", "pareto", "plot", "report", "summary"]


@dataclass
class Point:
    """One setting of a knob: its ``label``, ``seconds`` a render, its RMS
    ``error`` against the knob's ``reference``, and the ``setting`` itself."""

    knob: str
    label: str
    seconds: float
    error: float
    reference: str
    setting: dict = field(default_factory=dict)


class Knob:
    """A knob: its ``name``, whether a scene calls for it, and its points."""

    name = ""

    def applies(self, study: Study) -> bool:
        return True

    def points(self, study: Study) -> list[Point]:
        raise NotImplementedError


class Samples(Knob):
    """Every sampler at each count (the counts it takes)."""

    name = "samples"

    def points(self, study):
        found = []
        for kind in samplers.SAMPLERS.values():
            scene = study.load(sampler=kind.name)
            for spp in sorted({kind.rounded(n) for n in study.counts}):
                seconds, err = study.measure(scene, "scene", spp=spp)
                found.append(Point(self.name, f"{kind.name} {spp} spp", seconds, err, "scene",
                                   {"sampler": kind.name, "spp": spp}))
        return found


class PixelCentres(Knob):
    name = "pixel centres"

    def points(self, study):
        seconds, err = study.measure(study.load(), "scene", pixel_centers=True)
        return [Point(self.name, "1 sample at each pixel centre", seconds, err, "scene", {"pixel_centers": True})]


class AmbientRays(Knob):
    """The analytic ambient against ambient-occlusion rays per sample."""

    name = "ambient rays"
    RAYS = (0, 1, 4, 16, 64)

    def applies(self, study):
        return study.integrator_type() == "course" and study.has_hemisphere()

    def points(self, study):
        found = []
        for rays in self.RAYS:
            seconds, err = study.measure(study.load(ambient_samples=rays), "occlusion")
            found.append(Point(self.name, "analytic ambient" if rays == 0 else f"{rays} AO rays", seconds,
                               err, "occlusion", {"ambient_samples": rays}))
        return found


class Highlight(Knob):
    """course_phong's x^s, exact and fast, at the pixel centres."""

    name = "highlight"

    def applies(self, study):  # a BSDF with the option, and a light to make a highlight
        return study.file.option_holders("highlight") > 0 and \
            any(e.get("type") == "point" for e in study.file.root.iter("emitter"))

    def points(self, study):
        exact = study.load(highlight="exact")
        reference = study.render(exact, pixel_centers=True)
        found = []
        for precision in ("exact", "fast"):
            scene = exact if precision == "exact" else study.load(highlight=precision)
            seconds = study.time(scene, pixel_centers=True)
            err = error.rms_error(study.render(scene, pixel_centers=True), reference)
            found.append(Point(self.name, f"{precision} x^s", seconds, err, "exact highlight",
                               {"highlight": precision, "pixel_centers": True}))
        return found


#: The knobs, in the order the report shows them.
KNOBS = (Samples(), PixelCentres(), AmbientRays(), Highlight())


class Study:
    """The accuracy study of the scene file ``source`` (its ``defines`` and
    ``model`` as :class:`mitsuba_phong.scene.SceneFile` takes them):
    ``counts`` of samples per pixel, ``seeds`` renders a setting's error is
    averaged over, ``repeats`` timed renders, ``reference_spp`` samples of
    the converged references; ``mask`` (height, width) restricts the error
    to those pixels; ``knobs``, names, limits the study to those of them the
    scene calls for. :meth:`run` measures every knob the scene calls for.
    The file is read and parsed once (:attr:`file`); each setting is a copy
    of its tree, edited by the scene layer."""

    def __init__(self, source: str, defines: dict | None = None, model: str | None = None,
                 counts=(1, 2, 4, 8, 16, 32, 64), seeds: int = 3, repeats: int = 3, reference_spp: int = 4096,
                 mask=None, knobs=None, progress=None):
        self.file = SceneFile(source, defines, model)
        self.counts, self.seeds, self.repeats = tuple(counts), seeds, repeats
        self.reference_spp, self.mask = reference_spp, mask
        self.progress = progress or (lambda text: None)
        self.references: dict[str, tuple[np.ndarray, float]] = {}
        unknown = set(knobs or ()) - {knob.name for knob in KNOBS}
        if unknown:
            raise ValueError(f"unknown knobs {sorted(unknown)}; the knobs are "
                             f"{', '.join(knob.name for knob in KNOBS)}")
        self.knobs = [knob for knob in KNOBS if (knobs is None or knob.name in knobs) and knob.applies(self)]

    # ---------------------------------------------------------------- the scene

    def load(self, sampler: str | None = None, **options):
        """The scene with ``sampler`` in its sensors and the ``options``
        (ambient_samples of the course integrator, a BSDF option) set: a
        copy of :attr:`file`'s tree, edited."""
        scene_file = self.file.copy()
        if sampler is not None:
            scene_file.set_sampler(sampler)
        for name, value in options.items():
            if name == "ambient_samples":
                scene_file.set_integrator_property("integer", name, value)
            else:
                scene_file.set_option(name, value)
        return scene_file.load()

    def integrator_type(self) -> str | None:
        element = self.file.root.find("integrator")
        return None if element is None else element.get("type")

    def has_hemisphere(self) -> bool:
        return any(e.get("type") == "hemisphere" for e in self.file.root.iter("emitter"))

    # ---------------------------------------------------------------- measuring

    def render(self, scene, seed: int = 0, **how) -> np.ndarray:
        film = scene.sensors()[0].film()
        colours = error.colour_channels(rendering.render(scene, seed=seed, **how), film)
        return colours if self.mask is None else colours[np.asarray(self.mask, bool)]

    def time(self, scene, **how) -> float:
        self.render(scene, **how)  # compiles, or finds the kernels cached
        runs = []
        for _ in range(self.repeats):
            start = time.perf_counter()
            self.render(scene, **how)
            runs.append(time.perf_counter() - start)
        return statistics.median(runs)

    def reference(self, name: str) -> tuple[np.ndarray, float]:
        """(converged colours, their own estimated RMS error) of the
        reference ``name``: "scene" or "occlusion" (the course integrator's
        ambient with 16 occlusion rays a sample, a quarter of the samples)."""
        if name not in self.references:
            self.progress(f"reference: {name}")
            if name == "scene":
                scene, spp = self.load(sampler="multijitter"), self.reference_spp // 2
            else:
                scene, spp = self.load(sampler="multijitter", ambient_samples=16), self.reference_spp // 8
            spp = samplers.named("multijitter").rounded(max(spp, 1))
            halves = [self.render(scene, seed=seed, spp=spp) for seed in (90001, 90002)]
            self.references[name] = ((halves[0] + halves[1]) / 2, error.estimated_error(*halves))
        return self.references[name]

    def measure(self, scene, reference: str, **how) -> tuple[float, float]:
        """(median seconds, RMS error over the seeds) of a render of ``scene``."""
        converged, noise = self.reference(reference)
        squares = [error.rms_error(self.render(scene, seed=seed, **how), converged) ** 2
                   for seed in range(self.seeds)]
        return self.time(scene, **how), math.sqrt(max(statistics.fmean(squares) - noise ** 2, 0.0))

    def run(self) -> list[Point]:
        points = []
        for knob in self.knobs:
            self.progress(knob.name)
            points += knob.points(self)
        return points


def pareto(points: list[Point]) -> list[Point]:
    """The points no other point beats in both time and error (the
    cheapest settings for each error), fastest first."""
    front, best = [], math.inf
    for point in sorted(points, key=lambda p: (p.seconds, p.error)):
        if point.error < best:
            front.append(point)
            best = point.error
    return front


def cheapest(points: list[Point], target: float) -> Point | None:
    """The fastest point whose error is at most ``target``."""
    meeting = [p for p in points if p.error <= target]
    return min(meeting, key=lambda p: p.seconds) if meeting else None


def summary(points: list[Point], targets=(3e-2, 1e-2, 3e-3)) -> list[str]:
    """The cheapest setting for each target RMS error, beside the
    independent sampler's, in words."""
    comparable = [p for p in points if p.reference == "scene"]
    independent = [p for p in comparable if p.setting.get("sampler") == "independent"]
    lines = []
    for target in targets:
        best, plain = cheapest(comparable, target), cheapest(independent, target)
        if best is None:
            lines.append(f"RMS error {target:g}: no setting reached it")
            continue
        line = f"RMS error {target:g}: {best.label}, {best.seconds * 1e3:.1f} ms"
        if plain is not None and plain is not best:
            line += f" (independent sampler: {plain.label}, {plain.seconds * 1e3:.1f} ms, " \
                    f"{plain.seconds / best.seconds:.1f}× the time)"
        lines.append(line)
    return lines


def report(study: Study, points: list[Point]) -> tuple[str, dict, object]:
    """(markdown, data, figure) of a study's points: a table of every point
    (the Pareto front of the samples and pixel centres marked) and RMS error
    against time, log-log."""
    comparable = [p for p in points if p.reference == "scene"]
    front = {id(p) for p in pareto(comparable)}
    noise = {name: value[1] for name, value in study.references.items()}
    rows = [f"| {p.knob} | {p.label} | {p.seconds * 1e3:.1f} | {p.error:.2e} | {p.reference} | "
            f"{'yes' if id(p) in front else ''} |" for p in points]
    references = ", ".join(f"{name} {value:.1e}" for name, value in noise.items())
    markdown = (f"# Accuracy of {study.file.name}\n\nRMS error over pixels and colour channels against a "
                f"converged reference (its own estimated error: {references}; errors below it are not "
                f"resolved), and the median wall time of a render. The cheapest settings:\n\n"
                + "\n".join(f"- {line}" for line in summary(points))
                + "\n\n| knob | setting | ms | RMS error | against | Pareto front |\n|---|---|---|---|---|---|\n"
                + "\n".join(rows) + "\n")
    data = {"scene": study.file.name, "references": noise,
            "points": [{**asdict(p), "pareto": id(p) in front} for p in points]}
    return markdown, data, figure(points, front)


def figure(points: list[Point], front: set):
    """RMS error against time per render, log-log (:func:`plot`), as a
    matplotlib figure."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 4.2))
    plot(fig.subplots(), points, front)
    fig.tight_layout()
    return fig


def plot(ax, points: list[Point], front: set) -> None:
    """RMS error against time per render on the log-log axes ``ax``: a line
    a sampler (or knob), the Pareto front (``front``: ids of points) dashed."""
    # points far below the noisy ones (the fast highlight against the exact:
    # ~1e-8) would squash the chart: their errors go into the legend instead
    noisy = [p.error for p in points if p.reference == "scene" and p.error > 0]
    floor = min(noisy) / 30 if noisy else 0.0
    series: dict[str, list[Point]] = {}
    for p in points:
        series.setdefault(p.setting.get("sampler", p.knob), []).append(p)
    for name, mine in series.items():
        shown = [p for p in mine if p.error > floor]
        below = [p for p in mine if 0 < p.error <= floor]
        if below:
            name += " (off the chart: " + ", ".join(f"{p.label} {p.error:.1e}" for p in below) + ")"
        if shown:
            ax.plot([p.seconds * 1e3 for p in shown], [p.error for p in shown],
                    "o-" if len(shown) > 1 else "s", ms=4, label=name)
        elif below:
            ax.plot([], [], " ", label=name)
    marked = sorted((p for p in points if id(p) in front and p.error > floor), key=lambda p: p.seconds)
    ax.plot([p.seconds * 1e3 for p in marked], [p.error for p in marked], "k--", lw=1, label="Pareto front")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time per render (ms)")
    ax.set_ylabel("RMS error")
    ax.legend(fontsize=7)
