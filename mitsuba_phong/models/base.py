"""What a shading model is: :class:`ShadingModel`, the parameters it declares,
and the registry that ``{"type": "shading_model", "model": NAME}`` reads."""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi

#: name -> ShadingModel subclass
MODELS: dict[str, type] = {}
#: Property names of the ``shading_model`` plugin that models cannot declare.
RESERVED = ("model", "diffuse_reflectance", "specular_reflectance")
#: Entry-point group of third-party models (``name = "module:Class"``).
ENTRY_POINT_GROUP = "mitsuba_phong.models"
#: Largest channel of an RGB parameter without declared bounds (the gate's
#: largest reflectance).
MAX_CHANNEL = 1e6
#: Share of uniform-hemisphere directions in the default sampler.
UNIFORM_SHARE = 0.1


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
    light; the plugin makes both zero below either horizon), declare
    ``parameters``; ``sample``/``pdf`` are optional.

    Class attributes:

    - ``parameters``: name -> default, a float or an RGB triple. Each becomes
      a property of the ``shading_model`` plugin taking a value or a texture,
      traversed under its name (differentiable, swept without re-tracing).
    - ``bounds``: name -> (minimum, maximum) of a float parameter or of
      every channel of an RGB one (default: any finite value).
    - ``options``: name -> the allowed strings, the first the default:
      choices that change the kernel (e.g. the lobe), passed to ``__init__``.
    - ``energy_conserving``, ``reciprocal``: claims the harness holds the
      model to (:func:`mitsuba_phong.testing.check_model`).
    - ``anisotropic``: the model depends on the tangent (+x of the local
      frame, the surface's dp/du): the plugin flags it, and the ``course``
      integrator then computes the UV tangent frame at its hits.
    - ``nondifferentiable``: the parameters eval is piecewise constant in (or
      jumps with), whose gradients check_model does not compare.

    A specular component is assumed to scale with ``specular_reflectance``: a
    constant black one leaves the component out of the kernel."""

    parameters: dict = {}
    bounds: dict = {}
    options: dict = {}
    energy_conserving = False
    reciprocal = False
    anisotropic = False
    nondifferentiable: tuple = ()

    def __init__(self, **options):
        unknown = set(options) - set(self.options)
        if unknown:
            raise ValueError(f"{type(self).__name__}: unknown options {sorted(unknown)}")

    # ---------------------------------------------------------------- the BSDF

    def value(self, wi, wo, p, diffuse: bool = True, specular: bool = True):
        """BSDF × cos θo of the components asked for (Python bools, decided when
        the kernel is traced: a component left out has no code in it), zero
        below either horizon."""
        value = self.diffuse(wi, wo, p) if diffuse and "diffuse" in self.components() else None
        if specular and "specular" in self.components():
            term = self.specular(wi, wo, p)
            value = term if value is None else value + term
        if value is None:
            return dr.zeros(mi.Spectrum, dr.width(wo))
        return dr.select((wi.z > 0.0) & (wo.z > 0.0), value, 0.0)

    def density(self, wi, wo, p, diffuse: bool = True, specular: bool = True):
        """The density of :meth:`sample`, zero below either horizon (and where
        no component is asked for)."""
        if not (diffuse or specular):
            return dr.zeros(mi.Float, dr.width(wo))
        return dr.select((wi.z > 0.0) & (wo.z > 0.0), self.pdf(wi, wo, p, diffuse, specular), 0.0)

    # ---------------------------------------------------------------- sampling

    def sample(self, wi, sample1, sample2, p, diffuse: bool, specular: bool):
        """(wo, whether the specular component was sampled) — by default
        cosine-weighted directions mixed with a share UNIFORM_SHARE of uniform
        ones, which covers whatever the components return above the horizon
        (also models that stay bright at grazing angles)."""
        uniform = sample1 < UNIFORM_SHARE
        wo = dr.select(uniform, mi.warp.square_to_uniform_hemisphere(sample2),
                       mi.warp.square_to_cosine_hemisphere(sample2))
        return wo, mi.Bool(specular and not diffuse)

    def pdf(self, wi, wo, p, diffuse: bool, specular: bool):
        """Density of :meth:`sample`."""
        return dr.select(wo.z > 0.0, (1.0 - UNIFORM_SHARE) * wo.z * dr.inv_pi
                         + UNIFORM_SHARE * 0.5 * dr.inv_pi, 0.0)

    # ---------------------------------------------------------------- declaration

    @classmethod
    def components(cls) -> list[str]:
        """The components the model defines: "diffuse", "specular" or both."""
        return [name for name in ("diffuse", "specular") if callable(getattr(cls, name, None))]


def register_model(name: str, model: type) -> None:
    """Make ``model`` (a ShadingModel subclass) available as ``"model": name``;
    its declaration is checked here, with errors naming what is wrong."""
    if not (isinstance(model, type) and issubclass(model, ShadingModel)):
        raise TypeError(f"register_model: '{name}' must be a ShadingModel subclass, got {model!r}")
    if not model.components():
        raise TypeError(f"register_model: '{name}' defines neither diffuse() nor specular()")
    for key, default in model.parameters.items():
        if key in RESERVED or not key.isidentifier():
            raise TypeError(f"register_model: '{name}' cannot declare a parameter '{key}'")
        if not (isinstance(default, (int, float)) or
                (isinstance(default, (tuple, list)) and len(default) == 3)):
            raise TypeError(f"register_model: '{name}': the default of '{key}' must be a float or "
                            f"an RGB triple, got {default!r}")
    for key, bound in model.bounds.items():
        if key not in model.parameters or len(bound) != 2 or not bound[0] <= bound[1]:
            raise TypeError(f"register_model: '{name}': bounds of '{key}' must be (minimum, maximum) "
                            f"of a declared parameter, got {bound!r}")
    for key, choices in model.options.items():
        if key in RESERVED or key in model.parameters or not choices or \
                not all(isinstance(c, str) for c in choices):
            raise TypeError(f"register_model: '{name}': option '{key}' must list its strings")
    MODELS[name] = model


def bounds_of(model: type, key: str) -> tuple[float, float]:
    """The declared bounds of ``key``; by default any finite float, and RGB
    channels in [0, 1e6] (colours: light adds, as the validation gate has it)."""
    if isinstance(model.parameters[key], (int, float)):
        default = (-math.inf, math.inf)
    else:
        default = (0.0, MAX_CHANNEL)
    return tuple(model.bounds.get(key, default))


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
