"""Meshes: the file's normals arrive, missing ones are computed, refinement converges."""

import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

import helpers as h
import reference as ref

SCENES = pathlib.Path(__file__).parent.parent / "scenes"


def test01_obj_vertex_normals_are_the_files(mi):
    from mitsuba_phong.meshes import load_mesh

    path = SCENES / "meshes" / "bumpy_sphere.obj"
    lines = path.read_text().splitlines()
    vn = np.array([l.split()[1:] for l in lines if l.startswith("vn ")], float)
    mesh = load_mesh(str(path))
    normals = np.array(mi.traverse(mesh)["vertex_normals"]).reshape(-1, 3)
    # process=False keeps the file's vertex order; normals renormalized
    np.testing.assert_allclose(normals, vn / np.linalg.norm(vn, axis=1, keepdims=True), atol=1e-6)


def write_ply(path, vertices, faces, normals=None, fmt="ascii", kind="double"):
    """A PLY file of ``vertices`` (and ``normals``) as properties of type
    ``kind``, written without trimesh (whose exporter writes float only)."""
    names = ["x", "y", "z"] + (["nx", "ny", "nz"] if normals is not None else [])
    header = "".join(["ply\n", f"format {fmt} 1.0\n", f"element vertex {len(vertices)}\n",
                      *(f"property {kind} {n}\n" for n in names), f"element face {len(faces)}\n",
                      "property list uchar int vertex_indices\nend_header\n"])
    columns = np.hstack([vertices] + ([normals] if normals is not None else []))
    if fmt == "ascii":
        body = "".join(" ".join(map(repr, map(float, row))) + "\n" for row in columns)
        body += "".join("3 " + " ".join(map(str, face)) + "\n" for face in faces)
        path.write_bytes((header + body).encode())
        return
    order = {"binary_little_endian": "<", "binary_big_endian": ">"}[fmt]
    width = {"double": "f8", "float64": "f8", "float": "f4", "float32": "f4"}[kind]
    face_rows = np.zeros(len(faces), dtype=[("n", "u1"), ("i", f"{order}i4", 3)])
    face_rows["n"], face_rows["i"] = 3, faces
    path.write_bytes(header.encode() + columns.astype(order + width).tobytes() + face_rows.tobytes())


def random_normals(count, seed=1):
    """Unit vectors in random directions: unlike any normals computed from faces."""
    normals = np.random.default_rng(seed).normal(size=(count, 3))
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def loaded_normals(mi, mesh):
    return np.array(mi.traverse(mesh)["vertex_normals"]).reshape(-1, 3)


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply"])
def test02_missing_normals_are_computed_with_a_message(mi, tmp_path, capsys, suffix):
    import trimesh

    from mitsuba_phong.meshes import load_mesh

    sphere = trimesh.creation.icosphere(subdivisions=2)
    path = tmp_path / f"sphere{suffix}"
    if suffix == ".stl":
        sphere.export(str(path))
    elif suffix == ".obj":  # positions and faces only
        path.write_text("".join(f"v {x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in sphere.vertices)
                        + "".join(f"f {a} {b} {c}\n" for a, b, c in sphere.faces + 1))
    else:
        write_ply(path, sphere.vertices, sphere.faces)
    mesh = load_mesh(str(path))
    assert "has no vertex normals; using smooth ones" in capsys.readouterr().err
    params = mi.traverse(mesh)
    positions = np.array(params["vertex_positions"]).reshape(-1, 3)
    normals = loaded_normals(mi, mesh)
    # smooth normals of an icosphere point (nearly) outwards, not along faces
    radial = positions / np.linalg.norm(positions, axis=1, keepdims=True)
    assert np.min(np.sum(normals * radial, axis=1)) > 0.99


def test05_normals_anywhere_in_a_large_obj_are_the_files(mi, tmp_path, capsys):
    """A 5.8 MB OBJ whose 'vn' lines come last, after 4.5 MB of 'v' and 'f'
    lines: its normals (random directions, far from the faces' normals) are
    the ones loaded, as written (6 decimals) and renormalized."""
    import trimesh

    from mitsuba_phong.meshes import load_mesh

    sphere = trimesh.creation.icosphere(subdivisions=6)  # 40,962 vertices
    normals = np.round(random_normals(len(sphere.vertices)), 6)
    head = ("".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in sphere.vertices)
            + "".join(f"f {a}//{a} {b}//{b} {c}//{c}\n" for a, b, c in sphere.faces + 1))
    path = tmp_path / "large.obj"
    path.write_text(head + "".join(f"vn {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in normals))
    assert len(head) > 1 << 20 and path.stat().st_size > 5 << 20  # past the old 1 MiB sniff
    loaded = loaded_normals(mi, load_mesh(str(path)))
    assert "has no vertex normals" not in capsys.readouterr().err
    np.testing.assert_allclose(loaded, normals / np.linalg.norm(normals, axis=1, keepdims=True),
                               atol=1e-6)
    # the file's normals are not what the faces give (the sphere's radial directions)
    assert np.mean(np.sum(loaded * sphere.vertices, axis=1)) < 0.1


@pytest.mark.parametrize("fmt, kind", [("ascii", "double"), ("binary_little_endian", "double"),
                                       ("binary_big_endian", "float64"),
                                       ("binary_little_endian", "float32")])
def test06_ply_normals_of_any_type_are_the_files(mi, tmp_path, capsys, fmt, kind):
    """nx, ny, nz of any PLY type and encoding: the file's (random) normals,
    exact up to float32 when the file's are float64."""
    import trimesh

    from mitsuba_phong.meshes import load_mesh

    sphere = trimesh.creation.icosphere(subdivisions=2)
    normals = random_normals(len(sphere.vertices))
    path = tmp_path / "sphere.ply"
    write_ply(path, sphere.vertices, sphere.faces, normals, fmt, kind)
    loaded = loaded_normals(mi, load_mesh(str(path)))
    assert "has no vertex normals" not in capsys.readouterr().err
    np.testing.assert_allclose(loaded, normals, atol=1e-7)


def test07_trimeshs_log_is_left_as_the_program_set_it():
    """Importing every module and loading a mesh leave the 'trimesh' logger
    (level, handlers) and the root logger as they were."""
    mesh = str(SCENES / "meshes" / "bumpy_sphere.obj")
    code = f"""
import logging, pkgutil, importlib, trimesh
state = lambda: [(l.level, list(l.handlers), l.disabled) for l in
                 (logging.getLogger("trimesh"), logging.getLogger())]
before = state()
import mitsuba_phong
mitsuba_phong.init()
for module in pkgutil.walk_packages(mitsuba_phong.__path__, "mitsuba_phong."):
    if not module.name.endswith("__main__"):
        importlib.import_module(module.name)
from mitsuba_phong.meshes import load_mesh
load_mesh({mesh!r})
print(state() == before)
"""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120)
    assert result.stdout.strip() == "True", result.stderr


def test03_a_refined_mesh_sphere_converges_to_the_analytic_one(mi):
    """Icospheres with 1…4 subdivisions, rendered at the pixel centres, come
    closer to the closed form of the analytic sphere at every level."""
    import trimesh

    from mitsuba_phong.meshes import mesh_from_trimesh
    from mitsuba_phong.rendering import render

    o, d = h.rays()
    _, hit, p, N, _ = ref.intersect_sphere(o, d, [0, 0, 0], 1.0)
    mask = hit & ~ref.silhouette_band(hit)
    material = ref.Material(tex=np.array([0.7, 0.35, 0.2]), spec=np.array([0.9, 0.8, 0.7]))
    expected = ref.shade(p, N, h.EYE, material, [h.LIGHT], h.SKY, h.GROUND)
    bsdf = mi.load_dict({"type": "course_phong", "diffuse_reflectance": h.rgb([0.7, 0.35, 0.2]),
                         "specular_reflectance": h.rgb([0.9, 0.8, 0.7])})
    errors = []
    for level in range(1, 5):
        sphere = trimesh.creation.icosphere(subdivisions=level)
        mesh = mesh_from_trimesh(trimesh.Trimesh(sphere.vertices, sphere.faces,
                                                 vertex_normals=sphere.vertices, process=False),
                                 bsdf=bsdf)
        scene_dict = h.scene(mi, [])
        scene_dict["mesh"] = mesh
        image = np.array(render(mi.load_dict(scene_dict), pixel_centers=True), dtype=np.float64)
        errors.append(np.abs(image - expected)[mask].mean())
    assert all(a > b for a, b in zip(errors, errors[1:])), errors
    assert errors[-1] < 0.1 * errors[0]


@pytest.mark.parametrize("name, fragment", [
    ("empty.obj", "is empty"), ("empty.ply", "is empty"), ("empty.stl", "is empty"),
    ("binary.obj", "is not an OBJ file: it is not text"),
    ("binary.ply", "is not a PLY file: it has no 'ply … end_header' header"),
    ("binary.stl", "is not an STL file"),
    ("nofaces.obj", "has no faces"), ("nofaces.ply", "has no faces"), ("nofaces.stl", "has no faces"),
    ("range.obj", "has a face index past its vertices"),
    ("range.ply", "face 0 has a vertex index 9, but only 3 vertices (indices 0 to 2)"),
    ("truncated.ply", "cannot be read: PLY is unexpected length"),
])
def test04_broken_mesh_files_are_refused_by_name(mi, tmp_path, name, fragment):
    """Empty, garbage, faceless files and face indices out of range: a
    ValueError naming the file (trimesh: IndexError, utf-8 errors, empty meshes)."""
    from mitsuba_phong.meshes import load_mesh

    path = tmp_path / name
    path.write_bytes(h.BROKEN_MESHES[name])
    with pytest.raises(ValueError) as error:
        load_mesh(str(path))
    assert name in str(error.value) and fragment in str(error.value)
    assert "\n" not in str(error.value)


@pytest.mark.parametrize("fmt", ["ascii", "binary_little_endian", "binary_big_endian"])
@pytest.mark.parametrize("index, message", [
    (3, "face 1 has a vertex index 3, but only 3 vertices (indices 0 to 2)"),
    (2 ** 31 - 1, "face 1 has a vertex index 2147483647, but only 3 vertices"),  # Mitsuba's loader: SIGSEGV
    (-1, "face 1 has a vertex index -1, but only 3 vertices"),  # Mitsuba: a triangle of garbage, exit 0
])
def test08_ply_faces_are_checked_before_mitsuba_reads_them(mi, tmp_path, fmt, index, message):
    """Every face of a PLY file, ASCII or binary, is a triangle of existing
    vertices, checked before Mitsuba's loader runs: an index far past the
    vertices no longer crashes the process, a negative one no longer renders."""
    import struct

    from mitsuba_phong.meshes import check_mesh_file

    path = tmp_path / "m.ply"
    header = (f"ply\nformat {fmt} 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
              f"element face 2\nproperty list uchar int vertex_indices\nend_header\n")
    vertices, faces = [0, 0, 0, 1, 0, 0, 0, 1, 0], [[0, 1, 2], [0, 1, index]]
    if fmt == "ascii":
        body = " ".join(map(str, vertices)) + "\n" + "\n".join("3 " + " ".join(map(str, f)) for f in faces) + "\n"
        path.write_text(header + body)
    else:
        order = "<" if fmt == "binary_little_endian" else ">"
        body = struct.pack(order + "9f", *vertices) + b"".join(struct.pack(order + "B3i", 3, *f) for f in faces)
        path.write_bytes(header.encode() + body)
    with pytest.raises(ValueError, match=f"m.ply': {re.escape(message)}"):
        check_mesh_file(str(path))


def dr_width(value):
    return len(np.array(value))


def corners(mi, mesh):
    """(faces × 3 corners × (position, normal, uv)) of a ``mi.Mesh``."""
    params = mi.traverse(mesh)
    faces = np.array(params["faces"]).reshape(-1, 3)
    columns = [np.array(params[key]).reshape(-1, n) for key, n in
               (("vertex_positions", 3), ("vertex_normals", 3), ("vertex_texcoords", 2))
               if key in params and dr_width(params[key])]
    return np.concatenate(columns, axis=1)[faces]


#: A cube of 8 positions, flat shaded (one 'vn' per face), its corners with
#: UVs that differ per face too: a vertex of the file is 3 vertices of a
#: renderer (24 in all), as a Suzanne with 507 'v' lines is 1,966.
FLAT_CUBE = ("".join(f"v {x} {y} {z}\n" for x in (-1, 1) for y in (-1, 1) for z in (-1, 1))
             + "vn -1 0 0\nvn 1 0 0\nvn 0 -1 0\nvn 0 1 0\nvn 0 0 -1\nvn 0 0 1\n"
             + "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
             # each face: 4 corners (x-, x+, y-, y+, z-, z+), as two triangles
             + "".join(f"f {a}/1/{n} {b}/2/{n} {c}/3/{n}\nf {a}/1/{n} {c}/3/{n} {d}/4/{n}\n"
                       for n, (a, b, c, d) in enumerate(
                           [(1, 2, 4, 3), (5, 7, 8, 6), (1, 5, 6, 2), (3, 4, 8, 7),
                            (1, 3, 7, 5), (2, 6, 8, 4)], start=1)))


@pytest.mark.parametrize("uv", [False, True], ids=["normals", "normals and uv"])
def test09_obj_corners_with_their_own_normals_are_split_as_mitsubas_loader(mi, tmp_path, uv):
    """A flat-shaded OBJ (each corner its face's 'vn'; with UVs, each corner its
    'vt' too) loads as Mitsuba's own OBJ loader reads it: the same number of
    vertices (24, not the file's 8) and, face by face, the same corner
    positions and normals (float32 from the same decimals: equal), so that
    the model renders faceted from Python as through <shape type="obj">."""
    from mitsuba_phong.meshes import load_mesh

    text = FLAT_CUBE if uv else re.sub(r"/\d+/", "//", FLAT_CUBE)
    path = tmp_path / "flat_cube.obj"
    path.write_text(text)
    ours = load_mesh(str(path))
    theirs = mi.load_dict({"type": "obj", "filename": str(path)})
    assert ours.vertex_count() == theirs.vertex_count() == 24
    assert ours.face_count() == theirs.face_count() == 12
    mine, mitsubas = corners(mi, ours)[..., :6], corners(mi, theirs)[..., :6]
    np.testing.assert_array_equal(mine, mitsubas)
    # flat: the three corners of every face have its normal, the face's own
    face_normals = np.cross(mine[:, 1, :3] - mine[:, 0, :3], mine[:, 2, :3] - mine[:, 0, :3])
    face_normals /= np.linalg.norm(face_normals, axis=1, keepdims=True)
    np.testing.assert_allclose(mine[..., 3:], np.repeat(face_normals[:, None], 3, axis=1), atol=1e-7)
