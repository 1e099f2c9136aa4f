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
            if faces:
                check_ply_faces(path, data, len(header) + len(b"end_header"))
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


#: PLY property types: their struct letters.
PLY_TYPES = {"char": "b", "int8": "b", "uchar": "B", "uint8": "B", "short": "h", "int16": "h",
             "ushort": "H", "uint16": "H", "int": "i", "int32": "i", "uint": "I", "uint32": "I",
             "float": "f", "float32": "f", "double": "d", "float64": "d"}


def _ply_elements(header: str):
    """The header's format and its elements: (name, count, [(property, type or
    (count type, item type))])."""
    lines = [line.split() for line in header.splitlines()]
    fmt = next((line[1] for line in lines if line[:1] == ["format"] and len(line) > 1), None)
    elements = []
    for line in lines:
        if line[:1] == ["element"] and len(line) == 3 and line[2].isdigit():
            elements.append((line[1], int(line[2]), []))
        elif line[:1] == ["property"] and elements:
            if line[1:2] == ["list"] and len(line) == 5:
                elements[-1][2].append((line[4], (line[2], line[3])))
            elif len(line) == 3:
                elements[-1][2].append((line[2], line[1]))
    return fmt, elements


def check_ply_faces(path: str, data, start: int) -> None:
    """Refuse a PLY file whose faces are not triangles of existing vertices,
    before Mitsuba's loader reads them: an index past the vertices, even far
    past, makes it read beyond its buffer (a SIGSEGV), a negative one makes a
    triangle of garbage. ``data``: the file's bytes, ``start``: where
    ``end_header`` begins."""
    import struct

    fmt, elements = _ply_elements(bytes(data[:start]).decode("ascii"))
    body = data.find(b"\n", start) + 1
    vertices = next((count for name, count, _ in elements if name == "vertex"), 0)

    def refuse(what):
        raise ValueError(f"mesh file '{path}': {what}")

    if fmt == "ascii":
        words = iter(bytes(data[body:]).split())
        for name, count, properties in elements:
            for k in range(count):
                for prop, kind in properties:
                    if isinstance(kind, tuple):
                        n = int(next(words, b"0"))
                        items = [next(words, b"0") for _ in range(n)]
                        if name == "face" and prop in ("vertex_indices", "vertex_index"):
                            _check_face(refuse, k, [int(float(i)) for i in items], vertices)
                    else:
                        next(words, None)
        return
    order = "<" if fmt == "binary_little_endian" else ">"
    offset = body
    try:
        for name, count, properties in elements:
            fixed = all(not isinstance(kind, tuple) for _, kind in properties)
            if fixed:  # a block of records of one size
                offset += count * struct.calcsize(order + "".join(PLY_TYPES[k] for _, k in properties))
                continue
            if name == "face" and len(properties) == 1 and _triangles(data, offset, count, properties[0][1],
                                                                      order, vertices, refuse):
                return  # all triangles, read at once
            for k in range(count):
                for prop, kind in properties:
                    if isinstance(kind, tuple):
                        size_letter, item_letter = PLY_TYPES[kind[0]], PLY_TYPES[kind[1]]
                        (n,) = struct.unpack_from(order + size_letter, data, offset)
                        offset += struct.calcsize(size_letter)
                        items = struct.unpack_from(order + item_letter * n, data, offset)
                        offset += n * struct.calcsize(item_letter)
                        if name == "face" and prop in ("vertex_indices", "vertex_index"):
                            _check_face(refuse, k, items, vertices)
                    else:
                        offset += struct.calcsize(PLY_TYPES[kind])
    except (KeyError, struct.error):  # an unknown type, or the data ends early: Mitsuba's own message
        return


def _triangles(data, offset: int, count: int, kind, order: str, vertices: int, refuse) -> bool:
    """The face block read at once where every face is a triangle (the usual
    case: a million faces in milliseconds); False where one is not (then
    the faces are read one by one, to name the first that is wrong)."""
    size, item = (np.dtype(order + PLY_TYPES[k]) for k in kind)
    record = np.dtype([("n", size), ("i", item, 3)])
    if len(data) - offset < count * record.itemsize:
        return False
    faces = np.frombuffer(bytes(data[offset:offset + count * record.itemsize]), record, count)  # a copy: the
    # file's mapping closes after this
    if not np.all(faces["n"] == 3):
        return False
    bad = np.flatnonzero(np.any((faces["i"] < 0) | (faces["i"] >= vertices), axis=1))
    if bad.size:
        index = next(int(i) for i in faces["i"][bad[0]] if not 0 <= i < vertices)
        refuse(f"face {int(bad[0])} has a vertex index {index}, but only {vertices} vertices "
               f"(indices 0 to {vertices - 1})")
    return True


def _check_face(refuse, k: int, indices, vertices: int) -> None:
    if len(indices) != 3:
        refuse(f"face {k} has {len(indices)} vertices; a PLY mesh's faces must be triangles")
    for index in indices:
        if not 0 <= index < vertices:
            refuse(f"face {k} has a vertex index {index}, but only {vertices} vertices "
                   f"(indices 0 to {vertices - 1})")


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
    An OBJ vertex whose corners carry different normals or UVs (``f 1/1/1
    …`` and ``f 1/2/3 …``: a flat-shaded or UV-seamed model) is split into
    one vertex per distinct (v, vt, vn), as Mitsuba's own OBJ loader does,
    vertices in the file's order; vertices no face uses are dropped.
    Broken files are refused with a ValueError naming the file."""
    import trimesh  # here, not at import: the command line loads no trimesh for a render

    check_mesh_file(path)
    try:
        # maintain_order=False: trimesh's OBJ loader then splits a vertex by its
        # corners' (v, vt, vn), sorted by v; True keeps one normal per 'v' line
        scene = trimesh.load_scene(path, process=False, maintain_order=False)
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


def scene_shapes(scene) -> list:
    """The shapes a ray can hit: the scene's, each ``instance`` replaced by
    the shapes of the shape groups (found through ``mi.traverse``, where a
    group's children are; an instance does not expose its group; only
    looked for where the scene has an instance)."""
    shapes = list(scene.shapes())
    if not any(shape.class_name() == "Instance" for shape in shapes):
        return shapes
    nodes = {}
    for _, _, node, _ in mi.traverse(scene).properties.values():
        if isinstance(node, mi.Shape) and node.class_name() != "Instance":
            nodes.setdefault(id(node), node)
    return [s for s in shapes if s.class_name() != "Instance"] + \
        [node for key, node in nodes.items() if all(id(s) != key for s in shapes)]


def _two_sided(shape) -> bool:
    bsdf = shape.bsdf()
    return bsdf is not None and mi.has_flag(bsdf.flags(), mi.BSDFFlags.BackSide)


def faces_inward(mesh) -> bool:
    """Whether a closed mesh (every edge shared by two faces) shows its
    back side from outside: its volume, with each face oriented to the side
    of its vertex normals (the shading frame's side, which Mitsuba's BSDFs
    and the ``course`` integrator take as the front) or by its winding
    where the mesh has none, is negative (inverted winding)."""
    params = mi.traverse(mesh)
    if "faces" not in params:  # a rectangle, a disk: no face buffer, no inside
        return False
    faces = np.array(params["faces"], np.int64).reshape(-1, 3)
    p = np.array(params["vertex_positions"], np.float64).reshape(-1, 3)
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges[:, 0] * len(p) + edges[:, 1], return_counts=True)  # an edge as one number
    if len(faces) < 4 or not np.all(counts == 2):
        return False  # open (a plane, a wall): it has no inside
    v0, v1, v2 = p[faces[:, 0]], p[faces[:, 1]], p[faces[:, 2]]
    volume = np.einsum("ij,ij->i", v0, np.cross(v1, v2))
    if mesh.has_vertex_normals() and "vertex_normals" in params:
        n = np.array(params["vertex_normals"], np.float64).reshape(-1, 3)
        side = np.einsum("ij,ij->i", np.cross(v1 - v0, v2 - v0), n[faces].sum(axis=1))
        volume = volume * np.where(side < 0, -1.0, 1.0)
    return volume.sum() < 0


def notes(scene) -> list[str]:
    """One line for each shape of ``scene`` that renders other than its
    author may expect, without an error: (1) a closed mesh, or a shape
    with ``flip_normals``, whose front faces inward under a one-sided BSDF,
    which is black from outside (neither shaded nor background) under every
    integrator, ``course``, ``path`` and ``direct`` alike; (2) a mesh
    without UVs under an anisotropic BSDF (``ward``), whose tangent then
    comes from each triangle's own normal under Mitsuba's integrators (a
    faceted highlight), where ``course`` takes it from the shading normal
    and world +z. For the scene loader to print at load time."""
    found = []
    for shape in scene_shapes(scene):
        name, bsdf = shape.id(), shape.bsdf()
        if not _two_sided(shape) and (faces_inward(shape) if shape.is_mesh() else shape.has_flipped_normals()):
            found.append(f"shape '{name}' faces inward (inverted winding or flipped normals) under a "
                         f"one-sided BSDF: it is black from outside; reverse its faces, or wrap its "
                         f"BSDF in 'twosided'")
        if shape.is_mesh() and not shape.has_vertex_texcoords() and bsdf is not None and \
                mi.has_flag(bsdf.flags(), mi.BSDFFlags.Anisotropic):
            found.append(f"mesh '{name}' has no UVs: its anisotropic BSDF's tangent is each "
                         f"triangle's own under 'path' and 'direct' (a faceted highlight); 'course' "
                         f"takes it from the shading normal and world +z")
    return found


def write_obj(mesh: trimesh.Trimesh, path: str) -> None:
    """Write ``mesh`` as OBJ with its vertex normals."""
    import trimesh

    text = trimesh.exchange.obj.export_obj(mesh, include_normals=True, include_texture=False,
                                           digits=6, header=None)
    with open(path, "w") as f:
        f.write(text)


if __name__ == "__main__":
    write_obj(bumpy_sphere(), sys.argv[1] if len(sys.argv) > 1 else "bumpy_sphere.obj")
