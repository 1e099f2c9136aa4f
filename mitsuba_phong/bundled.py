"""The scenes that ship with the package, by name: ``sphere`` is the
installed ``sphere.xml`` (with the meshes it reads beside it).

In a wheel they are package data, ``mitsuba_phong/scenes/``, copied at build
time from the repository's top-level ``scenes/`` folder (pyproject.toml maps
one onto the other); in a source checkout they are read from that folder.
"""

from __future__ import annotations

import os
import pathlib
import re

__all__ = ["SCENES", "describe", "names", "resolve", "scene_path"]


def _folder() -> pathlib.Path:
    package = pathlib.Path(__file__).parent
    installed = package / "scenes"
    if installed.is_dir():
        return installed
    # a source checkout (the repository's pyproject.toml beside the package)
    checkout = package.parent / "scenes"
    if (package.parent / "pyproject.toml").is_file() and checkout.is_dir():
        return checkout
    raise RuntimeError(f"mitsuba_phong: the bundled scenes are missing (neither {installed} nor "
                       f"{checkout}); reinstall the package")


#: The folder of the bundled scenes.
SCENES: pathlib.Path = _folder()


def names() -> list[str]:
    """The bundled scenes' names, sorted."""
    return sorted(path.stem for path in SCENES.glob("*.xml"))


def scene_path(name: str) -> str:
    """The file of the bundled scene ``name`` (``"sphere"`` or
    ``"sphere.xml"``), for ``mi.load_file``."""
    stem = name.removesuffix(".xml")
    path = SCENES / f"{stem}.xml"
    if os.sep in name or "/" in name or not path.is_file():
        raise ValueError(f"mitsuba_phong: '{name}' is not a bundled scene; the bundled scenes "
                         f"are: {', '.join(names())}")
    return str(path)


def resolve(scene: str) -> str:
    """``scene`` if it is a file, else the bundled scene of that name
    (how the command line reads its SCENE argument); ValueError for neither,
    and for a path to something that is no regular file (a folder, a FIFO,
    a device: said what it is)."""
    from .scene.limits import not_a_file

    if os.path.isfile(scene):
        return scene
    if not_a_file(scene):
        raise ValueError(f"scene '{scene}' is {not_a_file(scene)}, not a scene file")
    if os.sep in scene or "/" in scene:
        raise ValueError(f"scene file '{scene}' does not exist")
    try:
        return scene_path(scene)
    except ValueError:
        raise ValueError(f"'{scene}' is neither a scene file nor a bundled scene "
                         f"({', '.join(names())}; see `mitsuba-phong scenes`)") from None


def describe(name: str) -> str:
    """The first sentence of the scene's leading XML comment."""
    text = pathlib.Path(scene_path(name)).read_text(encoding="utf-8")
    comment = re.match(r"\s*<!--(.*?)-->", text, re.S)
    if comment is None:
        return ""
    words = " ".join(comment[1].split())
    sentence = re.match(r"(.*?\.)(\s|$)", words)
    return sentence[1] if sentence else words
