"""What a shading model is: :class:`ShadingModel`, the parameters it declares,
and the registry that ``{"type": "shading_model", "model": NAME}`` reads."""

from __future__ import annotations

import re

import drjit as dr
import mitsuba as mi

from .parameters import RESERVED, parameters_of

#: name -> ShadingModel subclass
MODELS: dict[str, type] = {}
#: Entry-point group of third-party models (``name = "module:Class"``).
ENTRY_POINT_GROUP = "mitsuba_phong.models"
#: Share of uniform-hemisphere directions in the default sampler.
UNIFORM_SHARE = 0.1


# ---------------------------------------------------------------- the model

class ReturnTypeError(TypeError):
    """A model's method returned something that is not a drjit value."""


def returned(model, method: str, value, what: str = "a drjit value (mi.Spectrum, mi.Float) or a number"):
    """``value``, which ``model``'s ``method`` returned, unless it is not a
    drjit array or a Python number (a numpy array, a list, None): then a
    ReturnTypeError naming the model's class, the method and the type."""
    if dr.is_array_v(value) or isinstance(value, (int, float)) and not isinstance(value, bool):
        return value
    kind = type(value)
    shown = kind.__qualname__ if kind.__module__ == "builtins" else f"{kind.__module__}.{kind.__qualname__}"
    raise ReturnTypeError(f"{type(model).__name__}.{method}() returned a {shown} where {what} was expected")


class ShadingPoint:
    """A model's parameters at the shading point: ``p.diffuse_reflectance``,
    ``p.specular_reflectance`` and each declared parameter, per lane. The
    plugin fills it lazily, so a parameter the model does not read is not in
    the kernel; tests build one from values: ``ShadingPoint(shininess=...)``."""

    def __init__(self, _sources=None, **values):
        self._sources = _sources or {}
        self.__dict__.update(values)

    def __getattr__(self, name):
        sources = self.__dict__.get("_sources", {})
        if name not in sources:
            raise AttributeError(f"the shading point has no parameter '{name}'; it has "
                                 f"{', '.join(sorted(set(sources) | set(self.__dict__) - {'_sources'}))}")
        value = sources[name]()
        setattr(self, name, value)  # evaluated once per call
        return value


class ShadingModel:
    """Base class of a shading model. Write ``diffuse`` and/or ``specular``
    (each BSDF × cos θo in the local frame, ``wi`` to the eye, ``wo`` to the
    light; the plugin makes both zero where the eye is below the horizon,
    and where the light is, unless the model shades past the terminator),
    declare ``parameters``; ``sample``/``pdf`` are optional.

    Class attributes:

    - ``parameters``: name -> :class:`Float` or :class:`RGB` (default,
      bounds, a slider's range), or a bare default (a float, an RGB triple).
    - ``bounds``: name -> (minimum, maximum) of a parameter declared by a
      bare default (a float, or every channel of an RGB one).
    - ``options``: name -> the allowed strings, the first the default:
      choices that change the kernel (e.g. the lobe), passed to ``__init__``.
    - ``energy_conserving``, ``reciprocal``: claims the harness holds the
      model to (:func:`mitsuba_phong.testing.check_model`).
    - ``shades_past_terminator``: the model is not zero where N·L <= 0 (wrap
      lighting, Gooch's tone from cool to warm): the plugin then evaluates
      it for lights below the horizon too, and the default sampler covers
      the whole sphere. Mitsuba's integrators trace shadow rays, which a
      closed surface blocks there; the ``course`` integrator (no shadows by
      default) lets such light reach it.
    - ``shades_turned_away``: the model's maths holds where the eye is below
      the (interpolated) normal's horizon, wi.z <= 0, and stays finite there:
      the ``course`` integrator then shades the pixels a front-facing mesh
      covers where its interpolated normal turns away from the eye (at
      silhouettes) as the lecture's fragment shader does, with only
      max(N·L, 0) cutting the model. Mitsuba's integrators never ask: for
      them the model stays zero where the eye is below the horizon.
    - ``anisotropic``: the model depends on the tangent (+x of the local
      frame, the surface's dp/du): the plugin flags it, and the ``course``
      integrator then computes the UV tangent frame at its hits.
    - ``nondifferentiable``: the parameters eval is piecewise constant in (or
      jumps with), whose gradients check_model does not compare.
    - ``discontinuities``: name -> the values of a parameter at which eval
      jumps (course_phong's s = 0): check_model draws them, and compares no
      gradient at a setting on a jump (it says so in its report); elsewhere
      no difference stencil reaches across one.
    - ``branches``: name -> values where the model's code branches (a
      ``dr.select`` on the parameter): check_model draws them too.

    A specular component is assumed to scale with ``specular_reflectance``: a
    constant black one leaves the component out of the kernel."""

    parameters: dict = {}
    bounds: dict = {}
    options: dict = {}
    energy_conserving = False
    reciprocal = False
    shades_past_terminator = False
    shades_turned_away = False
    anisotropic = False
    nondifferentiable: tuple = ()
    discontinuities: dict = {}
    branches: dict = {}

    def __init__(self, **options):
        unknown = set(options) - set(self.options)
        if unknown:
            raise ValueError(f"{type(self).__name__}: unknown options {sorted(unknown)}")

    # ---------------------------------------------------------------- the BSDF

    def shaded(self, wi, wo, turned_away: bool = False):
        """Where the model may be non-zero: the eye above the horizon (or,
        ``turned_away`` and the model :attr:`shades_turned_away`, anywhere),
        and the light too unless the model shades past the terminator."""
        eye = True if turned_away and self.shades_turned_away else (wi.z > 0.0)
        return eye if self.shades_past_terminator else eye & (wo.z > 0.0)

    def value(self, wi, wo, p, diffuse: bool = True, specular: bool = True, turned_away: bool = False):
        """BSDF × cos θo of the components asked for (Python bools, decided when
        the kernel is traced: a component left out has no code in it), zero
        outside :meth:`shaded` (``turned_away``: the lecture's view). A
        component that returns no drjit value is a :class:`ReturnTypeError`."""
        value = returned(self, "diffuse", self.diffuse(wi, wo, p)) \
            if diffuse and "diffuse" in self.components() else None
        if specular and "specular" in self.components():
            term = returned(self, "specular", self.specular(wi, wo, p))
            value = term if value is None else value + term
        if value is None:
            return dr.zeros(mi.Spectrum, dr.width(wo))
        return dr.select(self.shaded(wi, wo, turned_away), value, 0.0)

    @classmethod
    def offers_world(cls) -> bool:
        """Whether every component has a world-space form (``diffuse_world``,
        ``specular_world``: the same value from :class:`WorldDirections`), so
        that :meth:`value_world` needs no shading frame; never for an
        anisotropic model (its tangent is the frame's)."""
        return not cls.anisotropic and all(callable(getattr(cls, f"{name}_world", None))
                                           for name in cls.components())

    def value_world(self, d, p, diffuse: bool = True, specular: bool = True, turned_away: bool = False):
        """:meth:`value` from world-space directions ``d`` (a
        :class:`WorldDirections`) by the ``*_world`` components (only where
        :meth:`offers_world`), zero outside :meth:`shaded` (whose wi.z and
        wo.z are N·V and N·L). The caller applies its own mask where the
        light is seen."""
        terms = [getattr(self, f"{name}_world")(d, p) for name, wanted in (("diffuse", diffuse), ("specular", specular))
                 if wanted and name in self.components()]
        if not terms:
            return dr.zeros(mi.Spectrum, dr.width(d.wo))
        value = returned(self, "value_world", terms[0] if len(terms) == 1 else terms[0] + terms[1])
        return dr.select(self.shaded(mi.Vector3f(0.0, 0.0, d.cos_i), mi.Vector3f(0.0, 0.0, d.cos_o), turned_away),
                         value, 0.0)

    def density(self, wi, wo, p, diffuse: bool = True, specular: bool = True):
        """The density of :meth:`sample`, zero outside :meth:`shaded` (and
        where no component is asked for)."""
        if not (diffuse or specular):
            return dr.zeros(mi.Float, dr.width(wo))
        return dr.select(self.shaded(wi, wo), returned(self, "pdf", self.pdf(wi, wo, p, diffuse, specular)), 0.0)

    # ---------------------------------------------------------------- sampling

    def sample(self, wi, sample1, sample2, p, diffuse: bool, specular: bool):
        """(wo, whether the specular component was sampled) — by default
        cosine-weighted directions mixed with a share UNIFORM_SHARE of uniform
        ones (on the whole sphere for a model that shades past the
        terminator), which covers whatever the components return where the
        model is shaded (also models that stay bright at grazing angles)."""
        uniform = sample1 < UNIFORM_SHARE
        spread = mi.warp.square_to_uniform_sphere(sample2) if self.shades_past_terminator \
            else mi.warp.square_to_uniform_hemisphere(sample2)
        wo = dr.select(uniform, spread, mi.warp.square_to_cosine_hemisphere(sample2))
        return wo, mi.Bool(specular and not diffuse)

    def pdf(self, wi, wo, p, diffuse: bool, specular: bool):
        """Density of :meth:`sample`."""
        spread = 0.25 * dr.inv_pi if self.shades_past_terminator \
            else dr.select(wo.z > 0.0, 0.5 * dr.inv_pi, 0.0)
        return (1.0 - UNIFORM_SHARE) * dr.maximum(wo.z, 0.0) * dr.inv_pi + UNIFORM_SHARE * spread

    # ---------------------------------------------------------------- declaration

    @classmethod
    def components(cls) -> list[str]:
        """The components the model defines: "diffuse", "specular" or both."""
        return [name for name in ("diffuse", "specular") if callable(getattr(cls, name, None))]


class WorldDirections:
    """The directions of a world-space evaluation: the shading normal ``n``,
    ``wi`` to the eye (V), ``wo`` to the light (L), all unit world vectors,
    and their cosines ``cos_i`` = N·V and ``cos_o`` = N·L, formed once."""

    def __init__(self, n, wi, wo):
        self.n, self.wi, self.wo = n, wi, wo
        self.cos_i, self.cos_o = dr.dot(n, wi), dr.dot(n, wo)


# ---------------------------------------------------------------- lobe mixtures

def mixture_pdf(wo, q, lobe_pdf=None):
    """Density of :func:`mixture_sample`: (1 − q)·max(cos θo, 0)/π + q·lobe_pdf
    (the cosine alone where there is no lobe)."""
    pdf = (1.0 - q) * (dr.maximum(wo.z, 0.0) * dr.inv_pi)
    return pdf if lobe_pdf is None else pdf + q * lobe_pdf


def mixture_sample(sample1, sample2, q, lobe_sample=None):
    """(wo, whether the lobe was picked): with probability ``q`` (``sample1 <
    q``) the direction ``lobe_sample`` draws from ``sample2`` (a direction, or
    None: no lobe), else a cosine-weighted one from ``sample2``. How a model
    mixes a diffuse term's sampling with its highlight's."""
    wo = mi.warp.square_to_cosine_hemisphere(sample2)
    if lobe_sample is None:
        return wo, mi.Bool(False)
    picked = sample1 < q
    return dr.select(picked, lobe_sample, wo), picked


#: The claims a model declares, each a bool.
CLAIMS = ("energy_conserving", "reciprocal", "shades_past_terminator", "shades_turned_away", "anisotropic")


def is_shipped(model: type) -> bool:
    """Whether ``model`` ships with the lab (defined in ``mitsuba_phong.models``)."""
    return model.__module__.startswith(f"{__package__}.")


def shipped_models() -> list[str]:
    """The registered names of the shipped models, the lecture's first."""
    return sorted((name for name, model in MODELS.items() if is_shipped(model)),
                  key=lambda name: (name != "course_phong", name))


def _check_places(name: str, model: type) -> None:
    """``nondifferentiable``, ``discontinuities`` and ``branches`` name
    declared float parameters; the values are finite and within the bounds."""
    import math

    declared = parameters_of(model)
    if not isinstance(model.nondifferentiable, (tuple, list)) or \
            set(model.nondifferentiable) - set(declared):
        raise TypeError(f"register_model: '{name}': nondifferentiable must name declared parameters, "
                        f"got {model.nondifferentiable!r}")
    for attribute in ("discontinuities", "branches"):
        places = getattr(model, attribute)
        if not isinstance(places, dict):
            raise TypeError(f"register_model: '{name}': {attribute} must be a dict of parameter -> values, "
                            f"got {places!r}")
        for key, values in places.items():
            parameter = declared.get(key)
            ok = parameter is not None and len(parameter.values()) == 1 and isinstance(values, (tuple, list)) and \
                all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and
                    parameter.bounds[0] <= v <= parameter.bounds[1] for v in values)
            if not ok:
                raise TypeError(f"register_model: '{name}': {attribute}['{key}'] must be finite values within "
                                f"the bounds of a declared float parameter, got {values!r}")


def register_model(name: str, model: type) -> None:
    """Make ``model`` (a ShadingModel subclass) available as ``"model": name``;
    its declaration is checked here, with errors naming what is wrong. A name
    registered before by another of your models is replaced (a notebook's
    cell run again); the shipped models' names are not."""
    if not (isinstance(name, str) and re.fullmatch(r"\S+", name)):
        raise TypeError(f"register_model: a model's name is a non-empty string without spaces, got {name!r}")
    if not (isinstance(model, type) and issubclass(model, ShadingModel)):
        raise TypeError(f"register_model: '{name}' must be a ShadingModel subclass, got {model!r}")
    if name in MODELS and MODELS[name] is not model and is_shipped(MODELS[name]):
        raise TypeError(f"register_model: '{name}' is a shipped model ({MODELS[name].__module__}."
                        f"{MODELS[name].__name__}); register yours under another name")
    if not model.components():
        raise TypeError(f"register_model: '{name}' defines neither diffuse() nor specular()")
    try:
        parameters_of(model)
    except TypeError as error:
        raise TypeError(f"register_model: '{name}': {error}") from None
    if not isinstance(model.options, dict):
        raise TypeError(f"register_model: '{name}': options must be a dict of name -> choices, "
                        f"got {model.options!r}")
    for key, choices in model.options.items():
        if key in RESERVED or key in model.parameters or isinstance(choices, str) or \
                not isinstance(choices, (tuple, list)) or not choices or \
                not all(isinstance(c, str) and c for c in choices):
            raise TypeError(f"register_model: '{name}': option '{key}' must be a tuple of its choices "
                            f"(non-empty strings, the first the default), got {choices!r}")
    _check_places(name, model)
    for claim in CLAIMS:
        if not isinstance(getattr(model, claim), bool):
            raise TypeError(f"register_model: '{name}': '{claim}' must be True or False, "
                            f"got {getattr(model, claim)!r}")
    MODELS[name] = model


def import_models(source: str) -> list[str]:
    """Run the Python file ``source`` (``my_models.py``) or import the module
    of that name (``my_package.models``, also from the working folder), whose
    code registers shading models with :func:`register_model`; returns the
    names it registered. What it raises (SystemExit, GeneratorExit, any
    BaseException but KeyboardInterrupt, which stays an interrupt), and a
    source that registers none, are one-line ImportErrors naming it."""
    import importlib
    import importlib.util
    import os
    import sys

    before = dict(MODELS)
    as_file = source.endswith(".py") or os.sep in source or "/" in source
    if not as_file and os.path.isfile(source):
        raise ImportError(f"models from '{source}': a Python file (NAME.py) or a module name")
    try:
        if as_file:
            if not os.path.isfile(source):
                raise ImportError(f"no such file: {source}")
            name = f"mitsuba_phong_models_{os.path.splitext(os.path.basename(source))[0]}"
            spec = importlib.util.spec_from_file_location(name, source)
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module  # dataclasses, pickling and the like look it up
            spec.loader.exec_module(module)
        else:
            sys.path.insert(0, os.getcwd())  # as `python -m` has it
            try:
                importlib.import_module(source)
            finally:
                sys.path.remove(os.getcwd())
    except KeyboardInterrupt:  # Ctrl-C (and the command line's signals) stay an interrupt
        raise
    except SystemExit as error:
        raise ImportError(f"models from '{source}' called sys.exit({error.code!r})") from None
    except BaseException as error:  # the user's code: whatever it raises (GeneratorExit, a
        # BaseException of its own), named in one line
        text = " ".join(str(error).split())
        raise ImportError(f"models from '{source}' failed to load: {type(error).__name__}"
                          f"{': ' + text if text else ''}") from error
    added = sorted(name for name in MODELS if before.get(name) is not MODELS[name])
    if not added:
        raise ImportError(f"models from '{source}': it registered no model; call "
                          f"mitsuba_phong.models.register_model(NAME, CLASS) in it")
    return added


def load_entry_points() -> list[str]:
    """Register the models that installed packages declare in the entry-point
    group ``mitsuba_phong.models`` (``name = "module:Class"``); returns their
    names. A broken entry point is an error naming it."""
    from importlib.metadata import entry_points

    global _loading
    if _loading:  # a model's module that calls init() itself: loading already
        return []
    names = []
    _loading = True
    try:
        for entry in entry_points(group=ENTRY_POINT_GROUP):
            names.append(_load(entry))
    finally:
        _loading = False
    return names


_loading = False


def _load(entry) -> str:
    """Register one entry point's model; returns its name."""
    try:
        model = entry.load()
    except Exception as error:  # an import error of a third-party package, named
        raise ImportError(f"mitsuba_phong: the model entry point '{entry.name} = "
                          f"{entry.value}' failed to load: {error}") from error
    if MODELS.get(entry.name, model) is not model:  # not silently replacing another
        raise ImportError(f"mitsuba_phong: the model entry point '{entry.name} = "
                          f"{entry.value}' takes a name already registered "
                          f"({MODELS[entry.name].__module__}.{MODELS[entry.name].__name__})")
    register_model(entry.name, model)
    return entry.name
