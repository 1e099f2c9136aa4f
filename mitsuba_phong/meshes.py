"""Meshes: mesh files into Mitsuba (trimesh meshes, OBJ, PLY, STL, …, as
``mi.Mesh`` with the file's per-vertex normals where it has them), broken
files and meshes refused, broken normals repaired, and the test meshes,
written as OBJ with per-vertex normals (``vn`` lines):

    python -m mitsuba_phong.meshes scenes/meshes/bumpy_sphere.obj
"""

from __future__ import annotations

import contextlib
import logging
import mmap
import os
import re
import struct
import sys
from typing import TYPE_CHECKING

import mitsuba as mi
import numpy as np

if TYPE_CHECKING:
    import trimesh


@contextlib.contextmanager
def _quiet_trimesh():
    """trimesh's log at ERROR and above only, for the calls inside. Without
    scipy, each time trimesh computes vertex normals it logs a warning with a
    full traceback ("unable to use sparse matrix, falling back!") and then
    computes the same normals with a loop: noise for the lab's users. Only
    around those calls, so that a program that imports this module keeps
    trimesh's log as it set it up (another thread's trimesh warnings are
    held back too while a call here runs)."""
    logger = logging.getLogger("trimesh")
    level = logger.level
    logger.setLevel(max(level, logging.ERROR))
    try:
        yield
    finally:
        logger.setLevel(level)


def mesh_from_trimesh(mesh: trimesh.Trimesh, name: str = "mesh", bsdf=None) -> mi.Mesh:
    """A ``mi.Mesh`` with the positions, faces, vertex normals (normalized) and
    UVs (where the mesh has them) of a trimesh mesh; ``bsdf`` optional."""
    uv = getattr(mesh.visual, "uv", None)
    has_uv = uv is not None and len(uv) == len(mesh.vertices)
    result = mi.Mesh(name, len(mesh.vertices), len(mesh.faces), has_vertex_normals=True,
                     has_vertex_texcoords=has_uv)
    with _quiet_trimesh():  # computed from the faces where the mesh has none
        normals = np.asarray(mesh.vertex_normals, dtype=np.float64)
    normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    params = mi.traverse(result)
    params["vertex_positions"] = mi.Float(np.asarray(mesh.vertices, np.float32).ravel())
    params["vertex_normals"] = mi.Float(normals.astype(np.float32).ravel())
    params["faces"] = mi.UInt32(np.asarray(mesh.faces, np.uint32).ravel())
    if has_uv:
        params["vertex_texcoords"] = mi.Float(np.asarray(uv, np.float32).ravel())
    params.update()
    if bsdf is not None:
        result.set_bsdf(bsdf)
    return result


def check_mesh_file(path: str) -> None:
    """Refuse an empty OBJ, PLY or STL file, one that is not of its type, or
    one without faces, before a loader reads it: Mitsuba's fail on them with
    "Could not map … to memory", "jit_var_fma … incompatible sizes" or a
    utf-8 decode error, trimesh's with an IndexError or an empty mesh."""
    extension = os.path.splitext(path)[1].lower()
    size = os.path.getsize(path)
    if extension not in (".obj", ".ply", ".stl"):
        return
    if size == 0:
        raise ValueError(f"mesh file '{path}' is empty")
    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
        if extension == ".obj":
            if b"\0" in data[:1 << 16]:
                raise ValueError(f"mesh file '{path}' is not an OBJ file: it is not text")
            faces = re.search(rb"^[ \t]*f[ \t]", data, re.M) is not None
        elif extension == ".ply":
            header = data[:data.find(b"end_header")] if data[:3] == b"ply" else b""
            if not header or not header.isascii():
                raise ValueError(f"mesh file '{path}' is not a PLY file: it has no "
                                 f"'ply … end_header' header")
            count = re.search(rb"^element[ \t]+face[ \t]+(\d+)", header, re.M)
            faces = count is not None and int(count[1]) > 0
        else:  # binary STL: 80-byte header, triangle count, 50 bytes a triangle
            count = struct.unpack("<I", data[80:84])[0] if size >= 84 else -1
            if 84 + 50 * count == size:
                faces = count > 0
            elif data[:5].lower() == b"solid":
                faces = re.search(rb"\bfacet\b", data) is not None
            else:
                raise ValueError(f"mesh file '{path}' is not an STL file: neither ASCII "
                                 f"('solid …') nor binary of its triangle count")
    if not faces:
        raise ValueError(f"mesh file '{path}' has no faces")


def check_faces(faces, vertex_count: int, name: str) -> None:
    """Refuse a mesh without faces or with a face index past its vertices
    (Mitsuba's PLY loader reads such an index from beyond its buffer)."""
    faces = np.asarray(faces)
    if faces.size == 0:
        raise ValueError(f"mesh '{name}' has no faces")
    if faces.max() >= vertex_count:
        raise ValueError(f"mesh '{name}' has a face index {int(faces.max())}, but only "
                         f"{vertex_count} vertices (indices 0 to {vertex_count - 1})")


def load_mesh(path: str, bsdf=None, name: str | None = None) -> mi.Mesh:
    """Load a mesh file through trimesh (OBJ, PLY, STL, …) as a ``mi.Mesh``.
    The file's vertex normals are used where it has them; otherwise smooth
    (area-weighted) normals are computed, and a message on stderr says so.
    Broken files are refused with a ValueError naming the file."""
    import trimesh  # here, not at import: the command line loads no trimesh for a render

    check_mesh_file(path)
    try:
        scene = trimesh.load_scene(path, process=False, maintain_order=True)
    except IndexError as error:  # trimesh's OBJ loader indexes the vertices first
        raise ValueError(f"mesh file '{path}' has a face index past its vertices: {error}") from None
    except (ValueError, KeyError, ImportError) as error:
        raise ValueError(f"mesh file '{path}' cannot be read: {error}") from None
    # Each instance in place, as Scene.to_mesh() places it, but copied with its
    # cache: trimesh's loaders cache the normals they read (OBJ 'vn' lines, PLY
    # nx/ny/nz properties of any type), which to_mesh() (and concatenating a
    # single mesh) would drop
    parts = [scene.geometry[key].copy(include_cache=True).apply_transform(transform)
             for transform, key in map(scene.graph.get, scene.graph.nodes_geometry)
             if isinstance(scene.geometry[key], trimesh.Trimesh)]
    mesh = parts[0] if len(parts) == 1 else trimesh.util.concatenate(parts)
    check_faces(mesh.faces, len(mesh.vertices), path)
    if not all("vertex_normals" in part._cache for part in parts):
        print(f"mitsuba_phong: {path} has no vertex normals; using smooth ones computed from "
              f"its faces", file=sys.stderr)
        # merge the corners that faces share (an STL repeats them), or every
        # vertex would carry its own face's normal
        mesh = trimesh.Trimesh(mesh.vertices, mesh.faces).process(validate=False)
    return mesh_from_trimesh(mesh, name or os.path.splitext(os.path.basename(path))[0], bsdf)


def bumpy_sphere(subdivisions: int = 4, amplitude: float = 0.04, frequency: int = 9) -> trimesh.Trimesh:
    """A unit icosphere displaced along its normals by fine bumps
    r = 1 + amplitude·sin(f·x)·sin(f·y)·sin(f·z), with smooth vertex normals:
    detail that only a normal-dependent ambient shows."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    p = sphere.vertices
    bumps = np.sin(frequency * p[:, 0]) * np.sin(frequency * p[:, 1]) * np.sin(frequency * p[:, 2])
    mesh = trimesh.Trimesh(p * (1 + amplitude * bumps)[:, None], sphere.faces, process=False)
    with _quiet_trimesh():
        _ = mesh.vertex_normals  # computed from the faces and cached for export
    return mesh


def repair_normals(scene) -> dict:
    """Replace zero-length or NaN vertex normals of the scene's meshes (a PLY
    file can carry them; Mitsuba's OBJ loader refuses them) by the area-weighted
    normal of the faces around each vertex, so that every integrator, not only
    `course`, gets a shading frame. Degenerate faces (zero area) weigh nothing.
    Returns {mesh id: number of normals replaced} for the meshes it changed."""
    repaired = {}
    for shape in scene.shapes():
        if not (shape.is_mesh() and shape.has_vertex_normals()):
            continue
        params = mi.traverse(shape)
        if "vertex_normals" not in params:  # e.g. a rectangle: no normal buffer
            continue
        normals = np.array(params["vertex_normals"], dtype=np.float64).reshape(-1, 3)
        length = np.linalg.norm(np.nan_to_num(normals, nan=0.0), axis=1)
        broken = ~np.all(np.isfinite(normals), axis=1) | (length < 1e-12)
        if not broken.any():
            continue
        positions = np.array(params["vertex_positions"], dtype=np.float64).reshape(-1, 3)
        faces = np.array(params["faces"]).reshape(-1, 3)
        v0, v1, v2 = (positions[faces[:, k]] for k in range(3))
        face_normals = np.cross(v1 - v0, v2 - v0)  # length: twice the area
        around = np.zeros_like(normals)
        for k in range(3):
            np.add.at(around, faces[:, k], face_normals)
        norm = np.linalg.norm(around, axis=1, keepdims=True)
        # a vertex of degenerate faces only is never hit: any unit vector will do
        around = np.where(norm > 0, around / np.where(norm > 0, norm, 1), [0.0, 0.0, 1.0])
        normals[broken] = around[broken]
        params["vertex_normals"] = mi.Float(normals.astype(np.float32).ravel())
        params.update()
        repaired[shape.id()] = int(broken.sum())
    return repaired


def write_obj(mesh: trimesh.Trimesh, path: str) -> None:
    """Write ``mesh`` as OBJ with its vertex normals."""
    import trimesh

    text = trimesh.exchange.obj.export_obj(mesh, include_normals=True, include_texture=False,
                                           digits=6, header=None)
    with open(path, "w") as f:
        f.write(text)


if __name__ == "__main__":
    write_obj(bumpy_sphere(), sys.argv[1] if len(sys.argv) > 1 else "bumpy_sphere.obj")
