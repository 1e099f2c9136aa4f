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
    assert {"sphere", "plane", "shininess", "metal_vs_plastic", "ambient", "jerry"} <= names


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


def test04_default_scene_at_pixel_centres_is_the_closed_form(mi):
    """scenes/sphere.xml through the rasterizer-parity sensor equals the float64
    course model at the pixel centres (the values the README states)."""
    from mitsuba_phong.rendering import render

    import reference as ref

    res, eye = 48, np.array([0.0, 0.6, 4.5])
    scene = mi.load_file(str(SCENES / "sphere.xml"), res=str(res))
    image = np.array(render(scene, pixel_centers=True), dtype=np.float64)
    o, d = ref.pixel_centre_rays(eye, [0, 0, 0], [0, 1, 0], 35, res, res)
    _, hit, p, N, _ = ref.intersect_sphere(o, d, [0, 0, 0], 1.0)
    material = ref.Material(tex=np.array([0.75, 0.22, 0.12]), spec=np.full(3, 0.6), shininess=32)
    expected = ref.shade(p, N, eye, material, [([3, 4, 5], [1, 1, 1])],
                         sky=[0.30, 0.36, 0.48], ground=[0.12, 0.09, 0.06])
    mask = hit & ~ref.silhouette_band(hit)
    # float32 geometry and x^32: well inside the pixel tests' 5e-5 (test_course.py)
    assert np.abs(image - expected)[mask].max() <= 5e-5


def test05_pixel_centres_of_a_crop_window(mi):
    """With a film crop, the pixel-centre render is that block of the full one."""
    from mitsuba_phong.rendering import render

    def scene(crop):
        film = {"type": "hdrfilm", "width": 32, "height": 24}
        if crop:
            film.update(crop_offset_x=8, crop_offset_y=4, crop_width=12, crop_height=10)
        return mi.load_dict({"type": "scene", "integrator": {"type": "course"},
                             "sensor": {"type": "perspective", "film": film,
                                        "to_world": mi.ScalarTransform4f().look_at(
                                            origin=[0, 0, 4], target=[0, 0, 0], up=[0, 1, 0])},
                             "env": {"type": "hemisphere"}, "sphere": {"type": "sphere"}})

    full = np.array(render(scene(False), pixel_centers=True))
    block = np.array(render(scene(True), pixel_centers=True))
    assert block.shape == (10, 12, 3)
    np.testing.assert_allclose(block, full[4:14, 8:20], atol=1e-6)
