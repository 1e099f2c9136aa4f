"""Writes the corpus's meshes and its environment map (run once; the files
are committed): an icosphere as PLY (binary, normals and UVs), as OBJ without
normals or UVs, and as Mitsuba's .serialized (version 4, one shape); a cube
as OBJ with a normal and UVs per face corner (flat shading); a 16×8
environment map as EXR.

    python tests/corpus/make_meshes.py
"""

import pathlib
import struct
import zlib

import numpy as np
import trimesh

HERE = pathlib.Path(__file__).parent / "meshes"


def icosphere():
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    p = np.asarray(mesh.vertices, np.float32)
    n = p / np.linalg.norm(p, axis=1, keepdims=True)
    uv = np.stack([0.5 + np.arctan2(n[:, 0], n[:, 2]) / (2 * np.pi), 0.5 + np.arcsin(n[:, 1]) / np.pi], 1)
    return p, n.astype(np.float32), uv.astype(np.float32), np.asarray(mesh.faces, np.uint32)


def write_ply(path, p, n, uv, faces):
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(p)}\n"
              + "".join(f"property float {c}\n" for c in ("x", "y", "z", "nx", "ny", "nz", "u", "v"))
              + f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    vertices = np.hstack([p, n, uv]).astype("<f4").tobytes()
    rows = b"".join(struct.pack("<B3i", 3, *map(int, f)) for f in faces)
    path.write_bytes(header.encode() + vertices + rows)


def write_serialized(path, name, p, n, uv, faces):
    """Mitsuba's .serialized, version 4: a 16-bit header and version, then one
    zlib stream (flags, name, counts, positions, normals, UVs, indices), then
    the table of each shape's offset and the shape count."""
    flags = 0x0001 | 0x0002 | 0x1000  # vertex normals, UVs, single-precision floats
    body = (struct.pack("<I", flags) + name.encode() + b"\0" + struct.pack("<QQ", len(p), len(faces))
            + p.astype("<f4").tobytes() + n.astype("<f4").tobytes() + uv.astype("<f4").tobytes()
            + faces.astype("<u4").tobytes())
    data = struct.pack("<HH", 0x041C, 4) + zlib.compress(body)
    path.write_bytes(data + struct.pack("<QI", 0, 1))


def write_bare_obj(path, p, faces):
    path.write_text("# an icosphere: positions and faces only\n"
                    + "".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in p)
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))


def write_flat_cube(path):
    lines = ["# a unit cube, flat: one normal per face, UVs per corner\n"]
    corners = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    lines += [f"v {x} {y} {z}\n" for x, y, z in corners]
    lines += ["vt 0 0\n", "vt 1 0\n", "vt 1 1\n", "vt 0 1\n"]
    faces = []
    for axis in range(3):
        for sign in (-1, 1):
            normal = [0, 0, 0]
            normal[axis] = sign
            lines.append(f"vn {normal[0]} {normal[1]} {normal[2]}\n")
            quad = [i for i, c in enumerate(corners) if c[axis] == sign]
            a, b, d, c = quad  # the two others' order: (0, 0), (0, 1), (1, 0), (1, 1)
            ring = [a, b, c, d]
            centre = np.mean([corners[i] for i in ring], axis=0)
            e1, e2 = np.subtract(corners[ring[1]], centre), np.subtract(corners[ring[2]], centre)
            if np.dot(np.cross(e1, e2), normal) < 0:  # counter-clockwise seen from outside
                ring = ring[::-1]
            faces.append((ring, len(faces) + 1))
    for ring, k in faces:
        (a, b, c, d) = [i + 1 for i in ring]
        lines.append(f"f {a}/1/{k} {b}/2/{k} {c}/3/{k}\n")
        lines.append(f"f {a}/1/{k} {c}/3/{k} {d}/4/{k}\n")
    path.write_text("".join(lines))


def write_envmap(path):
    import OpenEXR

    height, width = 8, 16
    theta = (np.arange(height) + 0.5) / height * np.pi
    sky = np.clip(np.cos(theta), 0, 1)[:, None] * np.array([0.3, 0.4, 0.6]) + 0.1
    rgb = np.repeat(sky[:, None, :], width, axis=1).astype(np.float32)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"RGB": rgb}) as exr:
        exr.write(str(path))


if __name__ == "__main__":
    HERE.mkdir(exist_ok=True)
    p, n, uv, faces = icosphere()
    write_ply(HERE / "ico.ply", p, n, uv, faces)
    write_serialized(HERE / "ico.serialized", "ico", p, n, uv, faces)
    write_bare_obj(HERE / "ico_bare.obj", p, faces)
    write_flat_cube(HERE / "cube_flat.obj")
    write_envmap(HERE / "sky.exr")
