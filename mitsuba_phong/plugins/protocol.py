"""The lab's plugin protocol, in one place: the pieces the integrator, the
viewer, the sweep and the validation gate look for on a plugin, as three
documented protocols. A plugin class declares the one it implements with
``@implements(LabBSDF)`` (nanobind's classes take one base, so not a mixin):
a missing method is a TypeError when the class is defined, a missing
attribute (``m_gate``) one when :func:`require` runs, each naming the piece
and who needs it.

Importable without a Mitsuba variant: the protocols are plain Python.

Call sites (each asks :func:`provides`, but ``validate.KeyChecks``, which
looks for ``m_gate`` on any plugin, Mitsuba's own among them):

- :class:`LabBSDF` — ``validate.KeyChecks`` (``m_gate``: the plugin checks
  its own parameters), ``frozen`` (``has_highlight``, ``keep_highlight``:
  which kernel a frozen sweep records), ``viewer.session`` (``switches``:
  the choices that change the kernel), the viewer's sliders
  (``declared_parameters``).
- :class:`LabIntegrator` — ``viewer.session`` (``check``: refuse a scene
  before tracing; ``switches``; ``term_aovs``: the views), the scene layer
  (``notes``: what a scene written for Mitsuba's lights shows here).
- :class:`LabEmitter` — the ``course`` integrator and the scene layer
  (``ambient``: the course's ambient term for world normals), and
  ``validate.KeyChecks`` (``m_gate``, as for a BSDF).
"""

from __future__ import annotations


class _Protocol:
    """Base of the protocols: ``METHODS`` and ``ATTRIBUTES`` (name -> who
    needs it, what it is). A plugin class does not derive from one (nanobind's
    classes take one base): it declares it with :func:`implements`."""

    METHODS: dict[str, str] = {}
    ATTRIBUTES: dict[str, str] = {}


def implements(protocol):
    """Class decorator: the plugin class has every method of ``protocol``
    (TypeError naming the missing ones, and who needs each, when the class is
    defined); :func:`require` checks an instance's attributes. Records the
    protocol as ``lab_protocol``."""
    def declare(cls):
        absent = [name for name in protocol.METHODS if not callable(getattr(cls, name, None))
                  or getattr(getattr(cls, name), "__isabstractmethod__", False)]
        if absent:
            raise TypeError(_missing_text(cls.__name__, protocol, absent))
        cls.lab_protocol = protocol
        return cls

    return declare


def _missing_text(name: str, protocol, absent) -> str:
    needs = "; ".join(f"{piece} ({(protocol.METHODS | protocol.ATTRIBUTES)[piece]})" for piece in absent)
    return f"{name} is a {protocol.__name__} but lacks {needs}"


def _abstract(doc: str):
    def method(self, *args, **kwargs):
        raise NotImplementedError(doc)

    method.__isabstractmethod__ = True
    method.__doc__ = doc
    return method


class LabBSDF(_Protocol):
    """A BSDF the lab's tools drive (``shading_model``, ``course_phong``)."""

    METHODS = {
        "has_highlight": "frozen: whether kernels traced now have the specular component",
        "keep_highlight": "frozen and the sweep: keep the specular component in the kernel where its colour is black",
        "switches": "viewer.session: the choices that change the kernel, name -> (choices, the current one)",
        "declared_parameters": "the viewer's sliders: name -> models.parameters.Parameter",
    }
    ATTRIBUTES = {"m_gate": "validate.KeyChecks: a validate.Gate checking the plugin's exposed parameters"}
    has_highlight = _abstract("Whether kernels traced now have the specular component.")
    keep_highlight = _abstract("Keep (True) the specular component in the kernel also where it is black.")
    switches = _abstract("The choices that change the kernel: name -> (choices, the current one).")
    declared_parameters = _abstract("name -> Parameter of each exposed model parameter.")


class LabIntegrator(_Protocol):
    """An integrator the viewer and the scene layer drive (``course``)."""

    METHODS = {
        "check": "viewer.session: refuse a scene it cannot render, before any trace",
        "notes": "scene.file: what a scene written for Mitsuba shows here that its author may not expect",
        "switches": "viewer.session: the choices that change the kernel",
        "term_aovs": "viewer.session: the AOVs that show one term alone (the views)",
    }
    check = _abstract("Refuse a scene this integrator cannot render (raise), before any trace.")
    notes = _abstract("Notes (strings) about a scene written for Mitsuba's integrators.")
    switches = _abstract("The choices that change the kernel: name -> (choices, the current one).")
    term_aovs = _abstract("The AOV names that show one term of the colour alone.")


class LabEmitter(_Protocol):
    """An emitter that gives the course's ambient term (``hemisphere``)."""

    METHODS = {"ambient": "the course integrator and the scene layer: the ambient for world normals N"}
    ATTRIBUTES = {"m_gate": "validate.KeyChecks: a validate.Gate checking the plugin's exposed parameters"}
    ambient = _abstract("The course's ambient for world normals N.")


PROTOCOLS = (LabBSDF, LabIntegrator, LabEmitter)


def missing(plugin, protocol) -> list[str]:
    """The pieces of ``protocol`` that ``plugin`` (an instance) lacks."""
    absent = [name for name in protocol.METHODS if not callable(getattr(plugin, name, None))]
    return absent + [name for name in protocol.ATTRIBUTES if not hasattr(plugin, name)]


def provides(plugin, protocol) -> bool:
    """Whether ``plugin`` has every piece of ``protocol`` (declared or not)."""
    return not missing(plugin, protocol)


def require(plugin, protocol=None) -> None:
    """TypeError naming the pieces a plugin lacks of the protocol it declares
    (:func:`implements`, or ``protocol``); nothing for a plugin of none."""
    declared = getattr(type(plugin), "lab_protocol", None)
    protocols = [protocol] if protocol else [declared] if declared else []
    for p in protocols:
        absent = missing(plugin, p)
        if absent:
            raise TypeError(_missing_text(type(plugin).__name__, p, absent))
