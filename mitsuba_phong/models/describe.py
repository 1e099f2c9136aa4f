"""What ``mitsuba-phong models`` prints: each registered model's source,
components, claims, parameters and options, read from its declaration."""

from __future__ import annotations

import itertools

from .base import ENTRY_POINT_GROUP, MODELS, is_shipped
from .parameters import parameters_of

#: The claims listed for each model, and how they are named.
CLAIMS = {"energy_conserving": "energy conserving", "reciprocal": "reciprocal",
          "shades_past_terminator": "past terminator"}


def claim(model: type, attribute: str) -> str:
    """Whether ``model`` claims ``attribute`` (energy_conserving, reciprocal, …):
    "yes", "no", "with OPTION=CHOICE[|CHOICE]" where one option decides it
    (the instances of every combination of options are asked: CoursePhong
    sets its claims from its normalization), or "depends on the options"."""
    keys = list(model.options)
    combinations = list(itertools.islice(
        itertools.product(*(model.options[k] for k in keys)), 4096))
    claims = {}
    try:
        for values in combinations:
            claims[values] = bool(getattr(model(**dict(zip(keys, values))), attribute))
    except Exception:  # a constructor that wants more than its options: the class's claim
        return "yes" if getattr(model, attribute) else "no"
    if all(claims.values()):
        return "yes"
    if not any(claims.values()):
        return "no"
    for index, key in enumerate(keys):
        decided = {}
        for values, holds in claims.items():
            decided.setdefault(values[index], set()).add(holds)
        if all(len(v) == 1 for v in decided.values()):
            choices = [c for c in model.options[key] if decided.get(c) == {True}]
            return f"with {key}={'|'.join(choices)}"
    return "depends on the options"


def source(name: str, model: type) -> str:
    """"built-in", the installed package's entry point that registered it, or
    the module that did."""
    from importlib.metadata import entry_points

    for entry in entry_points(group=ENTRY_POINT_GROUP):
        if entry.name == name and f"{model.__module__}:{model.__qualname__}" == \
                entry.value.replace(" ", ""):
            distribution = entry.dist.name if getattr(entry, "dist", None) else "a package"
            return f"entry point of {distribution} ({entry.value})"
    if is_shipped(model):
        return f"built-in ({model.__module__}:{model.__qualname__})"
    return f"registered by {model.__module__}:{model.__qualname__}"


def table(rows, indent: str = "  ") -> list[str]:
    """Rows of cells as aligned text lines."""
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return [(indent + "  ".join(cell.ljust(w) for cell, w in zip(row, widths))).rstrip()
            for row in rows]


def listing() -> str:
    """For each registered model its source, components, claims, and tables
    of its parameters and options."""
    lines = ["Every model also takes diffuse_reflectance (default 0.5) and specular_reflectance "
             "(default 1), colours or textures; parameters take a value or a texture.", ""]
    for name in sorted(MODELS):
        model = MODELS[name]
        lines.append(f"{name}: {source(name, model)}")
        lines += table([["components:", ", ".join(model.components())]] +
                       [[f"{label}:", claim(model, attribute)] for attribute, label in CLAIMS.items()])
        parameters = parameters_of(model)
        if parameters:
            lines += table([["parameter", "default", "bounds"]] +
                           [[key, p.shown_default(), p.shown_bounds()] for key, p in parameters.items()])
        else:
            lines.append("  parameters: none")
        if model.options:
            lines += table([["option", "choices (the first is the default)"]] +
                           [[key, ", ".join(choices)] for key, choices in model.options.items()])
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"
