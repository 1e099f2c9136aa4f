"""Renders to a target error that spend the samples where the error is:
adaptive sampling per pixel, as Cycles' noise threshold and Arnold's
adaptive antialiasing do (neither Mitsuba nor pbrt-v4 has it).

The error of an image (:mod:`mitsuba_phong.error`) is the RMS over its
pixels and colour channels; with n_p samples at pixel p, pixel p adds
σ_p²/n_p to the mean squared error, σ_p² the variance of one of its
samples. For a given total of samples that sum is least where n_p ∝ σ_p
(a Lagrange multiplier), and a uniform count spends P·Σσ_p²/(Σσ_p)² times
as many samples for the same error: measured from 32 renders of 16 spp at
128², 21× on the sphere, 9× on shininess, 30× on ambient, 24× on
textured — their error sits at silhouettes and texture edges — and 1.2×
on sphere_on_plane under the path tracer, whose noise is everywhere.

:func:`render_to_error` first renders a pilot: two independent uniform
half images with the scene's sampler (2 samples each). Each pixel's σ_p is
estimated from ((A − B)/2)² times its count, averaged over its 3×3
neighbourhood (one pixel's estimate has one degree of freedom a channel),
and the counts are set to n_p = σ_p·Σσ/(3·P·(0.9·E)²) per half (at least
1, at most MAX_GROWTH times the samples known there). Then a round renders
two fresh half images at those counts and estimates the image's error by
RMS((A − B)/2), as a uniform render's: honest because the halves are drawn
after their counts are chosen (estimating from samples that chose the
counts reads too low: in a first version, which added samples to the
pilot's, the true error exceeded E in 44% of 200 runs, and 3.1·E at worst).
It stops at the first round whose estimate is at most E; otherwise that
round's samples join what the next counts are chosen from. A round's
samples are one launch of the integrator over every pixel's lanes: camera
rays through a jittered grid of the pixel's samples, added up per pixel on
the host in float64, in lane order (bitwise reproducible). Box filters
only (each sample in one pixel), RGB films: the colour channels are the
last round's halves, alpha and AOVs the pilot's."""

from __future__ import annotations

import math
import time

import drjit as dr
import mitsuba as mi
import numpy as np
from tqdm import tqdm

from . import arguments, error, interrupts, io, memory, rendering, samplers
from .rendering import Estimate

__all__ = ["MAX_GROWTH", "render_to_error"]

#: A pixel's count is at most this many times the samples known there (the
#: reach of a prediction from them).
MAX_GROWTH = 16
#: Most lanes of one launch (a half's pixel samples).
MAX_LANES = 1 << 22


def render_to_error(scene: mi.Scene, target_error: float, seed: int = 0, progress: bool = False,
                    integrator: mi.Integrator | None = None) -> Estimate:
    """The scene rendered until its estimated RMS error is at most
    ``target_error``, with the samples spent per pixel (module docstring).
    Returns an :class:`mitsuba_phong.rendering.Estimate` whose ``spp`` is
    the mean count a pixel took in the image (both halves). Passes as
    :func:`mitsuba_phong.rendering.render`."""
    target = error.check_target(target_error)
    scene, seed = arguments.check_scene(scene), arguments.check_seed(seed)
    sensor = scene.sensors()[0]
    film = sensor.film()
    _check_film(film)
    integrator = arguments.check_integrator(scene, integrator)
    start = time.perf_counter()
    # ------------------------------------------------ the pilot: where the noise is
    kind = samplers.of(sensor.sampler())
    first = kind.rounded(rendering.FIRST_SPP)
    pilot = [rendering.render(scene, spp=first, integrator=integrator, seed=rendering.pass_seed(seed, f"pilot{j}"))
             for j in (0, 1)]
    known = [error.colour_channels(half, film) * first for half in pilot]  # sums of the samples so far
    height, width = known[0].shape[:2]
    known_counts = np.full((height, width), first, dtype=np.int64)
    # ------------------------------------------------ rounds: fresh halves at the counts the noise asks for
    counts = np.zeros((height, width), dtype=np.int64)
    rounds = 0
    bar = tqdm(desc="render to error", unit=" round", disable=not progress)
    try:
        while True:
            interrupts.check()  # a safe point: between rounds
            counts = _counts(_squared_difference(known, known_counts), known_counts, rendering.AIM * target, counts)
            # the image's halves are drawn after their counts are chosen, so
            # their difference estimates its error as a uniform render's does
            sums = [_pixel_sums(scene, sensor, integrator, counts,
                                rendering.pass_seed(seed, f"half{j}/round{rounds}")) for j in (0, 1)]
            rounds += 1
            estimate = math.sqrt(_squared_difference(sums, counts).mean() / 3)
            bar.update(1)
            bar.set_postfix(spp=f"{2 * counts.mean():.1f}", error=f"{estimate:.3g}")
            if estimate <= target or counts.max() * 2 >= rendering.MAX_SPP:
                break
            known = [k + s for k, s in zip(known, sums)]  # what the next counts are chosen from
            known_counts = known_counts + counts
    finally:
        bar.close()
    image = np.array((pilot[0] + pilot[1]) * 0.5, dtype=np.float32)  # alpha and AOVs: the pilot's
    image[..., :3] = ((sums[0] + sums[1]) / (2 * counts[..., None])).astype(np.float32)
    return Estimate(mi.TensorXf(image), float(2 * counts.mean()), estimate, target, f"adaptive {kind.name}",
                    rounds, time.perf_counter() - start)


def _squared_difference(sums, counts) -> np.ndarray:
    """((A − B)/2)² per pixel, summed over the colour channels, of two halves
    given as sums of ``counts`` samples."""
    return (((sums[0] - sums[1]) / (2 * counts[..., None])) ** 2).sum(axis=-1)


def _check_film(film) -> None:
    """Box filters (each sample lands in its pixel) and RGB films only."""
    if film.rfilter().class_name() != "BoxFilter":
        raise ValueError(f"adaptive sampling needs a box filter (each sample in one pixel); the film has a "
                         f"{film.rfilter().class_name()} (add <rfilter type=\"box\"/> to the film)")
    found = io.pixel_format(film)
    if found not in ("rgb", "rgba"):
        raise ValueError(f"adaptive sampling needs an RGB film (pixel_format rgb or rgba); this one's is {found}")


def _counts(squared: np.ndarray, known: np.ndarray, aim: float, before: np.ndarray) -> np.ndarray:
    """Per half, the samples each pixel takes in the next round: n_p ∝ σ_p
    for an error of ``aim``, σ_p² estimated from ``squared`` (the per-pixel
    ((A − B)/2)² of halves of ``known`` samples, summed over channels) times
    ``known``, averaged over the 3×3 neighbourhood; at least 1 and at least
    what it took ``before``, at most MAX_GROWTH times ``known`` (the
    prediction's reach), powers of two (jittered grids), at most MAX_SPP/2."""
    variance = squared * known
    padded = np.pad(variance, 1, mode="edge")
    smooth = sum(padded[1 + dy: padded.shape[0] - 1 + dy, 1 + dx: padded.shape[1] - 1 + dx]
                 for dy in (-1, 0, 1) for dx in (-1, 0, 1)) / 9
    sigma = np.sqrt(smooth)
    wanted = sigma * sigma.sum() / (3 * sigma.size * aim ** 2)
    floor = np.maximum(before, 1)
    wanted = np.clip(np.ceil(wanted), floor, np.maximum(MAX_GROWTH * known, floor))
    counts = 2 ** np.ceil(np.log2(wanted))
    return np.minimum(counts, rendering.MAX_SPP // 2).astype(np.int64)


def _pixel_sums(scene, sensor, integrator, extra: np.ndarray, seed: int) -> np.ndarray:
    """The sums of ``extra[y, x]`` new samples at every pixel, colour only,
    (H, W, 3) float64: lanes pixel after pixel, each pixel's samples on a
    jittered grid (g_x × g_y = its count, a power of two), in launches of at
    most MAX_LANES lanes."""
    height, width = extra.shape
    pixels = np.flatnonzero(extra)
    per_pixel = extra.ravel()[pixels]
    out = np.zeros((height * width, 3))
    ends = np.cumsum(per_pixel)
    begin = 0
    while begin < len(pixels):
        interrupts.check()
        # as many pixels as fit in one launch (at least one)
        stop = max(begin + 1, int(np.searchsorted(ends, (ends[begin - 1] if begin else 0) + MAX_LANES, "right")))
        chosen, counts = pixels[begin:stop], per_pixel[begin:stop]
        lanes = int(counts.sum())
        memory.check_memory(width, height, block_channels=0, image_channels=3, images=1, lanes=lanes)
        colour = _samples(scene, sensor, integrator, chosen, counts, width, height, lanes,
                          rendering.pass_seed(seed, begin))
        offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
        out[chosen] += np.add.reduceat(colour.astype(np.float64), offsets, axis=0)
        begin = stop
    return out.reshape(height, width, 3)


def _samples(scene, sensor, integrator, chosen, counts, width, height, lanes: int, seed: int) -> np.ndarray:
    """The colours (lanes, 3) of ``counts[i]`` samples at pixel ``chosen[i]``
    each, lane after lane."""
    pixel = np.repeat(chosen, counts)
    count = np.repeat(counts, counts)
    within = np.arange(lanes) - np.repeat(np.cumsum(counts) - counts, counts)  # the sample's index in its pixel
    # The sampler's wavefront size is a constant of the kernel: launches of
    # 1, 1.25, 1.5 or 1.75 times a power of two lanes share a few kernels
    # (the lanes past ``lanes`` repeat the first and are dropped)
    quantum = 1 << max(lanes.bit_length() - 3, 0)
    padded = -(-lanes // quantum) * quantum
    pixel, count, within = (np.concatenate([a, np.full(padded - lanes, a[0])]) for a in (pixel, count, within))
    grid_x = 1 << ((np.log2(count).astype(np.int64) + 1) // 2)  # g_x ≥ g_y, g_x·g_y = count
    grid_y = count // grid_x
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(dr.opaque(mi.UInt32, seed), padded)  # opaque: one kernel for every seed
    cell = mi.Point2f(_upload(within % grid_x), _upload(within // grid_x))
    jitter = (cell + sampler.next_2d()) / mi.Point2f(_upload(grid_x), _upload(grid_y))
    position = mi.Point2f(_upload(pixel % width), _upload(pixel // width)) + jitter
    aperture = sampler.next_2d() if sensor.needs_aperture_sample() else mi.Point2f(0.5)
    shutter = sensor.shutter_open() + (sampler.next_1d() * sensor.shutter_open_time()
                                       if sensor.shutter_open_time() > 0 else 0.0)
    # the sensor maps [0, 1]² onto the crop window, as in Mitsuba's own render loop
    ray, weight = sensor.sample_ray(shutter, 0.5, position / mi.Point2f(width, height), aperture)
    radiance, _, _ = integrator.sample(scene, sampler, ray)
    colour = mi.Color3f(radiance * weight)
    return np.array(colour).T[:lanes]  # drjit gives (3, lanes)


def _upload(values: np.ndarray) -> mi.Float:
    """``values`` as a drjit array, from memory aligned to 64 bytes: drjit
    reads a numpy array's memory where it is, and a kernel that reads memory
    of another alignment is another kernel (compiled anew: 130 ms a round)."""
    values = values.astype(np.float32)
    buffer = np.empty(values.nbytes + 64, np.uint8)
    start = -buffer.ctypes.data % 64
    aligned = buffer[start:start + values.nbytes].view(np.float32)
    aligned[:] = values
    array = mi.Float(aligned)
    dr.eval(array)
    return array
