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


def write_obj(mesh: trimesh.Trimesh, path: str) -> None:
    """Write ``mesh`` as OBJ with its vertex normals."""
    text = trimesh.exchange.obj.export_obj(mesh, include_normals=True, include_texture=False,
                                           digits=6, header=None)
    with open(path, "w") as f:
        f.write(text)


if __name__ == "__main__":
    write_obj(bumpy_sphere(), sys.argv[1] if len(sys.argv) > 1 else "bumpy_sphere.obj")
