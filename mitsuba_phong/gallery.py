"""The lecture's figures: ``mitsuba-phong gallery OUT_DIR`` renders each into
an EXR and all into one labelled contact sheet, ``OUT_DIR/gallery.png``.

The two rows on Jerry the Ogre (Keenan Crane's model, public domain; the
bundled scene ``jerry``) take the bundled scene's camera, light and mesh."""

from __future__ import annotations

import os
from xml.etree import ElementTree

import mitsuba as mi
import numpy as np
import trimesh
from tqdm import tqdm

from . import interrupts, io, rendering
from .bundled import scene_path
from .display import SRGB, Display
from .meshes import mesh_from_trimesh
from .models.base import shipped_models
from .scene import SceneFile

GOLD = [1.0, 0.71, 0.29]
#: Non-uniform scale of the ellipsoid figures.
SQUASH = np.diag([1.3, 0.6, 1.0])


def _scene(res, shapes, ambient=True, light=True, shading="pixel"):
    d = {"type": "scene", "integrator": {"type": "course", "shading": shading},
         "camera": {"type": "perspective", "fov": 35,
                    "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0.6, 4.5], target=[0, 0, 0],
                                                               up=[0, 1, 0]),
                    "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                    "sampler": {"type": "independent"}}}
    if ambient:
        d["environment"] = {"type": "hemisphere", "sky": [0.30, 0.36, 0.48], "ground": [0.12, 0.09, 0.06]}
    if light:
        d["light"] = {"type": "point", "position": [3, 4, 5]}
    d.update(shapes)
    return mi.load_dict(d)


def _sphere(**bsdf):
    return {"sphere": {"type": "sphere", "bsdf": dict({
        "type": "course_phong", "diffuse_reflectance": {"type": "rgb", "value": [0.75, 0.22, 0.12]},
        "specular_reflectance": {"type": "rgb", "value": [0.6, 0.6, 0.6]}, "shininess": 32.0}, **bsdf)}}


def _icosphere(name: str, subdivisions: int, M: np.ndarray | None = None, inverse_transpose: bool = True):
    """An icosphere under the linear map ``M`` (default: none), its normals
    transformed by the inverse transpose of M (right) or by M itself (the
    classic mistake)."""
    M = np.eye(3) if M is None else M
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    normal_matrix = np.linalg.inv(M).T if inverse_transpose else M
    normals = sphere.vertices @ normal_matrix.T
    mesh = trimesh.Trimesh(sphere.vertices @ M.T, sphere.faces,
                           vertex_normals=normals / np.linalg.norm(normals, axis=1, keepdims=True),
                           process=False)
    bsdf = mi.load_dict(_sphere()["sphere"]["bsdf"])
    return {name: mesh_from_trimesh(mesh, name, bsdf)}


#: Ambient alone on Jerry: the ambient scene's sky and ground, no point light;
#: constant ambient is their mean (what the two-tone gives a level surface
#: on average), so that the silhouette shows against the background.
JERRY_AMBIENT = {"sky": "0.85, 0.9, 1.0", "ground": "0.15, 0.1, 0.0", "light": "0, 0, 0"}
JERRY_FLAT = dict(JERRY_AMBIENT, sky="0.5, 0.5, 0.5", ground="0.5, 0.5, 0.5")
#: Gold under a dimmer light and ambient than the scene's, so that it stays
#: below 1 (the sRGB previews would clip it) and a white highlight shows.
JERRY_GOLD = {"light": "0.6, 0.6, 0.6", "specular": "1, 1, 1", "sky": "0.22, 0.24, 0.28",
              "ground": "0.07, 0.05, 0.03"}


def jerry_scene(res: int, colour: list | str | None = GOLD, ambient_samples: int = 0, aovs: str = "",
                raw: bool = False, **defines):
    """The bundled scene ``jerry`` (loaded by :class:`SceneFile`) with
    ``defines`` (its -D values). ``colour`` replaces the colour map: an RGB
    (default: the lecture's gold), or an image file read as a bitmap texture
    (``raw``: its values as they are, not sRGB-decoded); None keeps the map.
    ``ambient_samples`` > 0: that many ambient-occlusion rays, ``aovs``: the
    course integrator's extra channels."""
    scene = SceneFile("jerry", {"res": res, **defines})
    if colour is not None:
        bsdf = scene.root.find(".//shape[@id='jerry']/bsdf")
        texture = bsdf.find("texture[@name='diffuse_reflectance']")
        if isinstance(colour, str):
            texture.find("string[@name='filename']").set("value", os.path.abspath(colour))
            ElementTree.SubElement(texture, "boolean", name="raw", value=str(raw).lower())
        else:
            bsdf.remove(texture)
            ElementTree.SubElement(bsdf, "rgb", name="diffuse_reflectance", value=", ".join(map(str, colour)))
    if ambient_samples:
        scene.set_integrator_property("integer", "ambient_samples", ambient_samples)
    if aovs:
        scene.set_integrator_property("string", "aovs", aovs)
    return scene.load()


def jerry_figures(res: int):
    """(title, file stem, scene) of the lecture's steps on Jerry: constant
    against two-tone ambient (grey: 0.8), + diffuse, + the highlight on gold,
    plastic against metal, exponents 4, 16, 64, and textured by its colour
    map. The
    highlight figures keep the stems of the sphere figures they replaced
    (``gold_metal``, ``shininess_4``, …)."""
    grey = [0.8, 0.8, 0.8]
    yield "Jerry by Keenan Crane: constant ambient", "jerry_ambient_flat", lambda: jerry_scene(res, grey, **JERRY_FLAT)
    yield "Jerry: two-tone ambient", "jerry_ambient_two_tone", lambda: jerry_scene(res, grey, **JERRY_AMBIENT)
    yield "Jerry: + diffuse (gold)", "jerry_diffuse", lambda: jerry_scene(res, **dict(JERRY_GOLD, specular="0, 0, 0"))
    for mode in ("plastic", "metal"):
        yield f"Jerry: + {mode} highlight", f"gold_{mode}", lambda mode=mode: jerry_scene(
            res, mode=mode, **JERRY_GOLD)
    for s in (4, 16, 64):
        yield f"Jerry: shininess {s}", f"shininess_{s}", lambda s=s: jerry_scene(res, shininess=s, **JERRY_GOLD)
    yield "Jerry: textured", "jerry_textured", lambda: jerry_scene(res, None)


def inputs() -> list[str]:
    """The files the figures read (the bundled scenes and their meshes and textures)."""
    return [path for name in ("ambient", "sphere", "jerry") for path in SceneFile(name).inputs]


def figures(res: int):
    """(title, file stem, scene) for each figure, built lazily, in rows of
    :data:`COLUMNS`: flat against two-tone ambient on the bumpy sphere; the
    lecture's steps on Jerry (:func:`jerry_figures`: ambient, diffuse, the
    two highlight colours, the exponent, the colour map); the normalization
    of the highlight; normals and where the model is evaluated; every shipped
    shading model on the default scene."""
    ambient = scene_path("ambient")
    yield "flat ambient", "ambient_flat", lambda: SceneFile(
        ambient, {"res": res, "ground": "0.85, 0.9, 1.0"}).load()
    yield "two-tone ambient", "ambient_two_tone", lambda: SceneFile(ambient, {"res": res}).load()
    yield from jerry_figures(res)
    for norm in ("course", "energy"):
        yield f"{norm} normalization, s = 64", f"normalization_{norm}", lambda norm=norm: _scene(
            res, _sphere(normalization=norm, shininess=64.0))
    yield "normals by the world matrix (wrong)", "ellipsoid_wrong", lambda: _scene(
        res, _icosphere("ellipsoid", 5, SQUASH, inverse_transpose=False))
    yield "normals by the inverse transpose", "ellipsoid_right", lambda: _scene(
        res, _icosphere("ellipsoid", 5, SQUASH))
    # 80 triangles: coarse enough for per-vertex lighting to lose the highlight
    for title, shading in (("flat", "flat"), ("Gouraud", "vertex"), ("Phong", "pixel")):
        yield f"{title} shading, 80 triangles", f"shading_{shading}", lambda shading=shading: _scene(
            res, _icosphere("coarse_sphere", 1), shading=shading)
    for name in shipped_models():
        yield f"model {name}", f"model_{name}", lambda name=name: SceneFile(
            "sphere", {"res": res}, model=name).load()


#: Figures in a row of the contact sheet.
COLUMNS = 5


def gallery(out_dir: str, res: int = 256, spp: int = 16, progress: bool = True,
            display: Display = SRGB) -> list[str]:
    """Render every figure to OUT_DIR/STEM.exr (and .png) and the contact sheet
    OUT_DIR/gallery.png, the PNGs by ``display``; returns the paths written."""
    written, images, titles = [], [], []
    # with: an error or Ctrl-C ends the progress bar's line before the message
    with tqdm(list(figures(res)), desc="gallery", unit="figure", disable=not progress) as bar:
        for title, stem, make in bar:
            interrupts.check()  # a safe point: between figures
            image = rendering.render(make(), spp=spp)
            written += io.write_images(image, os.path.join(out_dir, f"{stem}.exr"), display=display)
            images.append(io.for_sheet(image))
            titles.append(title)
    sheet = os.path.join(out_dir, "gallery.png")
    io.contact_sheet(images, sheet, titles, columns=COLUMNS, display=display)
    return written + [sheet]
