"""The adaptive strategy of a render to a target error
(:func:`mitsuba_phong.rendering.render_to_error` with ``adaptive=True``; the
loop and the rule that vouches are :mod:`mitsuba_phong.target`): the samples are spent per pixel where the
error is, as Cycles' noise threshold and Arnold's adaptive antialiasing do
(neither Mitsuba nor pbrt-v4 has it).

With n_p samples at pixel p, pixel p adds σ_p²/n_p to the mean squared
error (σ_p² the variance of one of its samples); for a given total that sum
is least where n_p ∝ σ_p (a Lagrange multiplier). Each round renders
BATCHES fresh batches at counts chosen from every earlier round's samples
(the first round: a uniform MIN_SPP), so that the batches' spread estimates
the image's error as a uniform render's does (estimating from the samples
that chose the counts reads too low: in a first version the true error
exceeded E in 44% of 200 runs). σ_p² is each pixel's pooled estimate
(degrees of freedom of every round) shrunk towards a prior, the image's
mean σ² with one round's weight, then averaged over the 3×3 neighbourhood:
a pixel whose samples all landed on one side of an edge (zero variance)
keeps the prior's share, and no pixel takes fewer than FLOOR times the
mean count, so no pixel is frozen at its pilot's count (before issue 27 such
pixels kept 1 sample a half and held 91% of the true error of a
path-traced scene). Every pixel is in every batch, so the estimate covers
every pixel's error.

A round's samples are one launch of the integrator over every pixel's
lanes: camera rays through a jittered grid of the pixel's samples (counts
per batch are powers of two), the sampler ``independent`` for the rest (a
stratifying sampler's stratification of the light or occlusion rays is
lost: where noise is everywhere, as under the path tracer, adaptive takes
more samples than a uniform multijitter render), added up per pixel on the
host in float64, in lane order (bitwise reproducible). Box filters only
(each sample in one pixel), RGB films: alpha is a 4-spp ``mi.render``'s.
Where it pays: ``benchmarks/target_error.py`` measures it."""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np

from . import interrupts, io, memory, samplers, target

__all__ = ["Adaptive", "FLOOR", "MAX_GROWTH"]

#: A pixel's count is at most this many times the samples known there (the
#: reach of a prediction from them).
MAX_GROWTH = 16
#: No pixel's count is below this share of the mean count.
FLOOR = 0.25
#: Most lanes of one launch (a batch's pixel samples).
MAX_LANES = 1 << 22


class Adaptive:
    """The per-pixel strategy of :func:`mitsuba_phong.target.render_to_error`."""

    def __init__(self, scene, integrator, seed: int, max_spp: int):
        self.scene, self.integrator, self.seed = scene, integrator, seed
        self.sensor = scene.sensors()[0]
        self.film = self.sensor.film()
        _check_film(self.film)
        self.kind = samplers.of(self.sensor.sampler())
        self.spp_before = self.sensor.sampler().sample_count()  # mi.render(spp=4) leaves 4
        self.name = f"adaptive {self.kind.name}"
        width, height = (int(v) for v in self.film.crop_size())
        self.shape = (height, width)
        self.cap = 1 << max(max_spp // target.BATCHES, 1).bit_length() - 1  # a power of two
        self.counts = np.zeros(self.shape, np.int64)  # per batch, this round
        self.variance = np.zeros(self.shape)  # pooled per-sample variance (over channels) ...
        self.dof = np.zeros(self.shape)  # ... and its degrees of freedom
        self.known = np.zeros(self.shape, np.int64)  # samples rendered at each pixel
        self.colours = None

    @property
    def count(self) -> float:
        return float(self.counts.mean())

    def first(self, min_spp: int) -> np.ndarray:
        per_batch = 1 << max(-(-min_spp // target.BATCHES) - 1, 0).bit_length()
        return np.full(self.shape, min(per_batch, self.cap), np.int64)

    def render(self, rnd: int, counts: np.ndarray) -> float:
        """Fresh batches at ``counts`` per batch; their spread joins the
        pooled variance the next counts are chosen from."""
        self.counts = counts
        sums = [_pixel_sums(self.scene, self.sensor, self.integrator, counts,
                            samplers.pass_seed(self.seed, f"batch{j}/round{rnd}")) for j in range(target.BATCHES)]
        self.colours = np.array(sums) / counts[None, ..., None]
        k = target.BATCHES
        spread = ((self.colours - self.colours.mean(axis=0)) ** 2).sum(axis=(0, -1)) / (k - 1)
        self.variance = (self.variance * self.dof + spread * counts * (k - 1)) / (self.dof + k - 1)
        self.dof += k - 1
        self.known += k * counts
        return float(k * counts.mean())

    def next_count(self, history, aim: float, spikes: bool) -> np.ndarray:
        counts = _counts(self.variance, self.dof, self.known, aim, self.counts, self.cap, spikes)
        if np.array_equal(counts, self.counts):  # the bound is over its aim: more than the same
            counts = np.minimum(2 * counts, self.cap)
        return counts

    def at_most(self) -> bool:
        return bool(self.counts.min() >= self.cap)

    def image(self):
        colours = self.colours.mean(axis=0).astype(np.float32)
        if self.film.base_channels_count() == 3:
            return mi.TensorXf(colours)
        # alpha: one 4-spp render of Mitsuba's (4 lanes a pixel)
        image = np.array(mi.render(self.scene, sensor=self.sensor, integrator=self.integrator, spp=4,
                                   seed=samplers.pass_seed(self.seed, "alpha")), dtype=np.float32)
        self.sensor.sampler().set_sample_count(self.spp_before)
        image[..., :3] = colours
        return mi.TensorXf(image)


def _check_film(film) -> None:
    """Box filters (each sample lands in its pixel) and RGB films only."""
    if film.rfilter().class_name() != "BoxFilter":
        raise ValueError(f"adaptive sampling needs a box filter (each sample in one pixel); the film has a "
                         f"{film.rfilter().class_name()} (add <rfilter type=\"box\"/> to the film)")
    found = io.pixel_format(film)
    if found not in ("rgb", "rgba"):
        raise ValueError(f"adaptive sampling needs an RGB film (pixel_format rgb or rgba); this one's is {found}")


def _counts(variance, dof, known, aim: float, before, cap: int, spikes: bool = False) -> np.ndarray:
    """Per batch, the samples each pixel takes in the next round: n_p ∝ σ_p
    for an error of ``aim`` over all the batches, σ_p² the pooled
    ``variance`` (``dof`` degrees of freedom) shrunk towards the image's
    mean with BATCHES − 1 degrees of freedom, averaged over the 3×3
    neighbourhood; at least FLOOR times the mean, what it took ``before``
    and (``spikes``) twice that, at most MAX_GROWTH times the ``known``
    samples, powers of two up to ``cap``."""
    prior = target.BATCHES - 1
    shrunk = (variance * dof + variance.mean() * prior) / (dof + prior)
    padded = np.pad(shrunk, 1, mode="edge")
    smooth = sum(padded[1 + dy: padded.shape[0] - 1 + dy, 1 + dx: padded.shape[1] - 1 + dx]
                 for dy in (-1, 0, 1) for dx in (-1, 0, 1)) / 9
    sigma = np.sqrt(smooth)
    wanted = sigma * sigma.sum() / (3 * sigma.size * aim ** 2) / target.BATCHES
    wanted = np.maximum(wanted, FLOOR * wanted.mean())
    floor = np.maximum(before * (2 if spikes else 1), 1)
    wanted = np.clip(np.ceil(wanted), floor, np.maximum(MAX_GROWTH * known // target.BATCHES, floor))
    counts = 2 ** np.ceil(np.log2(wanted))
    return np.minimum(counts, cap).astype(np.int64)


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
                          samplers.pass_seed(seed, begin))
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
