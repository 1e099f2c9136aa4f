"""Make the bundled Jerry files from the lecture's originals: the mesh as
binary PLY and the colour map as JPEG.

    .venv/bin/python scripts/jerry_mesh.py [/work/shared/data/jerry]   # writes scenes/meshes/jerry.*

The PLY holds every vertex of bs_rest.obj, numbered as Mitsuba's OBJ loader
numbers them (by first use in the faces), with its
position, normal and texture coordinate as float32 (what Mitsuba's OBJ
loader keeps of the 6-digit text: nothing is quantized further), v stored as
1 − v (Mitsuba's OBJ loader flips v, its PLY loader does not), and the
triangles' indices as uint16 (19,985 vertices fit). The colour map is
resized to SIZE² (Lanczos) and written as JPEG at QUALITY;
tests/test_jerry.py and docs/ambient_occlusion.md say what both cost the image.
"""

import pathlib
import sys

import numpy as np
from PIL import Image

ROOT = pathlib.Path(__file__).resolve().parent.parent
MESHES = ROOT / "scenes" / "meshes"
SOURCE = ROOT.parent / "shared" / "data" / "jerry"
SIZE, QUALITY = 1024, 90


def read_obj(path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(positions, normals, uvs as float32 in the file's order, faces as
    0-based int64) of an OBJ whose faces index v, vt and vn alike (v/t/n with
    t = n = v), as bs_rest.obj's do; ValueError for any other."""
    v, vn, vt, f = [], [], [], []
    for line in open(path, encoding="ascii"):
        kind, *rest = line.split() or [""]
        if kind == "v":
            v.append(rest[:3])
        elif kind == "vn":
            vn.append(rest[:3])
        elif kind == "vt":
            vt.append(rest[:2])
        elif kind == "f":
            corners = [c.split("/") for c in rest]
            if len(corners) != 3 or any(len(set(c)) != 1 for c in corners):
                raise ValueError(f"{path}: a face that is no triangle with v = vt = vn: {line.strip()}")
            f.append([c[0] for c in corners])
    return (np.array(v, np.float32), np.array(vn, np.float32), np.array(vt, np.float32),
            np.array(f, np.int64) - 1)


def write_ply(path, positions, normals, uvs, faces) -> None:
    """Binary little-endian PLY: float32 x y z nx ny nz u v (v flipped, as
    Mitsuba's OBJ loader flips it: 1 − v in float32) and uint16 triangles."""
    if len(positions) > 65536:
        raise ValueError("uint16 indices hold at most 65,536 vertices")
    names = ["x", "y", "z", "nx", "ny", "nz", "u", "v"]
    vertex = np.empty(len(positions), [(n, "<f4") for n in names])
    for name, column in zip(names, [*positions.T, *normals.T, uvs[:, 0], np.float32(1) - uvs[:, 1]]):
        vertex[name] = column
    face = np.empty(len(faces), [("n", "u1"), ("i", "<u2", 3)])
    face["n"], face["i"] = 3, faces
    header = ("ply\nformat binary_little_endian 1.0\n"
              "comment Jerry the Ogre by Keenan Crane (public domain): bs_rest.obj\n"
              f"element vertex {len(vertex)}\n" + "".join(f"property float {n}\n" for n in names)
              + f"element face {len(face)}\nproperty list uchar ushort vertex_indices\nend_header\n")
    with open(path, "wb") as out:
        out.write(header.encode("ascii") + vertex.tobytes() + face.tobytes())


def first_use_order(positions, normals, uvs, faces):
    """The vertices renumbered in the order the faces first use them, as
    Mitsuba's OBJ loader numbers them: the PLY then loads into exactly the
    buffers the OBJ does, and the same triangles in the same order give
    Embree the same input (with the file's order, renders differed at
    silhouettes and texture seams by up to 0.014)."""
    order, first = np.unique(faces.ravel(), return_index=True)
    old = order[np.argsort(first)]  # old index of each new vertex
    new = np.empty(len(positions), np.int64)
    new[old] = np.arange(len(old))
    if len(old) != len(positions):
        raise ValueError(f"{len(positions) - len(old)} vertices are in no face")
    return positions[old], normals[old], uvs[old], new[faces]


def main():
    source = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else SOURCE
    write_ply(MESHES / "jerry.ply", *first_use_order(*read_obj(source / "bs_rest.obj")))
    image = Image.open(source / "diffuse.png").convert("RGB")
    if image.size != (SIZE, SIZE):
        image = image.resize((SIZE, SIZE), Image.LANCZOS)
    image.save(MESHES / "jerry_diffuse.jpg", quality=QUALITY, optimize=True)
    for name in ("jerry.ply", "jerry_diffuse.jpg"):
        print(MESHES / name, (MESHES / name).stat().st_size, "bytes")


if __name__ == "__main__":
    main()
