"""Meshes into Mitsuba: trimesh meshes (OBJ, PLY, STL, …) as ``mi.Mesh``, with
the file's per-vertex normals where it has them."""

from __future__ import annotations

import logging
import mmap
import os
import re
import struct
import sys

import mitsuba as mi
import numpy as np
import trimesh

logging.getLogger("trimesh").setLevel(logging.ERROR)  # its scipy fallback notice

def mesh_from_trimesh(mesh: trimesh.Trimesh, name: str = "mesh", bsdf=None) -> mi.Mesh:
    """A ``mi.Mesh`` with the positions, faces, vertex normals (normalized) and
    UVs (where the mesh has them) of a trimesh mesh; ``bsdf`` optional."""
    uv = getattr(mesh.visual, "uv", None)
    has_uv = uv is not None and len(uv) == len(mesh.vertices)
    result = mi.Mesh(name, len(mesh.vertices), len(mesh.faces), has_vertex_normals=True,
                     has_vertex_texcoords=has_uv)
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


def file_has_vertex_normals(path: str) -> bool:
    """Whether an OBJ has ``vn`` lines or a PLY has nx/ny/nz vertex properties."""
    extension = os.path.splitext(path)[1].lower()
    with open(path, "rb") as f:
        head = f.read(1 << 20)
    if extension == ".obj":
        return b"\nvn " in b"\n" + head
    if extension == ".ply":
        return b"property float nx" in head.split(b"end_header")[0]
    return False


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
    check_mesh_file(path)
    try:
        mesh = trimesh.load(path, force="mesh", process=False, maintain_order=True)
    except IndexError as error:  # trimesh's OBJ loader indexes the vertices first
        raise ValueError(f"mesh file '{path}' has a face index past its vertices: {error}") from None
    except (ValueError, KeyError, ImportError) as error:
        raise ValueError(f"mesh file '{path}' cannot be read: {error}") from None
    check_faces(mesh.faces, len(mesh.vertices), path)
    if file_has_vertex_normals(path):
        # trimesh.load recomputes normals from the faces: take the file's from
        # its loader, in the file's vertex order
        loader = {".obj": trimesh.exchange.obj.load_obj, ".ply": trimesh.exchange.ply.load_ply}[
            os.path.splitext(path)[1].lower()]
        with open(path, "rb") as f:
            loaded = loader(f, maintain_order=True) if loader is trimesh.exchange.obj.load_obj \
                else loader(f)
        loaded = next(iter(loaded["geometry"].values())) if "geometry" in loaded else loaded
        mesh = trimesh.Trimesh(loaded["vertices"], loaded["faces"], process=False,
                               vertex_normals=loaded["vertex_normals"], visual=mesh.visual)
    else:
        print(f"mitsuba_phong: {path} has no vertex normals; using smooth ones computed from "
              f"its faces", file=sys.stderr)
        # merge the corners that faces share (an STL repeats them), or every
        # vertex would carry its own face's normal
        mesh = trimesh.Trimesh(mesh.vertices, mesh.faces).process(validate=False)
    return mesh_from_trimesh(mesh, name or os.path.splitext(os.path.basename(path))[0], bsdf)
