"""The bundled Jerry (Keenan Crane's Jerry the Ogre, public domain):
scenes/jerry.xml, its PLY mesh and JPEG colour map, what they are against the
lecture's OBJ (../shared/data/jerry/, skipped where absent), the gallery's
constant-against-two-tone figures, and the ambient-occlusion comparison of
docs/ambient_occlusion.py (slow)."""

import fnmatch
import pathlib
import subprocess
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).parent.parent
MESHES = ROOT / "scenes" / "meshes"
SHARED = ROOT.parent / "shared" / "data" / "jerry"
OBJ = SHARED / "bs_rest.obj"
needs_obj = pytest.mark.skipif(not OBJ.is_file(), reason=f"{OBJ} is absent (the lecture's shared data)")
#: float32's unit roundoff: round to nearest is within this much, relative
U = 2.0 ** -24


def obj_text(path):
    """(v, vn, vt as float64 — the text's own values —, faces 0-based) of an
    OBJ whose faces are v/vt/vn triples, read here without Mitsuba or the
    converter (scripts/jerry_mesh.py)."""
    rows = {"v": [], "vn": [], "vt": [], "f": []}
    for line in open(path, encoding="ascii"):
        kind, _, rest = line.partition(" ")
        if kind in rows:
            rows[kind].append(rest)
    v, vn = (np.array(" ".join(rows[k]).split(), float).reshape(-1, 3) for k in ("v", "vn"))
    vt = np.array(" ".join(rows["vt"]).split(), float).reshape(-1, 2)
    corners = np.array(" ".join(rows["f"]).replace("/", " ").split(), np.int64).reshape(-1, 3, 3) - 1
    assert (corners == corners[:, :, :1]).all()  # v = vt = vn in every corner
    return v, vn, vt, corners[:, :, 0]


def buffers(mi, kind, path):
    params = mi.traverse(mi.load_dict({"type": kind, "filename": str(path)}))
    return {key: np.array(params[f"vertex_{key}"] if key != "faces" else params[key]).reshape(-1, n)
            for key, n in (("positions", 3), ("normals", 3), ("texcoords", 2), ("faces", 3))}


def test01_bundled_mesh_and_map(mi):
    """The lecture's counts, unit normals, uvs inside the map, a 1024² map, and
    the sizes that keep the package small (JERRY.md's table)."""
    mesh = buffers(mi, "ply", MESHES / "jerry.ply")
    assert len(mesh["positions"]) == 19_985 and len(mesh["faces"]) == 39_856
    assert len(mesh["normals"]) == len(mesh["texcoords"]) == 19_985
    # normalized in float32: a few roundings of 1 (|n|² sums three squares)
    np.testing.assert_allclose(np.linalg.norm(mesh["normals"].astype(float), axis=1), 1.0, atol=8 * U)
    assert mesh["texcoords"].min() >= 0.0 and mesh["texcoords"].max() <= 1.0
    assert tuple(mi.Bitmap(str(MESHES / "jerry_diffuse.jpg")).size()) == (1024, 1024)
    # the budgets of the issue: the PLY is its float32 data and uint16 indices
    # (19,985·32 + 39,856·7 bytes and a header), the map a JPEG of about 100 kB
    assert (MESHES / "jerry.ply").stat().st_size < 19_985 * 32 + 39_856 * 7 + 1000
    assert (MESHES / "jerry_diffuse.jpg").stat().st_size < 150_000


@needs_obj
def test02_bundled_mesh_is_the_lectures_obj(mi):
    """Same vertex count, and every position, normal and uv the OBJ's text
    rounded once to float32 (nothing quantized beyond that); the same
    triangles in the same order, the vertices renumbered."""
    v, vn, vt, faces = obj_text(OBJ)
    mesh = {k: a.astype(float) if k != "faces" else a for k, a in buffers(mi, "ply", MESHES / "jerry.ply").items()}
    assert len(mesh["positions"]) == len(v) and len(mesh["faces"]) == len(faces)
    # the renumbering, from corresponding corners, must be one-to-one and consistent
    new = np.full(len(v), -1)
    new[faces.ravel()] = mesh["faces"].ravel()
    assert np.array_equal(new[faces], mesh["faces"]) and len(np.unique(new)) == len(v)
    # float32 rounding to nearest: within U relative
    assert np.all(np.abs(mesh["positions"][new] - v) <= U * np.abs(v))
    # normals: rounded, then normalized by Mitsuba in float32 (the text's are
    # unit to 8e-7): within a few roundings of the unit vector
    unit = vn / np.linalg.norm(vn, axis=1, keepdims=True)
    assert np.abs(mesh["normals"][new] - unit).max() <= 4 * U
    # u rounded once (|u| <= 1: half an ulp <= U/2 absolute); v stored as
    # float32(1 - float32(v)), as Mitsuba's OBJ loader flips it: two roundings
    assert np.abs(mesh["texcoords"][new, 0] - vt[:, 0]).max() <= U / 2
    assert np.abs(mesh["texcoords"][new, 1] - (1 - vt[:, 1])).max() <= U


@needs_obj
def test03_ply_renders_as_the_obj(mi):
    """Mitsuba loads the PLY and the OBJ into the same buffers, bit for bit,
    and the textured scene renders alike from either."""
    from mitsuba_phong.rendering import render
    from mitsuba_phong.scene import SceneFile

    ply, obj = buffers(mi, "ply", MESHES / "jerry.ply"), buffers(mi, "obj", OBJ)
    for key in ply:
        assert np.array_equal(ply[key], obj[key]), key

    def image(mesh):
        scene = SceneFile("jerry", {"res": 40, "spp": 2})
        if mesh is not None:
            shape = scene.root.find(".//shape[@id='jerry']")
            shape.set("type", "obj")
            shape.find("string[@name='filename']").set("value", str(mesh))
        return np.array(render(scene.load(), seed=3))

    # The same rays through the same triangles: equal in most runs. On a
    # loaded machine 3 of about 40 OBJ renders (512², 16 spp) differed from
    # the PLY's, each time alike: 3.5% of the values by more than 1e-6, at
    # most 0.019, 5e-6 on average (cause not found; PLY against PLY never
    # differed). A wrong uv flip or normal moves most values by 1e-2 or more.
    difference = np.abs(image(OBJ) - image(None))
    assert difference.mean() <= 1e-4 and np.mean(difference > 1e-6) <= 0.05


def test04_constant_ambient_loses_the_detail_two_tone_keeps(mi):
    """The gallery's first Jerry figures at the pixel centres: under constant
    ambient every covered pixel is tex·ambient = 0.8·0.5 and the background
    0.5, nothing else; under the two-tone ambient the covered pixels span
    most of the range between ground and sky."""
    from mitsuba_phong import gallery
    from mitsuba_phong.rendering import render

    grey = [0.8, 0.8, 0.8]
    flat = np.array(render(gallery.jerry_scene(48, grey, **gallery.JERRY_FLAT), pixel_centers=True))
    jerry = np.abs(flat - 0.4) <= 4 * U  # float32 products of 0.8 and 0.5
    assert np.all(jerry | (np.abs(flat - 0.5) <= 4 * U))
    covered = jerry.all(axis=2)
    assert covered.mean() > 0.2  # Jerry fills a good part of the frame
    two_tone = np.array(render(gallery.jerry_scene(48, grey, **gallery.JERRY_AMBIENT), pixel_centers=True))
    values = two_tone[covered].mean(axis=1)
    sky, ground = (np.mean([float(c) for c in gallery.JERRY_AMBIENT[k].split(",")]) for k in ("sky", "ground"))
    # normals from well below the horizon (chin, under the nose: N·y < -0.5)
    # to well above (brow, head: N·y > 0.5) give at least half the range
    # 0.8·(sky − ground); measured: 0.94 of it, std 0.13, at 48²
    assert values.max() - values.min() >= 0.5 * 0.8 * (sky - ground)
    assert values.std() > 0.05


def test05_bundled_listed_described_and_rendered(tmp_path):
    """`mitsuba-phong scenes` lists it with its description's first sentence,
    and `mitsuba-phong render jerry` writes the EXR and its preview."""
    from mitsuba_phong import bundled

    assert "jerry" in bundled.names() and "Jerry the Ogre" in bundled.describe("jerry")
    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "render", "jerry", "-D", "res=16", "-D",
                             "spp=1", "-o", str(tmp_path / "j.exr")], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "j.exr").stat().st_size > 0 and (tmp_path / "j.png").is_file()


def test06_package_data_ships_the_mesh_files():
    """Every file under scenes/meshes/ matches a package-data pattern of
    pyproject.toml (the wheel maps scenes/ into mitsuba_phong/scenes/), the
    scripts that made them aside."""
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    patterns = config["tool"]["setuptools"]["package-data"]["mitsuba_phong.scenes.meshes"]
    for path in MESHES.iterdir():
        assert any(fnmatch.fnmatch(path.name, p) for p in patterns), path.name


@pytest.mark.slow
@pytest.mark.skipif(not (SHARED / "ao_rest.png").is_file(), reason="the author's baked AO map is absent")
def test07_lab_occlusion_is_close_to_the_baked_map(mi, monkeypatch):
    """docs/ambient_occlusion.py's comparison at a smaller size: the lab's
    cosine-weighted rays against the author's map. At 320², 1024 rays it
    measured correlation 0.993 and a mean difference of +0.022; at 96², 256
    rays the rays' noise (about 0.016 RMS) lowers the correlation a little:
    0.98 and ±0.05 hold with margin, while the map read as sRGB (correlation
    0.93, mean difference +0.11) fails both."""
    sys.path.insert(0, str(ROOT / "docs"))
    import ambient_occlusion

    monkeypatch.setattr(ambient_occlusion, "JERRY_RES", 96)
    monkeypatch.setattr(ambient_occlusion, "JERRY_RAYS", 256)
    monkeypatch.setattr(ambient_occlusion, "JERRY_DATA", SHARED)
    _, panels = ambient_occlusion.jerry(mi)
    (_, lab, covered), (_, baked, _) = panels[:2]
    assert np.corrcoef(lab[covered], baked[covered])[0, 1] > 0.98
    assert abs((lab - baked)[covered].mean()) < 0.05
