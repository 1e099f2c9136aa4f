"""The edits the lab makes to a scene's XML tree, in one place: a shading
model on every BSDF (``--model``), a sampler in every sensor (``--sampler``,
the accuracy study), sample counts rounded as the sampler takes them, a
model option or an integrator property set (the accuracy study's
settings, a term view's AOV), the property of the plugin that holds a
traverse key (the viewer's values, for Save) and a plugin's choice (the
viewer's switches). Each takes the tree's root element and edits it in
place; :class:`mitsuba_phong.scene.SceneFile` calls them, and the faces
call its methods, never the XML.

A BSDF is found as Mitsuba finds it: nested in its shape or wrapper, or by
``<ref id=…/>`` with or without a ``name`` (``<ref name="bsdf" id="mat"/>``
in a shape, ``<ref name="front" id="mat"/>`` in a ``twosided``): a ref
counts as a BSDF where its id is a BSDF's."""

from __future__ import annotations

import copy
import re
import xml.etree.ElementTree as ElementTree

from .. import samplers

#: The shading model's properties that another BSDF's carry over (a
#: Mitsuba ``diffuse`` BSDF's reflectance becomes the diffuse reflectance).
CARRIED = {"diffuse_reflectance": "diffuse_reflectance", "reflectance": "diffuse_reflectance",
           "specular_reflectance": "specular_reflectance"}
#: Shapes that hold other shapes, not a BSDF of their own.
GROUPS = ("instance", "shapegroup")


def text(value) -> str:
    """A Python value as Mitsuba's text: a sequence's items separated by
    commas (an RGB, a point), a bool as true or false."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return ", ".join(text(v) for v in value)
    return str(value)


def child(element, name: str):
    """The child a traverse key's part names: by its name, or a nested plugin by its tag."""
    for c in element:
        if c.get("name") == name or (c.get("name") is None and c.tag == name):
            return c
    return None


def replace_child(element, new) -> None:
    """``new`` in place of ``element``'s child of its name (appended where there is none)."""
    old = child(element, new.get("name"))
    if old is None:
        element.append(new)
    else:
        element[list(element).index(old)] = new


def holder(root, key: str):
    """(the element of the plugin that holds traverse key ``key``, the key's
    leaf), or (None, None) where the key's plugin is not in the tree: the
    element of the key's first part's id (not a ``<ref>``), then a child
    for each further part (a texture's ``value``: the texture itself)."""
    parts = key.split(".")
    if parts[-1] == "value" and len(parts) > 2:
        parts = parts[:-1]  # a texture's value: the texture element itself
    element = next((e for e in root.iter() if e.get("id") == parts[0] and e.tag != "ref"), None)
    for part in parts[1:-1]:
        element = None if element is None else child(element, part)
    return (element, parts[-1]) if element is not None else (None, None)


def _number(x) -> str:
    return f"{float(x):.9g}"  # a float32 exactly


def set_property(root, key: str, tag: str, value, name: str | None = None) -> None:
    """The plugin holding traverse key ``key`` (:func:`holder`) gets the
    property ``name`` (default: the key's leaf) as ``<tag value=…>``, in
    place of one of that name: a string as it is, numbers with 9
    significant digits (a float32 exactly), a sequence's separated by
    commas; a ``transform``'s ``value`` is the 16 numbers of its matrix,
    row by row. ValueError where the tree has no such plugin."""
    element, leaf = holder(root, key)
    if element is None:
        raise ValueError(f"no plugin of the scene holds '{key}'")
    new = ElementTree.Element(tag, name=name or leaf)
    if tag == "transform":
        ElementTree.SubElement(new, "matrix", value=" ".join(map(_number, value)))
    elif isinstance(value, str):
        new.set("value", value)
    else:
        new.set("value", ", ".join(map(_number, value if isinstance(value, (list, tuple)) else [value])))
    replace_child(element, new)


def set_choice(root, prefix: str, option: str, choice: str) -> None:
    """The string property ``option`` of one plugin set to ``choice``: the
    integrator's (``prefix`` "integrator") or that of the plugin whose
    traverse keys start with ``prefix`` (``sphere.bsdf``). A shading_model's
    ``model`` keeps only the reflectances and the parameters the new model
    declares."""
    from ..models import MODELS
    from ..models.parameters import parameters_of

    element = root.find("integrator") if prefix == "integrator" else holder(root, f"{prefix}.x")[0]
    if option == "model":  # only what the new model takes stays
        keep = {"diffuse_reflectance", "specular_reflectance", *parameters_of(MODELS[choice])}
        for c in list(element):
            if c.get("name") and c.get("name") not in keep:
                element.remove(c)
    replace_child(element, ElementTree.Element("string", name=option, value=choice))


def integrator_alone(root, strings: dict):
    """A copy of the integrator's element as a scene of its own (the tree's
    version), with the string properties ``strings`` set (a term view's
    ``aovs``)."""
    element = copy.deepcopy(root.find("integrator"))
    for name, value in strings.items():
        replace_child(element, ElementTree.Element("string", name=name, value=value))
    element.set("version", root.get("version", "3.0.0"))
    return element


def bsdf_prefix(root, shape_id: str, bsdf_id: str) -> str | None:
    """The prefix of the traverse keys of shape ``shape_id``'s BSDF
    (``bsdf_id``: its id as Mitsuba gives it): ``SHAPE.bsdf`` where the
    shape nests it, ``bsdf_id`` where it refers to it; None where the tree
    has no shape of that id."""
    element = next((e for e in root.iter("shape") if e.get("id") == shape_id), None)
    if element is None:
        return None
    return f"{shape_id}.bsdf" if element.find("bsdf") is not None else bsdf_id


def _bsdf_ids(root) -> set[str]:
    return {bsdf.get("id") for bsdf in root.iter("bsdf") if bsdf.get("id")}


def holds_bsdf(element, bsdf_ids) -> bool:
    """Whether ``element`` (a shape, a BSDF) holds a BSDF: nested, or by a
    reference to a BSDF's id, named or not."""
    return element.find("bsdf") is not None or any(
        child.tag == "ref" and child.get("id") in bsdf_ids for child in element)


def put_model(root, name: str, notes: list[str]) -> None:
    """The shading model ``name`` on every BSDF that holds no other BSDF (a
    ``twosided`` or ``blendbsdf`` keeps its wrapper, the BSDF in it gets the
    model), and on every shape that has none (Mitsuba gives it a diffuse
    one): its reflectances carry over (a Mitsuba ``diffuse``'s reflectance as
    the diffuse one), and those of the model's parameters and options the
    BSDF gives. Diffuse BSDFs (and shapes without one) that gain the
    model's highlight are noted: a matte wall becomes shiny."""
    from ..models import MODELS

    if name not in MODELS:
        raise ValueError(f"model '{name}' is not registered; the models: {', '.join(sorted(MODELS))}")
    model = MODELS[name]
    kept = {**CARRIED, **{key: key for key in [*model.parameters, *model.options]}}
    bsdf_ids = _bsdf_ids(root)
    shiny = "specular" in model.components()
    gained = []  # diffuse-only BSDFs that gain the model's highlight
    parents = {child: parent for parent in root.iter() for child in parent}
    for bsdf in root.iter("bsdf"):
        if holds_bsdf(bsdf, bsdf_ids):
            continue
        children = [c for c in bsdf if c.get("name") in kept]
        if shiny and bsdf.get("type") == "diffuse":
            holder = parents.get(bsdf)  # an unnamed one by what holds it
            gained.append(f"'{bsdf.get('id')}'" if bsdf.get("id") else
                          f"the one in '{holder.get('id') or holder.get('type')}'")
        for child in list(bsdf):
            bsdf.remove(child)
        bsdf.set("type", "shading_model")
        ElementTree.SubElement(bsdf, "string", name="model", value=name)
        for child in children:
            child.set("name", kept[child.get("name")])
            bsdf.append(child)
    for shape in root.iter("shape"):
        if shape.get("type") not in GROUPS and not holds_bsdf(shape, bsdf_ids):
            bsdf = ElementTree.SubElement(shape, "bsdf", type="shading_model")
            ElementTree.SubElement(bsdf, "string", name="model", value=name)
            gained.append(f"shape '{shape.get('id') or shape.get('type')}'")
    if shiny and gained:
        shown = ", ".join(gained[:4]) + (f" and {len(gained) - 4} more" if len(gained) > 4 else "")
        notes.append(f"--model {name}: {len(gained)} diffuse BSDF{'s' if len(gained) > 1 else ''} ({shown}) "
                     f"gain{'' if len(gained) > 1 else 's'} the model's white highlight (specular_reflectance "
                     f"1); for a matte look give {'them' if len(gained) > 1 else 'it'} "
                     f"<rgb name=\"specular_reflectance\" value=\"0\"/>")


def put_sampler(root, kind: samplers.Sampler) -> None:
    """The sampler ``kind`` in every sensor, with the count and seed it had."""
    for sensor in root.iter("sensor"):
        sampler = sensor.find("sampler")
        if sampler is None:
            sampler = ElementTree.SubElement(sensor, "sampler")
        sampler.set("type", kind.name)


def round_sample_counts(root, notes: list[str]) -> None:
    """Each sampler's sample_count (Mitsuba's default: 4) rounded up to one
    its sampler takes, and noted; an unknown type is left to Mitsuba."""
    for sampler in root.iter("sampler"):
        if sampler.get("type") not in samplers.SAMPLERS:
            continue
        kind = samplers.named(sampler.get("type"))
        count = sampler.find("integer[@name='sample_count']")
        if count is None:
            count = ElementTree.SubElement(sampler, "integer", name="sample_count", value="4")
        if re.fullmatch(r"\d+", count.get("value", "")) and kind.note(int(count.get("value"))):
            notes.append(kind.note(int(count.get("value"))))
            count.set("value", str(kind.rounded(int(count.get("value")))))


def model_bsdfs(root, option: str):
    """The BSDF elements whose shading model declares ``option``: a
    ``shading_model`` naming such a model, or a short-name plugin of one
    (``course_phong``)."""
    from ..models import MODELS

    for bsdf in root.iter("bsdf"):
        name = bsdf.get("type")
        if name == "shading_model":
            named = bsdf.find("string[@name='model']")
            name = None if named is None else named.get("value")
        if name in MODELS and option in MODELS[name].options:
            yield bsdf


def set_option(root, option: str, value: str) -> None:
    """The model option ``option`` set to ``value`` on every BSDF whose
    model has it (the model checks the value when the scene loads)."""
    for bsdf in model_bsdfs(root, option):
        element = bsdf.find(f"string[@name='{option}']")
        if element is None:
            element = ElementTree.SubElement(bsdf, "string", name=option)
        element.set("value", str(value))


def set_integrator_property(root, scene_name: str, tag: str, name: str, value) -> None:
    """The integrator's property ``name`` (an XML ``tag``: integer, float,
    string) set to ``value``; the integrator checks it."""
    integrator = root.find("integrator")
    if integrator is None:
        raise ValueError(f"scene '{scene_name}' has no <integrator> whose '{name}' could be set")
    element = integrator.find(f"*[@name='{name}']")
    if element is None:
        element = ElementTree.SubElement(integrator, tag, name=name)
    element.tag = tag
    element.set("value", text(value))
