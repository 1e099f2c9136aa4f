"""Mitsuba's samplers as the lab uses them, one object each: the sample
counts each takes and how a render splits into passes without losing what
the sampler gives.

Mitsuba rounds a count a sampler cannot take up to one it can (stratified
to squares, multijitter 32 to 35, …) and warns; the lab rounds first, the same
way, and says so (:meth:`Sampler.note`). ``independent`` draws every sample
on its own, so a render may add passes of fewer samples; the others
stratify a pixel's samples within one pass, so a render splits them by rows
instead (:attr:`Sampler.stratified`, :func:`mitsuba_phong.rendering.render`).

Counts pass :func:`mitsuba_phong.arguments.check_sample_count` before they
are rounded (1 to 2^31 − 1: an orthogonal sampler's search for a prime stays
short). Nothing here imports mitsuba: the scene layer and the command line
round counts before the renderer loads."""

from __future__ import annotations

import hashlib
import math

from .arguments import check_sample_count

__all__ = ["SAMPLERS", "Sampler", "named", "of", "pass_seed"]


def pass_seed(seed: int, k: int | str) -> int:
    """Seed of pass (or batch) k of a render: the caller's for the first
    pass (k = 0), then a hash of (seed, k), so that passes of different
    seeds do not share random numbers."""
    if k == 0:
        return seed
    digest = hashlib.blake2b(f"{seed}/{k}".encode(), digest_size=4).digest()
    return int.from_bytes(digest, "little")


class Sampler:
    """A Mitsuba sampler plugin: ``name`` (its XML type), ``class_name``
    (Mitsuba's), ``counts`` (the counts it takes, in words) and
    ``stratified`` (a pixel's samples are stratified within one pass)."""

    name = class_name = ""
    counts = "any count"
    stratified = True

    def rounded(self, n: int) -> int:
        """The sample count Mitsuba gives for ``n`` (checked: 1 to 2^31 − 1):
        the smallest it takes that is at least ``n``."""
        return self._round(check_sample_count(n, "a sample count"))

    def _round(self, n: int) -> int:
        return n

    def note(self, n: int) -> str | None:
        """What rounding ``n`` does, in words; None where it keeps it."""
        count = self.rounded(n)
        if count == n:
            return None
        return f"sampler '{self.name}' takes {self.counts}: {n} samples per pixel rounded up to {count}"

    def __repr__(self):
        return f"<sampler {self.name}>"


class Independent(Sampler):
    name, class_name = "independent", "IndependentSampler"
    stratified = False


class Stratified(Sampler):
    name, class_name, counts = "stratified", "StratifiedSampler", "square counts (1, 4, 9, 16, …)"

    def _round(self, n):
        return (math.isqrt(n - 1) + 1) ** 2  # the smallest square >= n


class Multijitter(Sampler):
    name, class_name = "multijitter", "MultijitterSampler"
    counts = "counts a·b with a = ⌊√n⌋ and b = ⌈n/a⌉ (…, 30, 35, 36, …)"

    def _round(self, n):
        a = math.isqrt(n)
        return a * -(-n // a)


class Orthogonal(Sampler):
    name, class_name, counts = "orthogonal", "OrthogonalSampler", "squares of primes (4, 9, 25, 49, …)"

    def _round(self, n):
        p = max(2, math.isqrt(n - 1) + 1)  # the smallest p with p² >= n
        while any(p % d == 0 for d in range(2, math.isqrt(p) + 1)):
            p += 1
        return p * p


class LowDiscrepancy(Sampler):
    name, class_name, counts = "ldsampler", "LowDiscrepancySampler", "powers of 4 (4, 16, 64, …)"

    def _round(self, n):
        count = 4
        while count < n:
            count *= 4
        return count


#: The samplers by XML name.
SAMPLERS: dict[str, Sampler] = {s.name: s for s in (Independent(), Stratified(), Multijitter(),
                                                     Orthogonal(), LowDiscrepancy())}


def named(name: str) -> Sampler:
    """The sampler of XML type ``name``; a ValueError listing them otherwise."""
    if name not in SAMPLERS:
        raise ValueError(f"sampler '{name}' is not one of Mitsuba's: {', '.join(SAMPLERS)}")
    return SAMPLERS[name]


def of(sampler) -> Sampler:
    """The entry of a loaded Mitsuba sampler (by its class name: each variant
    has its own class); a ValueError for one the lab does not know."""
    for entry in SAMPLERS.values():
        if entry.class_name == sampler.class_name():
            return entry
    raise ValueError(f"sampler {sampler.class_name()} is not one of Mitsuba's: {', '.join(SAMPLERS)}")
