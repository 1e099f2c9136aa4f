"""Test meshes, written as OBJ with per-vertex normals (``vn`` lines).

    python -m mitsuba_phong.meshes scenes/meshes/bumpy_sphere.obj
"""

from __future__ import annotations

import sys

import logging

import numpy as np
import trimesh

# trimesh logs a traceback when scipy is absent, then uses its dense fallback
logging.getLogger("trimesh").setLevel(logging.ERROR)


def bumpy_sphere(subdivisions: int = 4, amplitude: float = 0.04, frequency: int = 9) -> trimesh.Trimesh:
    """A unit icosphere displaced along its normals by fine bumps
    r = 1 + amplitude·sin(f·x)·sin(f·y)·sin(f·z), with smooth vertex normals:
    detail that only a normal-dependent ambient shows."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    p = sphere.vertices
    bumps = np.sin(frequency * p[:, 0]) * np.sin(frequency * p[:, 1]) * np.sin(frequency * p[:, 2])
    mesh = trimesh.Trimesh(p * (1 + amplitude * bumps)[:, None], sphere.faces, process=False)
    mesh.vertex_normals  # computed from the faces and cached for export
    return mesh


def repair_normals(scene) -> dict:
    """Replace zero-length or NaN vertex normals of the scene's meshes (a PLY
    file can carry them; Mitsuba's OBJ loader refuses them) by the area-weighted
    normal of the faces around each vertex, so that every integrator, not only
    `course`, gets a shading frame. Degenerate faces (zero area) weigh nothing.
    Returns {mesh id: number of normals replaced} for the meshes it changed."""
    import mitsuba as mi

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
    text = trimesh.exchange.obj.export_obj(mesh, include_normals=True, include_texture=False,
                                           digits=6, header=None)
    with open(path, "w") as f:
        f.write(text)


if __name__ == "__main__":
    write_obj(bumpy_sphere(), sys.argv[1] if len(sys.argv) > 1 else "bumpy_sphere.obj")
