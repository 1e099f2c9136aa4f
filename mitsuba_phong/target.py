"""Renders to a target error: one loop, two strategies of spending the
samples (uniform: every pixel the same count; adaptive: per pixel,
:mod:`mitsuba_phong.adaptive`), and the rule that says when the lab can
vouch for the error.

Each round renders BATCHES independent images (batches: seeds of their own)
and the image is their mean. Its mean squared error (over pixels and colour
channels, :mod:`mitsuba_phong.error`) is estimated without bias by the
batches' spread, Σ_k (B_k − B̄)² / (K(K − 1)) averaged over the values
(:func:`assess`), and the estimate's own spread by the jackknife over the
batches (leave one batch out at a time): the lab vouches for E only where

- the upper confidence bound, estimate + T_95 · its jackknife standard error
  (Student's t, K − 1 degrees of freedom, one-sided 95%), is at most E, in
  RMS;
- the render took at least ``min_spp`` samples per pixel (MIN_SPP: a
  feature covering a share q of a pixel is missed by all of its n samples
  with probability (1 − q)^n, under 5% for q ≥ 3/n: MIN_SPP = 32 sees any
  feature of a tenth of a pixel or more, whatever its brightness);
- at most SPIKE_LIMIT of the estimated error sits in pixels where one batch
  alone holds SPIKE_SHARE or more of the spread (a sample far above its
  pixel's mean, seen once: a spark smaller than a pixel, whose true
  contribution one sighting cannot tell).

A render that cannot meet all three within ``max_spp`` samples per pixel
stops and says so (:attr:`Estimate.vouched` False, its ``why`` in one line;
the command line's exit status 3); it never reads "reached". What no sample
saw, no estimate can: a feature below 3/n of a pixel may be missed without a
word (the rule of three).

The uniform strategy's batches of the ``independent`` sampler gain samples
round by round; a stratifying sampler's are rendered anew at the new count
(its stratification spans one render). The adaptive strategy renders fresh
batches at counts chosen from every earlier round (so the estimate is that
of samples that did not choose their own counts). Each round's count is
predicted from the bounds so far by the error's decay n^−α (α = ½, or fitted
between ½ and 1 for the stratifying samplers), aiming at AIM·E."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import drjit as dr
import mitsuba as mi
import numpy as np
from tqdm import tqdm

from . import arguments, error, interrupts, samplers

__all__ = ["BATCHES", "Estimate", "MAX_SPP", "MIN_SPP", "assess", "render_to_error"]

#: Independent batches a round renders: the estimate's spread is known from them.
BATCHES = 8
#: Student's t quantile, one-sided 95%, BATCHES − 1 = 7 degrees of freedom.
T_95 = 1.895
#: Fewest samples per pixel (all batches) of a render the lab vouches for.
MIN_SPP = 32
#: Most samples per pixel a render to a target error takes (all batches).
MAX_SPP = 1 << 16
#: A pixel is a spike where one batch holds this share of its spread (one
#: batch alone off the others' common value holds (K − 1)/K = 0.875).
SPIKE_SHARE = 0.75
#: Most of the estimated squared error that may sit in spikes, where their
#: effective count ((Σ s)² / Σ s² of their spreads s) is below SPIKE_PIXELS.
SPIKE_LIMIT, SPIKE_PIXELS = 0.2, 16
#: Largest growth of the samples from one round to the next; before a
#: stratifying sampler's decay is fitted, the smaller one.
MAX_GROWTH, FIRST_GROWTH = 16, 4
#: Rounds aim this far below the target.
AIM = 0.9


@dataclass
class Estimate:
    """A render to a target error: the ``image``, the ``spp`` it took (all
    batches; the mean over pixels where adaptive), its ``error`` as
    estimated and the ``bound`` (95% upper confidence bound) on it, both
    RMS, the ``target``, the ``sampler``'s name, the ``rounds`` and
    ``seconds``; ``vouched`` says whether the lab vouches for the target
    (module docstring), ``why`` in words where it does not."""

    image: mi.TensorXf
    spp: float
    error: float
    bound: float
    target: float
    sampler: str
    rounds: int
    seconds: float
    vouched: bool
    why: str = ""

    @property
    def reached(self) -> bool:
        """The target vouched for (an estimate under it alone is not)."""
        return self.vouched

    def __str__(self):
        outcome = "" if self.vouched else f"; cannot vouch for RMS error {self.target:.3g}: {self.why}"
        return (f"estimated RMS error {self.error:.3g} (target {self.target:.3g}) with the {self.sampler} "
                f"sampler, {self.spp:.6g} samples per pixel in {self.rounds} round"
                f"{'s' if self.rounds != 1 else ''}, {self.seconds:.2f} s, 95% bound {self.bound:.3g}{outcome}")


@dataclass
class Assessment:
    """What a round's batches say: the RMS ``error`` estimate, its 95%
    ``bound`` and the ``spikes`` (share of the squared estimate in pixels
    one batch dominates, where they are few; else 0)."""

    error: float
    bound: float
    spikes: float


def assess(batches: np.ndarray) -> Assessment:
    """The error of the mean of ``batches`` (K, height, width, channels),
    independent renders of the scene with equal counts at each pixel: the
    unbiased MSE estimate, its jackknife standard error over the batches
    (each leave-one-out estimate scaled by (K − 1)/K to the K-batch mean's
    error), the bound, and the spikes (module docstring)."""
    k = batches.shape[0]
    b = np.asarray(batches, np.float64)
    mean = b.mean(axis=0)
    deviations = ((b - mean) ** 2).sum(axis=-1)  # (K, H, W): over the channels
    spread = deviations.sum(axis=0)  # (H, W)
    values = b[0].size
    mse = spread.sum() / (k * (k - 1) * values)
    total, squares = b.sum(axis=0), (b ** 2).sum(axis=0)
    leave_out = np.empty(k)
    for j in range(k):  # Σ over k ≠ j of squared deviations from their own mean
        rest = (squares - b[j] ** 2) - (total - b[j]) ** 2 / (k - 1)
        leave_out[j] = rest.sum() / ((k - 1) * (k - 2) * values) * (k - 1) / k
    se = math.sqrt((k - 1) / k * ((leave_out - leave_out.mean()) ** 2).sum())
    share = deviations.max(axis=0) / np.maximum(spread, 1e-300)
    spiky = spread[share >= SPIKE_SHARE]
    # many spikes (an edge's pixels at a few samples a batch) add up to a
    # steady sum: only few of them, by their effective count, unsettle it
    few = spiky.size and spiky.sum() ** 2 / (spiky ** 2).sum() < SPIKE_PIXELS
    spikes = float(spiky.sum() / spread.sum()) if few and spread.sum() > 0 else 0.0
    return Assessment(math.sqrt(mse), math.sqrt(mse + T_95 * se), spikes)


class Uniform:
    """Every pixel the same count per batch: batches are calls of
    ``render`` (:func:`mitsuba_phong.rendering.render`; :meth:`of` gives the
    strategy for one)."""

    render_image = None

    @classmethod
    def of(cls, render):
        """The strategy whose batches ``render`` renders."""
        return type(cls.__name__, (cls,), {"render_image": staticmethod(render)})

    def __init__(self, scene, integrator, seed: int, max_spp: int):
        self.scene, self.integrator, self.seed = scene, integrator, seed
        self.film = scene.sensors()[0].film()
        self.kind = samplers.of(scene.sensors()[0].sampler())
        self.name = self.kind.name
        self.cap = largest_count(self.kind, max(max_spp // BATCHES, 1))
        self.count, self.sums, self.colours = 0, None, None  # per batch; image sums; (K, H, W, C)

    def first(self, min_spp: int) -> int:
        return min(self.kind.rounded(max(-(-min_spp // BATCHES), 1)), self.cap)

    def render(self, rnd: int, count: int) -> float:
        """Round ``rnd``: every batch to ``count`` samples (independent: that
        many more). Returns the samples per pixel of the image."""
        add = self.kind.stratified or self.colours is None
        new = count if add else count - self.count
        images = [self.render_image(self.scene, spp=new, integrator=self.integrator,
                                    seed=samplers.pass_seed(self.seed, f"batch{j}/round{rnd}")) for j in range(BATCHES)]
        colours = np.array([error.colour_channels(image, self.film) for image in images])
        weighted = sum(images[1:], images[0]) * new
        if add:
            self.colours, self.sums = colours, weighted
        else:  # more samples of the same batches
            self.colours = (self.colours * self.count + colours * new) / count
            self.sums = self.sums + weighted
        dr.eval(self.sums)
        self.count = count
        return BATCHES * count

    def next_count(self, history, aim: float, spikes: bool) -> int:
        n = self.count
        needed = _needed(history, aim, fitted=self.kind.stratified)
        growth = FIRST_GROWTH if self.kind.stratified and len(history) == 1 else MAX_GROWTH
        needed = max(min(needed, growth * n), 4 * n if spikes else n + 1)
        return largest_count(self.kind, needed, self.cap)

    def at_most(self) -> bool:
        return self.count >= self.cap

    def image(self):
        return self.sums * (1 / (BATCHES * self.count))


def largest_count(kind: samplers.Sampler, n: int, cap: int | None = None) -> int:
    """``n`` rounded up as the sampler takes it, unless that passes ``cap``:
    then the largest count it takes up to ``cap``."""
    cap = n if cap is None else cap
    if kind.rounded(min(n, cap)) <= cap:
        return kind.rounded(min(n, cap))
    while cap > 1 and kind.rounded(cap) > cap:
        cap -= 1
    return cap


def render_to_error(scene: mi.Scene, target_error: float, seed: int = 0, progress: bool = False,
                    integrator: mi.Integrator | None = None, *, strategy,
                    min_spp: int = MIN_SPP, max_spp: int = MAX_SPP) -> Estimate:
    """The scene rendered until the lab vouches that its RMS error is at
    most ``target_error`` (module docstring), or until ``max_spp`` samples
    per pixel, saying why it cannot. ``strategy`` spends the samples
    (:meth:`Uniform.of`, :class:`mitsuba_phong.adaptive.Adaptive`: box
    filters, RGB films); :func:`mitsuba_phong.rendering.render_to_error`
    chooses it, as ``render(target_error=, adaptive=)`` and the command line
    do."""
    target = error.check_target(target_error)
    scene, seed = arguments.check_scene(scene), arguments.check_seed(seed)
    integrator = arguments.check_integrator(scene, integrator)
    min_spp = arguments.whole(min_spp, "min_spp", "a positive integer", 1, MAX_SPP)
    max_spp = arguments.whole(max_spp, "max_spp", "a positive integer", BATCHES, 1 << 24)
    strategy = strategy(scene, integrator, seed, max_spp)
    start = time.perf_counter()
    history, count, rnd = [], strategy.first(min_spp), 0
    bar = tqdm(desc="render to error", unit=" round", disable=not progress)
    try:
        while True:
            interrupts.check()  # a safe point: between rounds
            spp = strategy.render(rnd, count)
            rnd += 1
            found = assess(strategy.colours)
            history.append((strategy.count, found.bound))
            bar.update(1)
            bar.set_postfix(spp=f"{spp:.4g}", bound=f"{found.bound:.3g}")
            spiky = found.spikes > SPIKE_LIMIT
            if found.bound <= target and spp >= min_spp and not spiky:
                why = ""
                break
            if strategy.at_most():
                why = _why(found, target, spp, min_spp, spiky)
                break
            count = strategy.next_count(history, AIM * target, spiky)
    finally:
        bar.close()
    image = strategy.image()
    dr.eval(image)
    return Estimate(image, spp, found.error, found.bound, target, strategy.name, rnd,
                    time.perf_counter() - start, not why, why)


def _why(found: Assessment, target: float, spp: float, min_spp: int, spiky: bool) -> str:
    """Why the lab cannot vouch for ``target`` after ``spp`` samples, one line."""
    if spiky:
        return (f"{found.spikes:.0%} of the estimated error is in pixels whose samples one batch alone holds "
                f"(a feature smaller than a pixel, seen once) after {spp:.6g} samples per pixel")
    if spp < min_spp:
        return f"the sample limit {spp:.6g} is below the {min_spp} samples per pixel it takes"
    return f"its 95% bound {found.bound:.3g} is above it after {spp:.6g} samples per pixel, the limit"


def _needed(history, aim: float, fitted: bool) -> int:
    """Samples per batch at which the bound should fall to ``aim``, by
    error ∝ n^−α through the last round: α = ½, or (``fitted``) the slope
    between the last two rounds, kept within [0.5, 1]."""
    n, bound = history[-1]
    alpha = 0.5
    if fitted and len(history) > 1 and history[-2][1] > 0 and bound > 0 and history[-2][0] != n:
        slope = -math.log(bound / history[-2][1]) / math.log(n / history[-2][0])
        alpha = min(max(slope, 0.5), 1.0)
    if bound <= 0:
        return n
    # in logarithms: (bound/aim)^(1/α) overflows a float for the smallest aims
    return math.ceil(n * math.exp(min(math.log(max(bound / aim, 1.0)) / alpha, math.log(MAX_SPP))))
