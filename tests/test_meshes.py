"""Meshes: the file's normals arrive, missing ones are computed, refinement converges."""

import pathlib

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


def test02_missing_normals_are_computed_with_a_message(mi, tmp_path, capsys):
    import trimesh

    from mitsuba_phong.meshes import load_mesh

    sphere = trimesh.creation.icosphere(subdivisions=2)
    path = tmp_path / "sphere.stl"
    sphere.export(str(path))
    mesh = load_mesh(str(path))
    assert "has no vertex normals; using smooth ones" in capsys.readouterr().err
    params = mi.traverse(mesh)
    positions = np.array(params["vertex_positions"]).reshape(-1, 3)
    normals = np.array(params["vertex_normals"]).reshape(-1, 3)
    # smooth normals of an icosphere point (nearly) outwards, not along faces
    radial = positions / np.linalg.norm(positions, axis=1, keepdims=True)
    assert np.min(np.sum(normals * radial, axis=1)) > 0.99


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
    ("range.ply", "has a face index 9, but only 3 vertices (indices 0 to 2)"),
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
