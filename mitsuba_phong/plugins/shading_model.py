from __future__ import annotations

import contextlib

import drjit as dr
import mitsuba as mi

from .. import validate
from ..models import base
from ..models.parameters import parameters_of
from ._plugin import in_lecture_view, is_black, require_variant
from .protocol import LabBSDF, implements, require

require_variant(__name__)

DIFFUSE = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
GLOSSY = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide


class _Unfrozen:
    """A value among a plugin's attributes that ``dr.freeze`` does not take as
    an input of a frozen render (it takes the drjit arrays it finds there,
    and one that comes and goes would change their layout and record anew)."""

    def __init__(self):
        self.value = None


class _PerLane:
    """A texture's stand-in holding one value per lane (:meth:`ShadingModelBSDF.lanes`)."""

    def __init__(self, value):
        self.value = value

    def eval(self, si, active=True):
        return self.value

    def eval_1(self, si, active=True):
        return self.value


@implements(LabBSDF)
class ShadingModelBSDF(mi.BSDF):
    r"""
    .. _bsdf-shading_model:

    A registered shading model (:monosp:`shading_model`)
    ----------------------------------------------------

    .. pluginparameters::

     * - model
       - |string|
       - Name given to :func:`mitsuba_phong.models.register_model` (shipped:
         ``"course_phong"``, ``"toon"``, ``"oren_nayar"``, ``"ward"``, ``"cool_warm"``). (Required)

     * - diffuse_reflectance
       - |spectrum| or |texture|
       - tex, ``p.diffuse_reflectance``. (Default: 0.5)
       - |exposed|, |differentiable|

     * - specular_reflectance
       - |spectrum| or |texture|
       - spec, ``p.specular_reflectance``. (Default: 1.0)
       - |exposed|, |differentiable|

     * - (each parameter the model declares)
       - |float|, |spectrum| or |texture|
       - ``p.<name>``, within the model's bounds. (Default: the model's)
       - |exposed|, |differentiable|

     * - (each option the model declares)
       - |string|
       - One of the model's choices; changes the kernel. (Default: the first)

    The model's ``diffuse`` and ``specular`` are the BSDF's components (flags
    DiffuseReflection and GlossyReflection, in that order): a
    ``BSDFContext`` selects them, and the ``course`` integrator's diffuse and
    specular AOVs follow them. Both are zero where the eye is below the
    horizon (but in the ``course`` integrator's lecture view, for a model
    that ``shades_turned_away``: the silhouettes of meshes), and where the
    light is unless the model shades past the terminator
    (``shades_past_terminator``: wrap lighting, Gooch). A constant
    black ``specular_reflectance`` leaves the specular component out of the
    kernel (unless :meth:`keep_highlight`). Sampling and pdf come from the
    model.
    """

    def __init__(self, props: mi.Properties, model: str | None = None):
        mi.BSDF.__init__(self, props)
        # the short-name plugins (course_phong) fix the model and are named after it
        self.m_plugin = model or "shading_model"
        name = model or props.get("model", "")
        if name not in base.MODELS:
            raise ValueError(f"shading_model: 'model' must be one of "
                             f"{', '.join(sorted(base.MODELS))}, got \"{name}\"")
        self.m_name, model_class = name, base.MODELS[name]
        # errors name the model too: "shading_model (toon): 'bands' must be …"
        plugin = self.m_label = self.m_plugin if model else f"shading_model ({name})"

        # ------------------------------- parameters: reflectances, then the model's
        self.m_diffuse_reflectance = validate.texture(plugin, props, "diffuse_reflectance", 0.5)
        self.m_specular_reflectance = validate.texture(plugin, props, "specular_reflectance", 1.0)
        gate = {"diffuse_reflectance": validate.REFLECTANCE,
                "specular_reflectance": validate.REFLECTANCE}
        self.m_declared = parameters_of(model_class)
        self.m_parameters = {}  # name -> opaque Float, or a texture
        for key, parameter in self.m_declared.items():
            self.m_parameters[key] = parameter.read(plugin, props, key)
            gate[key] = parameter.gate()
        options = {key: validate.choice(plugin, props, key, choices)
                   for key, choices in model_class.options.items()}
        self.m_options = options
        self.m_model = model_class(**options)

        # ------------------------------- components, in the order diffuse, specular
        components = model_class.components()
        self.m_components = [DIFFUSE if c == "diffuse" else GLOSSY for c in components]
        if model_class.anisotropic:
            self.m_components = [flags | mi.BSDFFlags.Anisotropic for flags in self.m_components]
        self.m_flags = self.m_components[0]
        for flags in self.m_components[1:]:
            self.m_flags = self.m_flags | flags
        self.m_index = {c: k for k, c in enumerate(components)}
        self.m_gate = validate.Gate(plugin, gate)
        self.m_keep_highlight = False
        self.m_black = _Unfrozen()  # see _black_replaced()
        self.parameters_changed()
        require(self)  # the lab's protocol (plugins.protocol.LabBSDF): m_gate and the methods

    def parameters_changed(self, keys=()):
        self.m_gate.check(self, keys)  # params.update() passes the same checks as the XML
        # float parameters stay kernel inputs rather than literals baked into the code
        for value in self.m_parameters.values():
            if isinstance(value, mi.Float):
                dr.make_opaque(value)
        # A constant black specular colour leaves the specular component out of
        # the kernel (reading the colour only when it may have changed: not
        # while a frozen sweep of another parameter records)
        if not keys or any(k.startswith("specular_reflectance") for k in keys):
            # (kept, the colour is not read: a read waits for the frame before)
            black = "specular" in self.m_index and not self.m_keep_highlight and \
                is_black(self.m_specular_reflectance)
            self.m_has_specular = "specular" in self.m_index and not black
            # a copy of the black value, held: it shares the value's variables
            # and keeps them alive (no new variable can take their indices)
            value = mi.traverse(self.m_specular_reflectance)["value"] if black else None
            self.m_black.value = None if value is None else type(value)(value)

    def has_highlight(self) -> bool:
        """Whether kernels traced now have the specular component."""
        return self.m_has_specular or self._black_replaced()

    def _black_replaced(self) -> bool:
        """Whether the black specular colour that left the highlight out has
        been replaced without this BSDF being told: a texture shared with
        another BSDF, where Mitsuba's update tells one of its parents. Its
        value is then another variable, and the highlight goes back in (read
        at trace time, where values cannot be: a black tint adds exactly 0)."""
        if self.m_black.value is None:
            return False
        value = mi.traverse(self.m_specular_reflectance)["value"]
        return dr.detail.collect_indices(value) != dr.detail.collect_indices(self.m_black.value)

    def keep_highlight(self, keep: bool) -> None:
        """Keep the specular component in the kernel also where its colour is
        black (``keep``), or leave it out there again. A sweep whose specular
        colour passes through black keeps it, so that every frame replays one
        recording: a black tint times the finite highlight adds exactly 0, the
        pixels of the kernel without it."""
        self.m_keep_highlight = keep
        self.parameters_changed(["specular_reflectance"])

    def switches(self) -> dict[str, tuple[list[str], str]]:
        """The choices that change this BSDF's kernel, name -> (choices, the
        current one): the model of a ``shading_model``, and the model's options."""
        found = {}
        if self.m_plugin == "shading_model":
            found["model"] = (sorted(base.MODELS), self.m_name)
        for option, choices in type(self.m_model).options.items():
            found[option] = (list(choices), self.m_options[option])
        return found

    @contextlib.contextmanager
    def lanes(self, values: dict):
        """Evaluate with one value per lane (the harness's sweeps of a model's
        declared space): ``values`` maps ``diffuse_reflectance``,
        ``specular_reflectance`` (mi.Color3f) and declared parameters (mi.Float,
        or mi.Color3f for an RGB one) to arrays as wide as the queries that
        follow; the specular component stays in the kernel. Restored on exit."""
        saved = (dict(self.m_parameters), self.m_diffuse_reflectance, self.m_specular_reflectance,
                 self.m_has_specular)
        try:
            for key, value in values.items():
                lane = value if isinstance(value, mi.Float) else _PerLane(value)
                if key == "diffuse_reflectance":
                    self.m_diffuse_reflectance = lane
                elif key == "specular_reflectance":
                    self.m_specular_reflectance = lane
                elif key in self.m_parameters:
                    self.m_parameters[key] = lane
                else:
                    raise KeyError(f"{self.m_label}: no parameter '{key}'")
            self.m_has_specular = "specular" in self.m_index
            yield self
        finally:
            (self.m_parameters, self.m_diffuse_reflectance, self.m_specular_reflectance,
             self.m_has_specular) = saved

    def declared_parameters(self) -> dict:
        """The model's parameters by name (:class:`mitsuba_phong.models.base.Parameter`)."""
        return dict(self.m_declared)

    def traverse(self, callback: mi.TraversalCallback):
        flags = +mi.ParamFlags.Differentiable
        callback.put("diffuse_reflectance", self.m_diffuse_reflectance, flags)
        callback.put("specular_reflectance", self.m_specular_reflectance, flags)
        for key, value in self.m_parameters.items():
            callback.put(key, value, flags)

    # ---------------------------------------------------------------- the model's inputs

    def point(self, si, active) -> base.ShadingPoint:
        """The parameters at ``si``, each evaluated when the model reads it."""
        sources = {"diffuse_reflectance": lambda: self.m_diffuse_reflectance.eval(si, active),
                   "specular_reflectance": lambda: self.m_specular_reflectance.eval(si, active)}
        for key, value in self.m_parameters.items():
            sources[key] = lambda value=value, parameter=self.m_declared[key]: parameter.at(value, si, active)
        return base.ShadingPoint(sources)

    def enabled(self, ctx) -> tuple[bool, bool]:
        """Which components the context asks for (decided in Python when the
        kernel is traced: a disabled component has no code in it)."""
        diffuse = "diffuse" in self.m_index and \
            ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, self.m_index["diffuse"])
        specular = self.has_highlight() and \
            ctx.is_enabled(mi.BSDFFlags.GlossyReflection, self.m_index["specular"])
        return diffuse, specular

    # ---------------------------------------------------------------- eval

    @contextlib.contextmanager
    def model_code(self):
        """The model's own code: an error it raises names the model and its type
        (``shading_model (wrap): KeyError: 'k'``); one that returned no drjit
        value says which method and what it returned."""
        try:
            yield
        except base.ReturnTypeError as error:
            raise RuntimeError(f"{self.m_label}: {error}") from None
        except Exception as error:
            raise RuntimeError(f"{self.m_label}: the model's code raised {type(error).__name__}: "
                               f"{error}") from error

    def eval(self, ctx, si, wo, active=True):
        with self.model_code():
            value = self.m_model.value(si.wi, wo, self.point(si, active), *self.enabled(ctx),
                                       turned_away=in_lecture_view(ctx))
        return dr.select(active, value, 0.0)

    def pdf(self, ctx, si, wo, active=True):
        with self.model_code():
            pdf = self.m_model.density(si.wi, wo, self.point(si, active), *self.enabled(ctx))
        return dr.select(active, pdf, 0.0)

    def eval_pdf(self, ctx, si, wo, active=True):
        p, enabled = self.point(si, active), self.enabled(ctx)
        with self.model_code():
            value = self.m_model.value(si.wi, wo, p, *enabled, turned_away=in_lecture_view(ctx))
            pdf = self.m_model.density(si.wi, wo, p, *enabled)
        return dr.select(active, value, 0.0), dr.select(active, pdf, 0.0)

    # ---------------------------------------------------------------- sample

    def sample(self, ctx, si, sample1, sample2, active=True):
        p, (diffuse, specular) = self.point(si, active), self.enabled(ctx)
        with self.model_code():
            drawn = self.m_model.sample(si.wi, sample1, sample2, p, diffuse, specular)
            if not (isinstance(drawn, tuple) and len(drawn) == 2):
                raise base.ReturnTypeError(f"{type(self.m_model).__name__}.sample() returned "
                                           f"{type(drawn).__name__} where (wo, whether the specular "
                                           f"component was sampled) was expected")
            wo = base.returned(self.m_model, "sample", drawn[0], "a direction (mi.Vector3f)")
            picked_specular = drawn[1] if isinstance(drawn[1], bool) else \
                base.returned(self.m_model, "sample", drawn[1], "a mask (mi.Bool) or a bool")
            value = self.m_model.value(si.wi, wo, p, diffuse, specular)
            pdf = self.m_model.density(si.wi, wo, p, diffuse, specular)
        valid = active & (pdf > 0.0)  # rejects wi or wo below the horizon

        bs = mi.BSDFSample3f()
        bs.wo = wo
        bs.pdf = dr.select(valid, pdf, 0.0)
        bs.eta = 1.0
        index_d, index_s = self.m_index.get("diffuse", 0), self.m_index.get("specular", 0)
        bs.sampled_type = dr.select(picked_specular, mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                                    mi.UInt32(+mi.BSDFFlags.DiffuseReflection))
        bs.sampled_component = dr.select(picked_specular, mi.UInt32(index_s), mi.UInt32(index_d))
        return bs, dr.select(valid, value / dr.select(valid, pdf, 1.0), 0.0)

    # ---------------------------------------------------------------- queries

    def eval_diffuse_reflectance(self, si, active=True):
        return self.m_diffuse_reflectance.eval(si, active)

    def to_string(self):
        parameters = "".join(f",\n  {k} = {v}" for k, v in self.m_parameters.items())
        parameters += "".join(f",\n  {k} = \"{v}\"" for k, v in self.m_options.items())
        return (f"{type(self).__name__}[\n  model = \"{self.m_name}\",\n"
                f"  diffuse_reflectance = {self.m_diffuse_reflectance},\n"
                f"  specular_reflectance = {self.m_specular_reflectance}{parameters}\n]")


def register():
    """Register ``shading_model`` for the variant in force."""
    mi.register_bsdf("shading_model", lambda props: ShadingModelBSDF(props))
