"""Every scene in scenes/ loads and renders, finite; the mesh keeps its normals."""

import pathlib

import numpy as np
import pytest

SCENES = pathlib.Path(__file__).parent.parent / "scenes"


@pytest.mark.parametrize("path", sorted(SCENES.glob("*.xml")), ids=lambda p: p.stem)
def test01_scene_renders_finite(mi, path):
    scene = mi.load_file(str(path), spp="1", res="32")
    image = np.array(mi.render(scene))
    assert image.shape[0] == 32 and image.shape[2] == 3
    assert np.all(np.isfinite(image))
    assert image.max() > 0.05  # something is lit


def test02_expected_scenes_exist():
    names = {p.stem for p in SCENES.glob("*.xml")}
    assert {"sphere", "plane", "shininess", "metal_vs_plastic", "ambient"} <= names


def test03_ambient_mesh_uses_its_vertex_normals(mi):
    """The OBJ's vn lines reach Mitsuba (renormalized), not recomputed normals."""
    obj = SCENES / "meshes" / "bumpy_sphere.obj"
    lines = obj.read_text().splitlines()
    vn = np.array([l.split()[1:] for l in lines if l.startswith("vn ")], float)
    v = np.array([l.split()[1:] for l in lines if l.startswith("v ")], float)
    mesh = mi.load_dict({"type": "obj", "filename": str(obj)})
    params = mi.traverse(mesh)
    normals = np.array(params["vertex_normals"]).reshape(-1, 3)
    positions = np.array(params["vertex_positions"]).reshape(-1, 3)
    assert len(normals) == len(vn) == len(v)
    # Mitsuba may reorder vertices: match them by position
    order = np.lexsort(v.T)
    order_mi = np.lexsort(positions.T)
    np.testing.assert_allclose(positions[order_mi], v[order], atol=1e-6)
    expected = vn[order] / np.linalg.norm(vn[order], axis=1, keepdims=True)
    np.testing.assert_allclose(normals[order_mi], expected, atol=1e-6)
