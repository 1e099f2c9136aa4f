"""The space a shading model declares itself valid in, as the harness draws
it: its options (:func:`option_rows`), its parameters (:func:`settings`:
the defaults, the corners of the bounds, the values where the model's code
branches, random interior points; :func:`random_values`: one random setting
per lane) and the incidences (:func:`incidences`). Seeded: the same draws on
every machine."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

#: How much the harness draws: "quick" (the default suite, check_model's
#: default) and "full" (the slow sweep).
LEVELS = ("quick", "full")
#: Random interior settings per option row, by level.
INTERIOR = {"quick": 2, "full": 8}
#: Incidence angles θi (degrees from the normal) of the sampling and energy
#: checks, by level: up to 89°, grazing.
INCIDENCES = {"quick": (0.0, 45.0, 80.0, 89.0), "full": (0.0, 30.0, 60.0, 75.0, 85.0, 89.0)}
#: A parameter whose bounds span more than this ratio (and start at >= 0) is
#: drawn log-uniformly, from LOG_FLOOR up: shininess 0 … 1e6 is drawn as
#: much between 1 and 10 as between 1e5 and 1e6.
LOG_SPAN, LOG_FLOOR = 1e3, 1e-3


@dataclass
class Setting:
    """One point of a model's declared space: its ``options`` (name -> choice)
    and each declared parameter's value (``values``: a float, or an RGB
    triple), with ``kind`` saying how it was drawn (defaults, corner,
    branch, interior)."""

    options: dict
    values: dict
    kind: str = "defaults"
    #: The declared discontinuities as the parameters' float32 values (name -> values).
    jumps: dict = field(default_factory=dict)

    @property
    def at_jump(self) -> dict:
        """Parameters at a declared discontinuity (name -> value), by the
        values as they are now (a value the caller pinned included)."""
        return {k: v for k, v in self.values.items() if isinstance(v, float) and v in self.jumps.get(k, ())}

    def label(self) -> str:
        """``shininess = 1e+06, lobe = blinn_phong`` (the values, then the options that are not the default)."""
        shown = [f"{k} = {_shown(v)}" for k, v in self.values.items()]
        shown += [f"{k} = {v}" for k, v in self.options.items()]
        return ", ".join(shown) or "defaults"


def _shown(value) -> str:
    return f"{value:g}" if isinstance(value, float) else "(" + ", ".join(f"{x:g}" for x in value) + ")"


def option_rows(cls, level: str = "quick") -> list[dict]:
    """The option settings to check: every combination at "full"; at
    "quick", the defaults first, then combinations chosen greedily until
    every pair of choices of two options appears together (all pairs: an
    error that needs two options to show shows)."""
    names = list(cls.options)
    product = [dict(zip(names, row)) for row in itertools.product(*(cls.options[n] for n in names))]
    if level == "full" or len(names) < 2:
        return product
    def pairs(row):
        return {(a, row[a], b, row[b]) for a, b in itertools.combinations(names, 2)}
    uncovered = set().union(*(pairs(row) for row in product))
    rows = [product[0]]
    uncovered -= pairs(product[0])
    while uncovered:
        best = max(product, key=lambda row: len(pairs(row) & uncovered))
        rows.append(best)
        uncovered -= pairs(best)
    return rows


def span(parameter) -> tuple[float, float]:
    """Where a parameter is drawn: its bounds, an open side at the end of
    its slider's range (:meth:`Parameter.slider`)."""
    lo, hi = parameter.bounds
    default = max(parameter.values(), key=abs)
    slider = parameter.slider(default)
    lo = lo if math.isfinite(lo) else min(slider["minimum"], -max(1.0, 4.0 * abs(default)))
    hi = hi if math.isfinite(hi) else slider["maximum"]
    return lo, hi


def _random(parameter, rng, count: int) -> np.ndarray:
    """``count`` values within the parameter's span (uniform, or log-uniform
    for a wide span from 0 up), rounded into the bounds as float32."""
    from .gradients import float32_within

    lo, hi = span(parameter)
    if lo >= 0.0 and hi / max(lo, LOG_FLOOR) > LOG_SPAN:
        values = np.exp(rng.uniform(np.log(max(lo, LOG_FLOOR)), np.log(hi), count))
    else:
        values = rng.uniform(lo, hi, count)
    return np.array([float32_within(v, *parameter.bounds) for v in values])


def _value(parameter, number: float):
    """A declared parameter's value from one number: a Float's float, an RGB's grey."""
    return tuple([number] * 3) if len(parameter.values()) == 3 else number


def special_values(cls, key: str, parameter) -> list[float]:
    """Where the model's code branches for ``key`` (its ``branches`` and
    ``discontinuities``), and 0 where the bounds hold it inside."""
    from .gradients import float32_within

    lo, hi = parameter.bounds
    declared = list(getattr(cls, "branches", {}).get(key, ())) + list(getattr(cls, "discontinuities", {}).get(key, ()))
    if lo < 0.0 < hi:
        declared.append(0.0)
    return sorted({float32_within(v, lo, hi) for v in declared if lo <= v <= hi})


def settings(cls, level: str = "quick", seed: int = 0) -> list[Setting]:
    """The settings of the parameters the harness checks every option row
    at: the defaults; every corner of the bounds (each parameter at its
    lower or upper end, all at once: 2^k of them, for k <= 4 parameters;
    one at a time and 8 random corners for more); each value where the code
    branches, the others at their defaults; and INTERIOR[level] random
    interior points (:func:`_random`)."""
    from ..models.parameters import parameters_of
    from .gradients import float32_within

    declared = parameters_of(cls)
    defaults = {k: p.default if len(p.values()) == 3 else float(p.default) for k, p in declared.items()}
    drawn = [Setting({}, dict(defaults))]
    ends = {k: [float32_within(v, *p.bounds) for v in span(p)] for k, p in declared.items()}
    keys = list(declared)
    rng = np.random.default_rng(seed)
    if len(keys) <= 4:
        corners = itertools.product(*(ends[k] for k in keys))
    else:
        corners = [tuple(ends[k][side] if k == key else None for k in keys) for key in keys for side in (0, 1)]
        corners += [tuple(ends[k][rng.integers(2)] for k in keys) for _ in range(8)]
    for corner in corners:
        values = {k: defaults[k] if v is None else _value(declared[k], v) for k, v in zip(keys, corner)}
        drawn.append(Setting({}, values, "corner"))
    for key, parameter in declared.items():
        for v in special_values(cls, key, parameter):
            drawn.append(Setting({}, dict(defaults, **{key: _value(parameter, v)}), "branch"))
    for _ in range(INTERIOR[level]):
        values = {}
        for key, parameter in declared.items():
            numbers = _random(parameter, rng, len(parameter.values()))
            values[key] = tuple(numbers.tolist()) if len(numbers) == 3 else float(numbers[0])
        drawn.append(Setting({}, values, "interior"))
    unique, seen = [], set()
    for setting in drawn:
        key = tuple(sorted((k, str(v)) for k, v in setting.values.items()))
        if key not in seen:
            seen.add(key)
            setting.jumps = {k: tuple(float32_within(d, *declared[k].bounds) for d in values)
                             for k, values in getattr(cls, "discontinuities", {}).items() if k in declared}
            unique.append(setting)
    return unique


def random_values(cls, rng, count: int) -> dict[str, np.ndarray]:
    """One random setting per lane: each parameter at its lower end, its
    upper end or a special value (a quarter each of the lanes, where it has
    them) or random within its span (:func:`_random`), independently.
    Returns name -> array (count,) or (count, 3)."""
    from ..models.parameters import parameters_of

    lanes = {}
    for key, parameter in parameters_of(cls).items():
        channels = len(parameter.values())
        values = _random(parameter, rng, count * channels).reshape(count, channels)
        lo, hi = span(parameter)
        special = special_values(cls, key, parameter)
        pick = rng.integers(0, 8, count)
        values[pick == 0] = lo
        values[pick == 1] = hi
        if special:
            values[pick == 2] = np.array(special)[rng.integers(0, len(special), int((pick == 2).sum()))][:, None]
        lanes[key] = values if channels == 3 else values[:, 0]
    return lanes


def incidences(cls, level: str = "quick") -> list[tuple[float, float]]:
    """(θi, φi) in degrees: INCIDENCES[level] in the φ = 0 plane, turned
    about the normal (0°, 30°, 60°, 90°, …) for an anisotropic model."""
    thetas = INCIDENCES[level]
    if not cls.anisotropic:
        return [(theta, 0.0) for theta in thetas]
    return [(theta, 30.0 * (k % 4)) for k, theta in enumerate(thetas)]


def direction(theta_degrees: float, phi_degrees: float = 0.0) -> np.ndarray:
    """The unit vector at θ from +z, azimuth φ (degrees)."""
    t, p = np.radians(theta_degrees), np.radians(phi_degrees)
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])
