"""Rendering helpers shared by the command line and by users' scripts:
reproducible renders in passes, pixel-centre renders for rasterizer parity,
the memory a render needs checked before it starts. Writing the results:
:mod:`mitsuba_phong.io`."""

from __future__ import annotations

import math
import threading
import time
import warnings

import drjit as dr
import mitsuba as mi
from tqdm import tqdm

from . import arguments, interrupts, memory, samplers, validate
from .samplers import pass_seed


def pixel_center_rays(sensor: mi.Sensor):
    """(rays, weights) of ``sensor`` through the centres of its crop window's
    pixels, row by row: what an OpenGL rasterizer samples."""
    width, height = (int(v) for v in sensor.film().crop_size())
    index = dr.arange(mi.UInt32, width * height)
    pixel = mi.Point2f(mi.Float(index % width), mi.Float(index // width)) + 0.5
    # the sensor maps [0, 1]² onto the crop window, as in Mitsuba's own render loop
    return sensor.sample_ray(0.0, 0.5, pixel / mi.Point2f(width, height), mi.Point2f(0.5))


def render_pixel_centers(scene: mi.Scene, seed: int = 0, integrator: mi.Integrator | None = None):
    """The scene's image with exactly one sample at each pixel centre, as an
    OpenGL rasterizer shades one fragment per pixel centre: camera rays
    through the centres (:func:`pixel_center_rays`), radiance from the
    scene's integrator (its own random numbers, e.g. ambient-occlusion rays,
    from an independent sampler), no reconstruction filter. Returns an RGB
    tensor (height, width, 3) of the film's crop window (no alpha channel,
    no AOVs)."""
    scene, seed = arguments.check_scene(scene), arguments.check_seed(seed)
    integrator = arguments.check_integrator(scene, integrator)
    sensor = scene.sensors()[0]
    width, height = (int(v) for v in sensor.film().crop_size())
    memory.check_memory(width, height, block_channels=0, image_channels=3, images=1, lanes=width * height)
    ray, weight = pixel_center_rays(sensor)
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, width * height)
    radiance, _, _ = integrator.sample(scene, sampler, ray)
    # one value a pixel also where the integrator returns a constant (aov's "dd:depth" alone: 0)
    rgb = mi.Color3f(radiance * weight) + dr.zeros(mi.Color3f, width * height)
    image = mi.TensorXf(dr.ravel(rgb), shape=(height, width, 3))
    dr.eval(image)  # now, while the scene it was traced from is alive
    return image


#: Renders of one scene take turns (mi.render(spp=n) sets its sampler to n).
#: Keyed by id(): Mitsuba scenes take no weak references; a reused id only
#: means an unneeded wait.
_SCENE_LOCKS: dict[int, threading.Lock] = {}
_LOCKS_LOCK = threading.Lock()


def _scene_lock(scene) -> threading.Lock:
    with _LOCKS_LOCK:
        return _SCENE_LOCKS.setdefault(id(scene), threading.Lock())


def power_of_two_parts(n: int) -> list[int]:
    """``n`` as a sum of distinct powers of two, largest first (10 -> [8, 2])."""
    return [1 << bit for bit in reversed(range(n.bit_length())) if n >> bit & 1]


#: Largest wavefront (pixels × samples) one pass renders. A single pass of
#: 33.5M lanes peaked at 0.33 GB of RSS (about 10 bytes a lane,
#: benchmarks/memory.py), so 2^23 lanes leave room for the film and the
#: image being summed.
MAX_LANES = 1 << 23
#: Longest a pass should take, in seconds: Python (and so Ctrl-C) gets
#: control back only between passes.
PASS_SECONDS = 0.5
#: Largest first pass of a render split by time: it measures the speed
#: (2^20 lanes: ~0.1 s of path tracing on 2 cores); no pass is split by
#: time below it (a busy machine's slow pass would otherwise split the
#: next ones, and its image would differ from a quiet machine's).
FIRST_PASS_LANES = 1 << 20


#: Lanes in each block of work drjit's CPU backend hands to a thread (drjit 1.5).
BLOCK_LANES = 1 << 14


def reproducible(scene: mi.Scene, spp: int | None = None) -> bool:
    """Whether ``mi.render(scene, spp=spp)`` gives the same bits on every run
    and under any thread scheduling. It does on the CPU (an ``llvm_``
    variant) where the film has a box filter (each sample lands in one
    pixel) and the count (default: the sampler's) is a power of two up to
    BLOCK_LANES: drjit hands blocks of BLOCK_LANES lanes to its threads as
    they come free, and a pixel's samples are consecutive lanes, so they then
    lie in one block and one thread adds them in lane order. A wider filter
    adds samples of neighbouring pixels, which other threads may hold, in an
    order that varies between runs (about 1 ulp: 200 of 200 renders at 256²
    with a Gaussian filter differed from the first on 2 busy cores, 0 of 200
    with a box filter). :func:`render` splits any count of the
    ``independent`` sampler into power-of-two passes."""
    sensor = scene.sensors()[0]
    count = spp or sensor.sampler().sample_count()
    return (mi.variant().startswith("llvm_") and sensor.film().rfilter().class_name() == "BoxFilter"
            and count & (count - 1) == 0 and count <= BLOCK_LANES)


def raised_in_render(error: BaseException) -> BaseException:
    """The error a plugin's or a model's code raised during a render, out of
    the errors drjit wraps it in ("drjit.custom(…): error while performing a
    custom differentiable operation. (see above)", "dr.if_stmt():
    encountered an exception (see above)"), each of which names the one
    before as its cause; ``error`` itself where it is not such a wrapper."""
    while error.__cause__ is not None and "(see above)" in str(error):
        error = error.__cause__
    return error


class RoundedCount(UserWarning):
    """A sample count the scene's sampler cannot take, rounded up to one it
    can (:meth:`mitsuba_phong.samplers.Sampler.note`)."""


def sample_count(sensor: mi.Sensor, spp: int | None = None) -> int:
    """The count a render of ``sensor`` takes: ``spp`` (default: its
    sampler's), rounded up as its sampler rounds it, with a
    :class:`RoundedCount` warning where it is."""
    if spp is None:
        return validate.check_sample_count(sensor.sampler().sample_count(), "the sampler's sample_count")
    spp = validate.check_sample_count(spp)
    kind = samplers.of(sensor.sampler())
    note = kind.note(spp)
    if note:
        warnings.warn(note, RoundedCount, stacklevel=3)
    return kind.rounded(spp)


class _Pass:
    """``spp`` samples of the crop window's rows ``row`` to ``row + rows``."""

    def __init__(self, row: int, rows: int, spp: int):
        self.row, self.rows, self.spp = row, rows, spp

    def halves(self, stratified: bool) -> tuple[_Pass, _Pass]:
        """This pass as two, by rows where the sampler stratifies a pixel's
        samples within a pass, else by samples."""
        if stratified:
            top = self.rows // 2
            return _Pass(self.row, top, self.spp), _Pass(self.row + top, self.rows - top, self.spp)
        return _Pass(self.row, self.rows, self.spp // 2), _Pass(self.row, self.rows, self.spp // 2)

    def divisible(self, stratified: bool) -> bool:
        return (self.rows if stratified else self.spp) > 1


def _plan(kind: samplers.Sampler, total: int, width: int, height: int, max_lanes: int):
    """The passes of a render by size: power-of-two counts of at most
    BLOCK_LANES and max_lanes // pixels each; a stratified sampler's count
    in bands of rows of at most max_lanes pixel samples (or one row). Returns
    (how many passes, the largest pass's pixel samples, an iterator of the
    passes): nothing is made before the render's size is checked."""
    if kind.stratified:
        rows = max(1, min(height, max_lanes // max(width * total, 1)))
        return (-(-height // rows), rows * total * width,
                (_Pass(row, min(rows, height - row), total) for row in range(0, height, rows)))
    cap = min(1 << max(0, (max_lanes // (width * height)).bit_length() - 1), BLOCK_LANES)
    parts = power_of_two_parts(total)
    return (sum(max(1, part // cap) for part in parts), min(parts[0], cap) * width * height,
            (_Pass(0, height, min(part, cap)) for part in parts for _ in range(max(1, part // cap))))


def render(scene: mi.Scene, spp: int | None = None, pixel_centers: bool = False, seed: int = 0,
           progress: bool = False, max_lanes: int = MAX_LANES,
           integrator: mi.Integrator | None = None,
           pass_seconds: float | None = PASS_SECONDS, target_error: float | None = None,
           adaptive: bool = False) -> mi.TensorXf:
    """Render the scene's first sensor (``spp`` overrides its sampler's count,
    rounded up as the sampler rounds it: :func:`sample_count`;
    ``pixel_centers`` takes one sample at each pixel centre instead;
    ``target_error`` renders until the lab vouches that the image's RMS
    error is at most that, with as many samples as that takes, or says it
    cannot; ``adaptive`` then spends them per pixel:
    :func:`mitsuba_phong.target.render_to_error`, which also says what it
    did).

    Passes keep what the sampler gives: the ``independent`` sampler's
    samples are split into passes of fewer samples (10 = 8 + 2), those of a
    sampler that stratifies a pixel's samples within one pass (stratified,
    multijitter, orthogonal, ldsampler) into bands of rows, each with all
    the samples (:attr:`mitsuba_phong.samplers.Sampler.stratified`). Each pass
    has its own seed (:func:`pass_seed`; the first, ``seed`` itself, so a
    render of one pass is ``mi.render``'s), and the passes are combined in a
    fixed order. A split render is the unsplit one in expectation for every
    reconstruction filter: a band is rendered with the filter's reach
    (⌈radius − ½⌉ rows) of margin on either side and only its own rows
    kept, so each of its pixels gets every sample the filter reaches; passes
    by samples with a filter other than the box add their sums of weighted
    samples and of weights and are developed once (a box filter's weights
    per pixel are its sample count, so its passes are a weighted mean of
    developed images, as before).

    Reproducible: with a box filter the result is bitwise the same on every
    run and from any thread (on the CPU) where each pass's count is a power
    of two of at most BLOCK_LANES, which :func:`reproducible` explains: always
    for the independent sampler. Wider filters spread samples over
    neighbouring pixels and stay ~1 ulp apart between runs.

    Large renders are split into passes of at most ``max_lanes`` pixel
    samples (down to one sample per pixel or one row), so memory stays bounded.

    Long renders are also split by time, so that Ctrl-C is honoured within
    about ``pass_seconds``: when a pass exceeds ``FIRST_PASS_LANES`` pixel
    samples, the first is cut down to that size to measure the speed, and
    every later pass over ``FIRST_PASS_LANES`` that would take longer than
    ``pass_seconds`` at the speed of the pass before it is halved (its
    other half follows it: counts stay powers of two). Such a split depends
    on the machine's speed, so the bitwise guarantee above then holds
    between runs that split alike (same passes in the same order); runs
    split differently give two samples of the same image, equal up to
    noise. Renders whose passes are at most ``FIRST_PASS_LANES`` pixel
    samples are split by size only, on any machine and under any load, as
    are all renders with ``pass_seconds=None`` (bitwise reproducible at any
    size; Ctrl-C then waits for the pass).

    ``progress`` shows a progress bar over the pixel samples. ``integrator``
    replaces the scene's (one of them is needed). Every argument passes its
    gate (:mod:`mitsuba_phong.arguments`) first, and the render's size
    (:mod:`mitsuba_phong.memory`) before any pass is planned."""
    scene, seed = arguments.check_scene(scene), arguments.check_seed(seed)
    integrator = arguments.check_integrator(scene, integrator)
    max_lanes = arguments.whole(max_lanes, "max_lanes", "a positive integer", 1, memory.MAX_ELEMENTS)
    if pass_seconds is not None:
        pass_seconds = arguments.real(pass_seconds, "pass_seconds", "None or a positive number of seconds",
                                      math.ulp(0.0))
    sensor = scene.sensors()[0]
    validate.check_film(sensor.film())
    if target_error is not None:
        if spp is not None or pixel_centers:
            raise ValueError("target_error chooses the samples itself: give it without spp and pixel_centers")
        return render_to_error(scene, target_error, seed, progress, integrator, adaptive=adaptive).image
    if adaptive:
        raise ValueError("adaptive chooses where the samples of a target_error render go: give target_error")
    if pixel_centers:
        sample_count(sensor, spp)  # checked all the same
        return render_pixel_centers(scene, seed, integrator)
    with _scene_lock(scene):
        total = sample_count(sensor, spp)  # in the lock: a render of the scene sets its sampler's count
        sampler, film = sensor.sampler(), sensor.film()
        kind = samplers.of(sampler)
        scene_spp = sampler.sample_count()
        width, height = (int(v) for v in film.crop_size())
        count, largest, planned = _plan(kind, total, width, height, max_lanes)
        memory.check_render(sensor, integrator, largest, images=3 if count > 1 else 1)
        pending = []  # halves of a pass split by time, the next last; then the planned passes
        crop = mi.traverse(sensor)
        offset, size = mi.ScalarPoint2u(film.crop_offset()), mi.ScalarVector2u(film.crop_size())
        box = film.rfilter().class_name() == "BoxFilter"
        # rows beyond a band that a sample can reach with the filter (box: none)
        margin = 0 if box else math.ceil(film.rfilter().radius() - 0.5)
        raw_sums = False  # whether image holds sums of weighted samples, to be developed
        seconds_per_lane = None  # of the pass before, once one ran
        image, cropped = None, False
        bar = tqdm(total=total * width * height, desc="render", unit=" samples", unit_scale=True,
                   disable=not progress or count == 1)
        try:
            k = 0
            while (step := pending.pop() if pending else next(planned, None)) is not None:
                interrupts.check()  # a safe point: between passes
                if pass_seconds is not None:
                    lanes = (FIRST_PASS_LANES if seconds_per_lane is None
                             else max(pass_seconds / max(seconds_per_lane, 1e-12), FIRST_PASS_LANES))
                    while step.divisible(kind.stratified) and step.rows * step.spp * width > lanes:
                        step, rest = step.halves(kind.stratified)
                        pending.append(rest)  # the other half, right after
                start = time.perf_counter()
                banded = step.rows != height
                if banded:  # the band and a filter's reach of margin as the film's crop window
                    top, bottom = max(0, step.row - margin), min(height, step.row + step.rows + margin)
                    crop["film.crop_offset"] = mi.ScalarPoint2u(offset[0], offset[1] + top)
                    crop["film.crop_size"] = mi.ScalarVector2u(width, bottom - top)
                    crop.update()
                    cropped = True
                seed_k = pass_seed(seed, k)
                whole = not banded and step.spp == total  # the render in one pass
                if banded or whole or box:
                    pass_image = mi.render(scene, sensor=sensor, integrator=integrator, spp=step.spp, seed=seed_k)
                if banded:  # the band's own rows of the whole image
                    channels = pass_image.shape[2]
                    if image is None:
                        image = mi.TensorXf(dr.zeros(mi.Float, height * width * channels),
                                            shape=(height, width, channels))
                    values = dr.arange(mi.UInt32, step.rows * width * channels)
                    own = dr.gather(mi.Float, pass_image.array, values + (step.row - top) * width * channels)
                    band = values + step.row * width * channels
                    dr.scatter(image.array, own, band)  # in place: .array is the tensor's
                elif whole:
                    image = pass_image
                elif box:  # each pixel's weights sum to its samples: a weighted mean of the passes
                    weighted = pass_image * (step.spp / total) if step.spp != total else pass_image
                    image = weighted if image is None else image + weighted
                else:  # any other filter: the passes' sums of weighted samples and of weights, added
                    integrator.render(scene, sensor, seed=seed_k, spp=step.spp, develop=False)
                    raw = film.develop(raw=True)
                    image = raw if image is None else image + raw
                    raw_sums = True
                # evaluate now: a lazy sum would keep every pass's image alive
                # (3840×2160 in 32 passes: 6.5 GB peak instead of ~2)
                dr.eval(image)
                seconds_per_lane = (time.perf_counter() - start) / (step.rows * step.spp * width)
                bar.update(step.rows * step.spp * width)
                k += 1
            if raw_sums and image is not None:  # developed once, as one render of all the samples
                film.prepare(integrator.aov_names())
                film.put_block(mi.ImageBlock(image, film.crop_offset(), film.rfilter(), border=False))
                image = film.develop()
        finally:
            bar.close()
            sampler.set_sample_count(scene_spp)
            if cropped:
                crop["film.crop_offset"], crop["film.crop_size"] = offset, size
                crop.update()
    return image


def render_to_error(scene: mi.Scene, target_error: float, seed: int = 0, progress: bool = False,
                    integrator: mi.Integrator | None = None, adaptive: bool = False, **limits):
    """:func:`mitsuba_phong.target.render_to_error` (the loop and the rule
    that vouches live there) with the uniform strategy, whose batches are
    :func:`render` calls, or (``adaptive``) :mod:`mitsuba_phong.adaptive`'s."""
    from . import adaptive as per_pixel
    from . import target

    strategy = per_pixel.Adaptive if adaptive else target.Uniform.of(render)
    return target.render_to_error(scene, target_error, seed, progress, integrator, strategy=strategy, **limits)
