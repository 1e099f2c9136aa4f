"""The gate of the values the library's entry points take as Python
arguments (:func:`mitsuba_phong.rendering.render`, ``render_to_error``, the
sweep) and of the counts a scene file writes (a film's side, a sample
count): one function per value, the same one-line ValueError whichever way
the value came. Numbers are Python's or numpy's (``np.int64(4)``,
``np.float32(0.01)``); bools are refused where a number is asked for.

Counts are whole numbers from 1 to MAX_COUNT: Mitsuba keeps film sizes and
sample counts in 32 bits, and a sampler's rounding
(:mod:`mitsuba_phong.samplers`) of a count up to MAX_COUNT stays inside them.
A count written with more digits than MAX_COUNT is refused before Python
reads it (it refuses to read more than 4300).

Nothing here imports mitsuba at import time: scene files are checked
before a variant is set."""

from __future__ import annotations

import math
import numbers

__all__ = ["MAX_COUNT", "MAX_SEED", "check_count", "check_count_text", "check_integrator", "check_sample_count",
           "check_scene", "check_seed", "real", "whole"]

#: Largest film side or sample count (a sampler rounds it up to at most
#: 46349² = 2,148,229,801 < 2^32).
MAX_COUNT = 2 ** 31 - 1
#: Largest seed: Mitsuba's samplers take 32-bit seeds.
MAX_SEED = 2 ** 32 - 1


def _shown(value) -> str:
    """A value as a refusal shows it (an integer too long to print by its
    number of digits)."""
    if isinstance(value, numbers.Integral) and not isinstance(value, bool) and abs(int(value)) >= 10 ** 30:
        return f"a number of about {int(int(value).bit_length() * math.log10(2)) + 1:,} digits"
    return repr(value)


def whole(value, what: str, allowed: str, minimum: int, maximum: int) -> int:
    """``value`` as an int: an integer (Python's or numpy's, not a bool)
    within [minimum, maximum]; else "``what`` must be ``allowed``, got …"."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not minimum <= value <= maximum:
        raise ValueError(f"{what} must be {allowed}, got {_shown(value)}")
    return int(value)


def real(value, what: str, allowed: str, minimum: float, maximum: float = math.inf) -> float:
    """``value`` as a float: a finite number (Python's or numpy's, not a
    bool) within [minimum, maximum]; else "``what`` must be ``allowed``, got …"."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) \
            or not (math.isfinite(value) and minimum <= value <= maximum):
        raise ValueError(f"{what} must be {allowed}, got {_shown(value)}")
    return float(value)


def check_sample_count(count, what: str = "spp") -> int:
    """A sample count: 1 to MAX_COUNT (Mitsuba divides by it: SIGFPE at 0)."""
    if isinstance(count, numbers.Integral) and not isinstance(count, bool) and count > MAX_COUNT:
        raise ValueError(f"{what} must be a positive integer of at most {MAX_COUNT}, got {_shown(count)}")
    return whole(count, what, "a positive integer", 1, MAX_COUNT)


def check_count(plugin: str, key: str, value) -> int:
    """A scene's count (a film's side, a sampler's sample_count): 1 to MAX_COUNT."""
    high = isinstance(value, numbers.Integral) and value > MAX_COUNT
    allowed = f"a whole number from 1 to {MAX_COUNT}" if high else "a whole number >= 1"
    return whole(value, f"{plugin}: '{key}'", allowed, 1, MAX_COUNT)


def check_count_text(plugin: str, key: str, text: str) -> int:
    """:func:`check_count` of a count written ``text`` (``-?digits``)."""
    digits = len(text.lstrip("-"))
    if digits > len(str(MAX_COUNT)):
        raise ValueError(f"{plugin}: '{key}' must be a whole number from 1 to {MAX_COUNT}, got a number of "
                         f"{digits:,} digits")
    return check_count(plugin, key, int(text))


def check_seed(seed, what: str = "seed") -> int:
    """A render's seed: 0 to MAX_SEED."""
    return whole(seed, what, "an integer from 0 to 2^32 - 1", 0, MAX_SEED)


def check_scene(scene):
    """A loaded Mitsuba scene (of the variant set)."""
    import mitsuba as mi

    if not isinstance(scene, mi.Scene):
        raise ValueError(f"scene must be a Mitsuba scene (mitsuba_phong.load(...), mi.load_file(...)), "
                         f"got {type(scene).__name__} {_shown(scene)[:60]}")
    if not scene.sensors():
        raise ValueError("the scene has no sensor; add a <sensor> (e.g. type=\"perspective\")")
    return scene


def check_integrator(scene, integrator):
    """The integrator a render of ``scene`` uses: ``integrator`` (a Mitsuba
    integrator object), or the scene's where it is None."""
    import mitsuba as mi

    if integrator is None:
        integrator = scene.integrator()
        if integrator is None:
            raise ValueError("the scene has no integrator; add an <integrator> (e.g. type=\"path\") or "
                             "give one (integrator=mi.load_dict({'type': 'path'}))")
    if not isinstance(integrator, mi.Integrator):
        raise ValueError(f"integrator must be a Mitsuba integrator (e.g. mi.load_dict({{'type': 'path'}})), "
                         f"got {type(integrator).__name__} {_shown(integrator)[:60]}")
    return integrator
