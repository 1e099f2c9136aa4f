"""A shading model's declared parameters as objects: :class:`Float` and
:class:`RGB` (kind, default, bounds, a slider's range), what the adapter
reads from a plugin's properties, the listing shows, the harness steps
through and the viewer draws; :func:`parameters_of` a model's, from its
declaration."""

from __future__ import annotations

import copy
import functools
import math

import drjit as dr
import mitsuba as mi

#: Property names of the ``shading_model`` plugin that models cannot declare,
#: and the keys Mitsuba's loaders give a plugin (a scene dict's "type" and
#: "id", the XML's "id"), which no property could take.
RESERVED = ("model", "diffuse_reflectance", "specular_reflectance", "type", "id")


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class Parameter:
    """A model's declared parameter, one value per lane at the shading point:
    its ``default``, the ``bounds`` every value (or texel) must lie in, and,
    for a slider, the ``soft`` range a user would move it in (default: the
    bounds, cut to [0, max(1, 4·default)] where they are open) on a ``log``
    scale or not. A property of the ``shading_model`` plugin taking a value
    or a texture; traversed under its name (differentiable, swept without
    re-tracing). The kinds are :class:`Float` and :class:`RGB`; a model may
    declare a bare default instead (a number: Float, a triple: RGB)."""

    #: Bounds where none are declared.
    unbounded = (-math.inf, math.inf)
    #: How the validation gate names a value of this kind.
    what = "a finite number"

    def __init__(self, default, bounds=None, soft=None, log: bool = False):
        self.default = default
        bounds = self.unbounded if bounds is None else bounds
        # as declared where they are not two numbers: check() says what is wrong
        self.bounds = tuple(float(b) for b in bounds) if isinstance(bounds, (tuple, list)) and \
            all(_number(b) for b in bounds) else bounds
        self.soft, self.log = soft, log

    def check(self) -> None:
        """TypeError naming what is wrong with the declaration: bounds that are
        not (minimum, maximum) numbers, NaN or inverted (an open side is
        ±inf); a default that is not of the kind (:meth:`values`), not
        finite or outside the bounds; a slider range (``soft``) that is not
        two finite numbers, minimum first; ``log`` not a bool."""
        bounds = self.bounds
        if not (isinstance(bounds, tuple) and len(bounds) == 2 and all(_number(b) for b in bounds)) or \
                not bounds[0] <= bounds[1]:
            raise TypeError(f"bounds must be (minimum, maximum), numbers (±inf for an open side, "
                            f"the minimum first), got {bounds!r}")
        values = self.values()
        if values is None or not all(math.isfinite(v) for v in values):
            raise TypeError(f"default must be {self.what}, got {self.default!r}")
        if not all(bounds[0] <= v <= bounds[1] for v in values):
            raise TypeError(f"default {self.default!r} is outside the bounds {self.shown_bounds()}")
        soft = self.soft
        if soft is not None and not (isinstance(soft, (tuple, list)) and len(soft) == 2 and
                                     all(_number(v) and math.isfinite(v) for v in soft) and soft[0] <= soft[1]):
            raise TypeError(f"soft (a slider's range) must be (minimum, maximum), finite numbers, "
                            f"got {soft!r}")
        if not isinstance(self.log, bool):
            raise TypeError(f"log must be True or False, got {self.log!r}")

    def values(self) -> list[float] | None:
        """The default's numbers (one, or an RGB's three), or None where it is not of the kind."""
        return [float(self.default)] if _number(self.default) else None

    @staticmethod
    def declared(value) -> Parameter:
        """The parameter a model declares as ``value``: a Parameter, a number
        (Float) or an RGB triple (RGB); TypeError for anything else."""
        if isinstance(value, Parameter):
            return value
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return Float(float(value))
        if isinstance(value, (tuple, list)) and len(value) == 3 and \
                all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
            return RGB(tuple(float(x) for x in value))
        raise TypeError(f"a float, an RGB triple, Float(...) or RGB(...), got {value!r}")

    def gate(self):
        """The validation gate's bounds of a value or texture of it."""
        from .. import validate

        return validate.Bounds(*self.bounds, what=self.what)

    def slider(self, value: float) -> dict:
        """The range of a slider that starts at ``value``: minimum, maximum, log."""
        low, high = self.soft or (max(self.bounds[0], 0.0), min(self.bounds[1], max(1.0, 4.0 * value)))
        return {"minimum": low, "maximum": max(high, low, value), "log": self.log}

    def shown_bounds(self) -> str:
        low, high = self.bounds
        if not (math.isfinite(low) or math.isfinite(high)):
            return "any finite value"
        return f"[{low:g}, {high:g}]"


class Float(Parameter):
    """A float parameter: a value (stored opaque, so that a new value does not
    compile a new kernel) or a float texture (read through ``eval_1``)."""

    def read(self, plugin: str, props: mi.Properties, key: str):
        from .. import validate

        if key not in props:
            return dr.opaque(mi.Float, float(self.default))
        if props.type(key) == mi.Properties.Type.Float:
            return dr.opaque(mi.Float, validate.number(plugin, props, key, self.default, self.gate()))
        return validate.texture(plugin, props, key, self.default)

    def at(self, stored, si, active):
        return stored if isinstance(stored, mi.Float) else stored.eval_1(si, active)

    def shown_default(self) -> str:
        return f"{self.default:g}"

    def property(self, value: float):
        """A plugin property of the value ``value`` (the harness's)."""
        return float(value)


class RGB(Parameter):
    """An RGB parameter: a colour or a texture; each channel within the bounds
    (by default [0, 1e6]: light adds, as the validation gate has it)."""

    unbounded = (0.0, 1e6)
    what = "a colour with finite channels"

    def values(self) -> list[float] | None:
        default = self.default
        ok = isinstance(default, (tuple, list)) and len(default) == 3 and all(_number(x) for x in default)
        return [float(x) for x in default] if ok else None

    def read(self, plugin: str, props: mi.Properties, key: str):
        from .. import validate

        if key not in props:
            return mi.load_dict({"type": "rgb", "value": list(self.default)})
        return validate.texture(plugin, props, key, 0.0)

    def at(self, stored, si, active):
        return stored.eval(si, active)

    def shown_default(self) -> str:
        return "(" + ", ".join(f"{x:g}" for x in self.default) + ")"

    def shown_bounds(self) -> str:
        return f"each channel {super().shown_bounds()}"

    def property(self, value: float):
        """A grey of any magnitude (Mitsuba's rgb texture refuses channels above 1)."""
        return {"type": "uniform", "value": float(value)}


@functools.cache
def parameters_of(model: type) -> dict[str, Parameter]:
    """The parameters ``model`` declares, as :class:`Parameter` objects: its
    ``parameters`` (Parameters or bare defaults) with the ``bounds`` a model
    may declare beside bare defaults, each checked (:meth:`Parameter.check`).
    TypeError names the parameter and what is wrong."""
    import keyword

    declared = {}
    for key, value in model.parameters.items():
        if key in RESERVED or not isinstance(key, str) or not key.isidentifier() or key.startswith("_") or \
                keyword.iskeyword(key):
            raise TypeError(f"cannot declare a parameter {key!r}: a parameter's name is a Python "
                            f"identifier other than {', '.join(RESERVED)}, not a keyword (p.{key} must "
                            f"read it) and not starting with '_' (the shading point's own)")
        try:
            declared[key] = Parameter.declared(value)
        except TypeError as error:
            raise TypeError(f"the parameter '{key}' must be {error}") from None
    for key, bound in model.bounds.items():
        if key not in declared or not isinstance(bound, (tuple, list)) or len(bound) != 2:
            raise TypeError(f"bounds of '{key}' must be (minimum, maximum) of a declared parameter, "
                            f"got {bound!r}")
        parameter = copy.copy(declared[key])
        parameter.bounds = tuple(float(b) if _number(b) else b for b in bound)
        declared[key] = parameter
    for key, parameter in declared.items():
        try:
            parameter.check()
        except TypeError as error:
            raise TypeError(f"the parameter '{key}': {error}") from None
    return declared
