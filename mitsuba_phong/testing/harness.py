"""The whole harness on a shading model: :func:`check_model`."""

from __future__ import annotations

import mitsuba as mi
import numpy as np

from .checks import (
    check_energy,
    check_reciprocity,
    check_sampling,
    check_stability,
    check_terminator,
    check_turned_away,
)
from .gradients import _float32_within, check_gradients


def _model_of(model):
    """(name, class, registered here?) for a registered name or a ShadingModel subclass."""
    from ..models import MODELS, ShadingModel, register_model

    if isinstance(model, str):
        if model not in MODELS:
            raise ValueError(f"check_model: unknown model '{model}'; registered: "
                             f"{', '.join(sorted(MODELS))}")
        return model, MODELS[model], False
    if not (isinstance(model, type) and issubclass(model, ShadingModel)):
        raise TypeError(f"check_model: expected a model name or a ShadingModel subclass, got {model!r}")
    for name, cls in MODELS.items():
        if cls is model:
            return name, cls, False
    name = f"_check_model.{model.__module__}.{model.__qualname__}"
    register_model(name, model)  # checks the declaration; removed again after the checks
    return name, model, True


def _property(value):
    """A plugin property from a check_model keyword: RGB triples become rgb textures."""
    if isinstance(value, (tuple, list)) and len(value) == 3:
        return {"type": "rgb", "value": [float(v) for v in value]}
    return value


def _rgb(value):
    """A grey colour of any magnitude (a reflectance)."""
    from ..models.parameters import RGB

    return RGB((value,) * 3).property(value)

def check_model(model: str | type, /, **parameters) -> list[str]:
    """The whole harness on a shading model (a registered name or a
    ShadingModel subclass, registered for the checks under a private name if
    it is not). ``parameters``: plugin properties — the model's parameters
    (floats, RGB triples or texture dicts) and options — at which to check it.

    Checks, in order, each raising AssertionError whose message starts with
    ``check_model('name'): <check>:``

    - ``sampling``: χ² of ``sample`` against ``pdf`` at 0°, 45°, 80° incidence;
    - ``energy``: sampled and uniform white-furnace albedos agree and, where
      the model claims ``energy_conserving``, stay <= 1 — with white diffuse
      0.5 + specular 0.5, and each component alone at 1, where both exist;
    - ``reciprocity``: where the model claims ``reciprocal`` (nothing where it
      does not): :func:`check_reciprocity`;
    - ``stability``: finite, non-negative eval, pdf and sample weights, eval
      within the gate's float32 budget (``validate.MAX_EVAL``), at grazing,
      near-grazing, normal, mirrored and below-horizon directions, at the
      given values, with black reflectances, each term alone, and with each
      float or RGB parameter at its lower and upper bound (and 0 where
      allowed);
    - ``terminator``: :func:`check_terminator`, held to the model's
      ``shades_past_terminator`` claim;
    - ``turned away``: :func:`check_turned_away`, held to the model's
      ``shades_turned_away`` claim (the lecture's view of silhouettes);
    - ``gradient``: AD against central differences (:func:`check_gradients`)
      for both reflectances and every declared parameter not in the model's
      ``nondifferentiable`` (those traversed as one value, not textures).

    Returns the names of the checks run, e.g. ``["sampling", "energy",
    "stability", "terminator", "turned away", "gradient"]``."""
    name, cls, registered_here = _model_of(model)
    label = f"check_model({model!r})" if isinstance(model, str) else f"check_model({cls.__name__})"
    try:
        return _check_model(name, cls, label, {k: _property(v) for k, v in parameters.items()})
    finally:
        if registered_here:
            from ..models import MODELS

            MODELS.pop(name, None)


def _check_model(name, cls, label, properties):
    from ..models.parameters import parameters_of

    def failing(check, run):
        try:
            return run()
        except AssertionError as error:
            raise AssertionError(f"{label}: {check}: {error}") from None
        except Exception as error:  # a model that raises, or rejects a value within its bounds
            raise AssertionError(f"{label}: {check}: {type(error).__name__}: {error}") from error

    def bsdf_dict(diffuse, specular, **extra):
        return dict({"type": "shading_model", "model": name, "diffuse_reflectance": _rgb(diffuse),
                     "specular_reflectance": _rgb(specular)}, **dict(properties, **extra))

    nondifferentiable = tuple(getattr(cls, "nondifferentiable", ()))
    undeclared = set(nondifferentiable) - set(cls.parameters)
    if undeclared:
        raise AssertionError(f"{label}: declaration: nondifferentiable names undeclared "
                             f"parameters {sorted(undeclared)}")
    both = len(cls.components()) == 2
    white = bsdf_dict(0.5, 0.5) if both else bsdf_dict(1.0, 1.0)
    bsdf = failing("load", lambda: mi.load_dict(white))
    claims = bsdf.m_model  # per instance: CoursePhong's claims follow its options
    run = []

    failing("sampling", lambda: check_sampling(white))
    run.append("sampling")

    def energy():
        for diffuse, specular in [(0.5, 0.5), (1.0, 0.0), (0.0, 1.0)] if both else [(1.0, 1.0)]:
            try:
                check_energy(mi.load_dict(bsdf_dict(diffuse, specular)), bool(claims.energy_conserving),
                             past_terminator=bool(claims.shades_past_terminator))
            except AssertionError as error:
                raise AssertionError(f"{error} (diffuse {diffuse:g}, specular {specular:g})") from None

    failing("energy", energy)
    run.append("energy")

    if claims.reciprocal:
        failing("reciprocity", lambda: check_reciprocity(bsdf))
        run.append("reciprocity")

    def stability():
        cases = [("the given values", {}),
                 ("black reflectances", {"diffuse_reflectance": _rgb(0.0), "specular_reflectance": _rgb(0.0)}),
                 # each term alone: one below 0 can hide under the other in the sum
                 ("the diffuse term alone", {"diffuse_reflectance": _rgb(1.0), "specular_reflectance": _rgb(0.0)}),
                 ("the specular term alone", {"diffuse_reflectance": _rgb(0.0), "specular_reflectance": _rgb(1.0)})]
        for key, parameter in parameters_of(cls).items():
            lo, hi = parameter.bounds
            for v in [v for v in (lo, hi) if np.isfinite(v)] + ([0.0] if lo < 0.0 < hi else []):
                v = _float32_within(v, lo, hi)  # the bound, as a float32 parameter holds it
                cases.append((f"{key} = {v:g}", {key: parameter.property(v)}))
        for what, extra in cases:
            try:
                check_stability(mi.load_dict(dict(white, **extra)))
            except AssertionError as error:
                raise AssertionError(f"{error}, at {what}") from None

    failing("stability", stability)
    run.append("stability")

    failing("terminator", lambda: check_terminator(bsdf, bool(claims.shades_past_terminator)))
    run.append("terminator")

    failing("turned away", lambda: check_turned_away(bsdf, bool(claims.shades_turned_away)))
    run.append("turned away")

    def gradients():
        params = mi.traverse(bsdf)
        keys, key_bounds = [], {}
        candidates = [("diffuse_reflectance", (0.0, np.inf)), ("specular_reflectance", (0.0, np.inf))] + \
            [(k, p.bounds) for k, p in parameters_of(cls).items() if k not in nondifferentiable]
        for key, key_range in candidates:
            # a float parameter is traversed as `key`, a constant colour as
            # `key.value`; a texture with several values has no one value to step
            for traversed in (key, f"{key}.value"):
                if traversed in params.keys() and \
                        len(set(np.array(params[traversed]).ravel().tolist())) == 1:
                    keys.append(traversed)
                    key_bounds[traversed] = key_range
                    break
        return check_gradients(bsdf, keys, key_bounds)

    failing("gradient", gradients)
    run.append("gradient")
    return run
