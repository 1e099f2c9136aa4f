"""What accuracy costs in time, for any scene (``mitsuba-phong accuracy``):
wall time against RMS error (:mod:`mitsuba_phong.error`) for the knobs the
scene calls for (:data:`KNOBS`), each against a converged reference it
computes: ``samples`` (every Mitsuba sampler × samples per pixel, against
the scene converged: two halves of ``reference_spp``, multijitter); ``pixel
centres`` (one sample at each, against the same: its error is aliasing);
``ambient rays`` (the course integrator's analytic ambient against N
occlusion rays at the scene's samples per pixel, where a ``hemisphere``
lights it, against *another* reference: the ambient converged with
occlusion); ``highlight`` (``course_phong``'s exact and fast x^s at the pixel
centres, against the exact one).

Errors are RMS over pixels and colour channels, averaged over ``seeds`` as
the root of the mean squared error, the reference's own taken out in
quadrature; times are medians of ``repeats`` renders after one untimed,
never less along a sampler's counts than at fewer samples. The summary
picks from each sampler's fitted curve, error ∝ spp^−k (:func:`fit`, with
its spread), not from the ladder's points, says how confident the pick is
(:func:`pick`), and says when the image is too small for an answer
(:func:`too_small`)."""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from . import error, rendering, samplers
from .scene import SceneFile

__all__ = ["KNOBS", "Fit", "Point", "Study", "cheapest", "fit", "pareto", "pick", "plot", "report", "summary",
           "too_small"]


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
            slowest = 0.0  # more samples never cost less time: timing noise would send the curve back
            for spp in sorted({kind.rounded(n) for n in study.counts}):
                seconds, err = study.measure(scene, "scene", spp=spp)
                slowest = max(slowest, seconds)
                found.append(Point(self.name, f"{kind.name} {spp} spp", slowest, err, "scene",
                                   {"sampler": kind.name, "spp": spp, "measured_seconds": seconds}))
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
    """The fastest measured point whose error is at most ``target`` (the
    table marks the :func:`pareto` front, the summary predicts by :func:`fit`)."""
    meeting = [p for p in points if p.error <= target]
    return min(meeting, key=lambda p: p.seconds) if meeting else None


@dataclass
class Fit:
    """A sampler's error against samples, log error = a − k·log spp by
    least squares over its points with error > 0, with the residuals'
    ``spread`` (in log error) and its points (by spp, times monotone)."""

    sampler: str
    a: float
    k: float
    spread: float
    points: list

    def spp(self, target: float, z: float = 0.0) -> float:
        """Samples for ``target``, the fit's log error moved by ``z`` spreads."""
        return math.exp((self.a + z * self.spread - math.log(target)) / self.k)

    def seconds(self, spp: float) -> float | None:
        """Time at ``spp``, log-log between the measured counts; None past them."""
        for before, after in zip([None] + self.points, self.points):
            if spp <= after.setting["spp"] * 1.0001:
                if before is None:
                    return after.seconds
                t = math.log(spp / before.setting["spp"]) / math.log(after.setting["spp"] / before.setting["spp"])
                return math.exp((1 - t) * math.log(before.seconds) + t * math.log(after.seconds))
        return None


def fit(points: list[Point]) -> list[Fit]:
    """One :class:`Fit` a sampler with at least 3 counts of error > 0."""
    fits = []
    for name in dict.fromkeys(p.setting["sampler"] for p in points if "sampler" in p.setting):
        mine = sorted((p for p in points if p.setting.get("sampler") == name), key=lambda p: p.setting["spp"])
        usable = [p for p in mine if p.error > 0]
        if len(usable) < 3:
            continue
        x = np.log([p.setting["spp"] for p in usable])
        y = np.log([p.error for p in usable])
        slope, a = np.polyfit(x, y, 1)
        spread = float(np.sqrt(((y - (a + slope * x)) ** 2).sum() / (len(x) - 2)))
        if slope < 0:
            fits.append(Fit(name, float(a), float(-slope), spread, mine))
    return fits


def too_small(points: list[Point]) -> str | None:
    """Why the image is too small for the study to rank settings, or None:
    every error 0 (nothing to converge: e.g. one pixel), or times that are
    launch overhead: for every sampler, t = t0 + c·spp fitted by least
    squares gives the samples' time at the most samples, c·spp, below t0."""
    sampled, shares = [p for p in points if "sampler" in p.setting], []
    if sampled and all(p.error == 0 for p in sampled):
        return "every error is 0: the image is too small for an accuracy study to mean anything"
    for name in dict.fromkeys(p.setting["sampler"] for p in sampled):
        mine = [p for p in sampled if p.setting["sampler"] == name]
        spp, seconds = [p.setting["spp"] for p in mine], [p.setting.get("measured_seconds", p.seconds) for p in mine]
        if len(set(spp)) > 1:
            c, t0 = np.polyfit(spp, seconds, 1)
            shares.append(max(c, 0.0) * max(spp) / max(t0, 1e-12))
    if shares and max(shares) < 1:
        return (f"at the most samples, the samples take at most {max(shares):.2f}× the launch's fixed time: "
                f"the image is too small for the times to rank settings")
    return None


def pick(points: list[Point], target: float) -> tuple[Fit, float, float, str] | None:
    """The sampler and count predicted cheapest for ``target`` from the
    fits: (fit, spp, seconds, confidence in words), None where no fit
    reaches it within the measured counts. Confident where the pick's time
    at its fit's +2-spread count is below every other's at its −2-spread
    count; else it names the one within that spread."""
    found = []
    for f in fit(points):
        spp = samplers.named(f.sampler).rounded(max(1, math.ceil(f.spp(target))))
        if (seconds := f.seconds(spp)) is not None:
            high, low = f.seconds(f.spp(target, 2.0)), f.seconds(max(1.0, f.spp(target, -2.0)))
            found.append((seconds, f, spp, math.inf if high is None else high, low))
    if not found:
        return None
    seconds, best, spp, high, _ = (found := sorted(found, key=lambda entry: entry[0]))[0]
    rivals = [entry[1].sampler for entry in found[1:] if entry[4] <= high]
    confidence = ("confident: no other sampler's fit comes within 2 spreads" if not rivals else
                  f"uncertain: {', '.join(rivals)} within the fits' 2-spread range")
    return best, spp, seconds, confidence


def summary(points: list[Point], targets=(3e-2, 1e-2, 3e-3)) -> list[str]:
    """The cheapest sampler and count for each target RMS error predicted
    from the fitted curves (:func:`pick`), with the fit (error ∝ spp^−k ±
    its spread) and how confident, beside the independent sampler's; or
    why the image is too small for an answer (:func:`too_small`)."""
    comparable = [p for p in points if p.reference == "scene"]
    reason = too_small(comparable)
    if reason:
        return [f"no pick: {reason}"]
    independent, lines = [p for p in comparable if p.setting.get("sampler") == "independent"], []
    for target in targets:
        found, plain = pick(comparable, target), pick(independent, target)
        if found is None:
            lines.append(f"RMS error {target:g}: no fit reaches it within the measured counts")
            continue
        best, spp, seconds, confidence = found
        line = (f"RMS error {target:g}: {best.sampler} {spp} spp, {seconds * 1e3:.1f} ms predicted (error ∝ "
                f"spp^−{best.k:.2f}, spread ×{math.exp(best.spread):.2f}; {confidence})")
        if plain is not None and plain[0].sampler != best.sampler:
            line += f" (independent sampler: {plain[1]} spp, {plain[2] * 1e3:.1f} ms, " \
                    f"{plain[2] / seconds:.1f}× the time)"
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

    fig = Figure(figsize=(9.5, 4.2))  # room for the legend beside the axes
    plot(fig.subplots(), points, front)
    fig.tight_layout()
    return fig


def plot(ax, points: list[Point], front: set) -> None:
    """RMS error against time per render on the log-log axes ``ax``: a line
    a sampler (or knob), the Pareto front (``front``: ids of points) dashed,
    the legend beside the axes. A knob measured against another reference
    says which in its label (the ambient rays: against the ambient converged
    with occlusion rays, at the scene's samples per pixel); errors of 0 or
    far below the noisy ones (the highlight against the exact one) are drawn
    on the chart's floor as triangles, labelled with their values."""
    noisy = [p.error for p in points if p.reference == "scene" and p.error > 0]
    floor = min(noisy) / 30 if noisy else 1e-8
    series: dict[str, list[Point]] = {}
    for p in points:
        series.setdefault(p.setting.get("sampler", p.knob), []).append(p)
    for name, mine in series.items():
        if mine[0].reference != "scene":
            name += f" (against the {mine[0].reference} reference)"
        shown = [p for p in mine if p.error > floor]
        below = [p for p in mine if p.error <= floor]
        if shown:
            ax.plot([p.seconds * 1e3 for p in shown], [p.error for p in shown],
                    "o-" if len(shown) > 1 else "s", ms=4, label=name)
        if below:
            ax.plot([p.seconds * 1e3 for p in below], [floor] * len(below), "v", ms=6,
                    label=f"{name}, on the floor: " + ", ".join(f"{p.label} {p.error:.1e}" for p in below))
    marked = sorted((p for p in points if id(p) in front and p.error > floor), key=lambda p: p.seconds)
    ax.plot([p.seconds * 1e3 for p in marked], [p.error for p in marked], "k--", lw=1, label="Pareto front")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time per render (ms)")
    ax.set_ylabel("RMS error")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1), borderaxespad=0)
