"""The whole harness on a shading model: :func:`check_model`, over the
space the model declares (:mod:`.space`), with a stated budget
(:mod:`.budget`) and a :class:`Report` of each check, its budget and its
verdict."""

from __future__ import annotations

import time

import mitsuba as mi
import numpy as np

from . import budget, sampling, space, sweeps
from .checks import PAIR_COUNT
from .gradients import check_gradients

#: What each level draws: χ² samples and cells per test, lanes of random
#: settings for stability and the claims, settings × pairs for reciprocity.
EFFORT = {"quick": {"count": 1 << 16, "cells": 512, "lanes": 1 << 16, "settings": 64, "pairs": 256},
          "full": {"count": 1 << 18, "cells": 2048, "lanes": 1 << 19, "settings": 1024, "pairs": 512}}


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


class Report(list):
    """The names of the checks run (a list, as check_model has always
    returned), with ``lines``: (check, budget, verdict) each, and
    ``unchecked``: what the harness could not check, in words."""

    def __init__(self, label: str):
        super().__init__()
        self.label, self.lines, self.unchecked, self.seconds = label, [], [], 0.0

    def text(self) -> str:
        """Each check, its budget and its verdict, a line each, and what was not checked."""
        lines = [f"{self.label}:"] + [f"  {check}: {verdict} — {plan}" for check, plan, verdict in self.lines]
        lines += [f"  not checked: {what}" for what in self.unchecked]
        return "\n".join(lines)


def _lab():
    """mitsuba with a variant set and the lab's plugins registered (init() where none is)."""
    import mitsuba_phong

    if mi.variant() is None:
        return mitsuba_phong.init()
    mitsuba_phong.register()  # a variant set by the user (once registered, a no-op)
    return mi


def check_model(model: str | type, level: str = "quick", show=None, /, **parameters) -> Report:
    """The whole harness on a shading model (a registered name or a
    ShadingModel subclass, registered for the checks under a private name if
    it is not), over the space it declares itself valid in: every option row
    (:func:`.space.option_rows`), at each setting of :func:`.space.settings`
    (defaults, corners, branch values, random interior points) and random
    settings per lane, incidences up to 89°. ``parameters`` (floats, RGB
    triples or texture dicts, and options) pin those parameters and options
    to the values given. ``level``: "quick" (the default suite) or "full"
    (the slow sweep: every option combination, more settings, incidences and
    samples). ``show``: called with each (check, budget, verdict) as it
    finishes. Calls ``mitsuba_phong.init()`` where no variant is set.

    Checks, each raising AssertionError whose message starts with
    ``check_model('name'): <check>:`` and names the parameters and directions:

    - ``sampling``: χ² of ``sample`` against ``pdf`` on cells adapted to the
      lobe (:mod:`.sampling`), and the pdf's integral against the share of
      valid samples; Mitsuba's significance, Šidák-corrected over every test;
    - ``energy``: the sampled albedo against the quadrature's, and <= 1 where
      the model claims ``energy_conserving`` (reflectances summing to <= 1);
    - ``reciprocity`` where the model claims it;
    - ``stability``: finite, non-negative eval, pdf and weights, eval <= the
      gate's ``MAX_EVAL``, at random settings and hard directions;
    - ``terminator``, ``turned away``: held to the model's claims;
    - ``gradient``: AD against central differences at each setting, one-sided
      not compared at the model's declared ``discontinuities`` (listed in
      ``unchecked``), no stencil across one.

    A test whose quadrature does not converge is not checked: it is listed in
    the report's ``unchecked``, neither passed nor failed. Returns the
    :class:`Report`."""
    _lab()
    name, cls, registered_here = _model_of(model)
    label = f"check_model({model!r})" if isinstance(model, str) else f"check_model({cls.__name__})"
    if level not in EFFORT:
        raise ValueError(f"check_model: level must be one of {', '.join(EFFORT)}, got {level!r}")
    try:
        return _check_model(name, cls, label, parameters, level, show)
    finally:
        if registered_here:
            from ..models import MODELS

            MODELS.pop(name, None)


def _check_model(name, cls, label, given, level, show):
    from ..models.parameters import parameters_of

    started = time.perf_counter()
    effort = EFFORT[level]
    report = Report(label)
    options = {k: v for k, v in given.items() if k in cls.options}
    fixed = {k: v for k, v in given.items() if k not in cls.options}
    declared = parameters_of(cls)
    rows = [row for row in space.option_rows(cls, level) if all(row[k] == v for k, v in options.items())] \
        or [dict(space.option_rows(cls, "full")[0], **options)]
    drawn = []
    for setting in space.settings(cls, level):
        values = dict(setting.values)
        for key, value in fixed.items():
            if key in declared and isinstance(value, (int, float, tuple, list)):
                values[key] = tuple(map(float, value)) if isinstance(value, (tuple, list)) else float(value)
        setting.values = values
        if all(str(s.values) != str(values) for s in drawn):
            drawn.append(setting)
    lane_fixed = {k: setting_value for k, setting_value in drawn[0].values.items() if k in fixed}
    textured = {k: v for k, v in fixed.items() if k not in lane_fixed}  # texture dicts: loaded, not swept
    incidences = space.incidences(cls, level)

    def failing(check, run):
        try:
            return run()
        except AssertionError as error:
            raise AssertionError(f"{label}: {check}: {error}") from None
        except Exception as error:  # a model that raises, or rejects a value within its bounds
            raise AssertionError(f"{label}: {check}: {type(error).__name__}: {error}") from error

    def bsdf_for(row, values=None):
        properties = {"type": "shading_model", "model": name, **row, **{k: _property(v) for k, v in textured.items()}}
        for key, value in (values or {}).items():
            properties[key] = declared[key].property(value) if not isinstance(value, tuple) else \
                {"type": "uniform", "value": value[0]} if len(set(value)) == 1 else \
                {"type": "rgb", "value": list(value)}
        return mi.load_dict(properties)

    bsdfs = [failing("load", lambda row=row: bsdf_for(row)) for row in rows]
    both = len(cls.components()) == 2
    # white furnaces of total reflectance 1: both terms, each alone (the one term a model has)
    reflectances = [(0.5, 0.5), (1.0, 0.0), (0.0, 1.0)] if both else \
        [(1.0, 0.0)] if "diffuse" in cls.components() else [(0.0, 1.0)]
    plans = []
    for row, bsdf in zip(rows, bsdfs):
        tests = [sampling.Test(dict(s.values), reflectances[(j + k) % len(reflectances)], space.direction(*inc),
                               f"{s.label()}{', ' if row else ''}{', '.join(f'{a} = {b}' for a, b in row.items())}"
                               f" at θi = {inc[0]:g}°" + (f", φi = {inc[1]:g}°" if inc[1] else ""), s)
                 for j, s in enumerate(drawn) for k, inc in enumerate(incidences)]
        plans.append((row, bsdf, tests))
    total = sum(len(tests) for _, _, tests in plans)
    alpha = budget.sidak(total)
    z = budget.normal_bound(alpha)
    outcomes = []
    for _, bsdf, tests in plans:
        claims = bsdf.m_model
        outcomes += failing("sampling", lambda: sampling.run(
            bsdf, tests, effort["count"], effort["cells"], alpha, z, seed=0,
            past_terminator=bool(claims.shades_past_terminator), conserving=bool(claims.energy_conserving)))
    unchecked = [o for o in outcomes if o.verdict == "unchecked"]
    report.unchecked += [f"sampling and energy at {o.test.label}, {o.test.reflectance}: {o.reasons[0]}"
                         for o in unchecked]
    report.unchecked += [f"the sampled albedo at {o.test.label}, {o.test.reflectance}: {o.unchecked_albedo}"
                         for o in outcomes if o.unchecked_albedo]

    def verdict(check, plan, kinds):
        bad = [o for o in outcomes if o.verdict == "fail" and any(any(w in r for w in kinds) for r in o.reasons)]
        checked = len(outcomes) - len(unchecked)
        result = f"pass ({checked} of {len(outcomes)} tests; {len(unchecked)} not checked)"
        report.lines.append((check, plan, "fail" if bad else result))
        report.append(check)
        if show:
            show(*report.lines[-1])
        if bad:
            o = bad[0]
            reasons = "; ".join(r for r in o.reasons if any(w in r for w in kinds))
            raise AssertionError(f"{label}: {check}: {reasons}, at {o.test.label} (diffuse, specular "
                                 f"{o.test.reflectance}), {len(bad)} of {len(outcomes)} tests fail")

    plan = budget.sampling_line(total, effort["count"], effort["cells"]) + \
        f"; {len(rows)} option rows × {len(drawn)} settings × {len(incidences)} incidences"
    verdict("sampling", plan, ("χ²", "pdf", "samples fell"))
    claimed = any(b.m_model.energy_conserving for b in bsdfs)
    verdict("energy", f"the same {total} tests: the sampled albedo within z = {z:.2f} standard errors of the "
            f"quadrature's (converged to 1e-4)" + (", and <= 1 (the claim)" if claimed else ""),
            ("albedo", "never reaches"))

    def step(check, plan, run):
        failing(check, run)
        report.lines.append((check, plan, "pass"))
        report.append(check)
        if show:
            show(*report.lines[-1])

    if any(b.m_model.reciprocal for b in bsdfs):
        step("reciprocity", budget.draws_line(effort["settings"] * effort["pairs"], "(setting, direction pair)s "
                                               f"per option row ({effort['settings']} settings)"),
             lambda: [sweeps.reciprocity(b, cls, effort["settings"], effort["pairs"], 3, lane_fixed)
                      for b in bsdfs if b.m_model.reciprocal])
    step("stability", budget.draws_line(effort["lanes"], "(setting, direction pair)s per option row, a tenth "
                                        "of them hard (grazing, normal, below the horizon, mirrored)"),
         lambda: [sweeps.stability(b, cls, effort["lanes"], 0, lane_fixed) for b in bsdfs])

    if cls.offers_world():  # the form the course integrator runs: it must be the model's value
        step("world space", budget.draws_line(effort["lanes"] // 4, "random settings, directions and normals per "
                                              "option row"),
             lambda: [sweeps.world(b, cls, effort["lanes"] // 4, 4, lane_fixed) for b in bsdfs])

    def claim_checks():
        for b in bsdfs:
            sweeps.claims(b, cls, effort["lanes"] // 4, 1, lane_fixed, bool(b.m_model.shades_past_terminator),
                          bool(b.m_model.shades_turned_away))

    try:
        claim_checks()
    except AssertionError as error:
        check, _, message = str(error).partition(": ")
        raise AssertionError(f"{label}: {check}: {message}") from None
    for check in ("terminator", "turned away"):
        report.lines.append((check, budget.draws_line(effort["lanes"] // 4, "random settings and direction pairs"),
                             "pass"))
        report.append(check)
        if show:
            show(*report.lines[-1])

    jumps = {k: tuple(v) for k, v in getattr(cls, "discontinuities", {}).items()}
    nondifferentiable = tuple(getattr(cls, "nondifferentiable", ()))
    one_sided = []

    def gradients():
        for row in rows[:1] if level == "quick" else rows:
            for setting in drawn:
                bsdf = bsdf_for(row, setting.values)
                params = mi.traverse(bsdf)
                keys, key_bounds = [], {}
                candidates = [("diffuse_reflectance", (0.0, np.inf)), ("specular_reflectance", (0.0, np.inf))] + \
                    [(k, p.bounds) for k, p in declared.items() if k not in nondifferentiable]
                for key, key_range in candidates:
                    if key in setting.at_jump:  # no derivative there to compare: said, not skipped silently
                        one_sided.append(f"{key} = {setting.at_jump[key]:g}")
                        continue
                    for traversed in (key, f"{key}.value"):
                        if traversed in params.keys() and len(set(np.array(params[traversed]).ravel().tolist())) == 1:
                            keys.append(traversed)
                            key_bounds[traversed] = key_range
                            break
                try:
                    check_gradients(bsdf, keys, key_bounds, jumps=jumps)
                except AssertionError as error:
                    raise AssertionError(f"{error}, at {setting.label()}") from None

    step("gradient", f"AD against central differences at {len(drawn)} settings × {PAIR_COUNT} direction pairs",
         gradients)
    if one_sided:
        report.lines[-1] = report.lines[-1][:2] + (f"pass (not compared at the declared discontinuities "
                                                   f"{', '.join(sorted(set(one_sided)))})",)
        report.unchecked += [f"the gradient of {jump}: the model declares a discontinuity there (stencils "
                             f"nearby stay on one side of it)" for jump in sorted(set(one_sided))]
    report.seconds = time.perf_counter() - started
    return report


def check_file(source: str, model: str | None = None, level: str = "quick", show=print) -> None:
    """``mitsuba-phong check``: register the models of ``source`` (a file or
    module, :func:`import_models`) and :func:`check_model` each (or
    ``model``), showing each check, its budget and its verdict, and what was
    not checked. AssertionError on the first failure; ValueError where
    ``model`` is not one the source registers."""
    from ..models import import_models

    names = import_models(source)
    if model and model not in names:
        raise ValueError(f"'{source}' registers {', '.join(names)}, not '{model}'")
    for name in [model] if model else names:
        show(f"{name}:")
        report = check_model(name, level, lambda check, plan, verdict: show(f"  {check}: {verdict} — {plan}"))
        for what in report.unchecked:
            show(f"  not checked: {what}")
        show(f"  all checks pass ({report.seconds:.1f} s)")
