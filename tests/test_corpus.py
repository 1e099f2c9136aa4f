"""Scenes in the styles users bring (tests/corpus/, issue 25 §2): Mitsuba's
documentation style (a shared include, a named reference, `<path>`, a
.serialized mesh, an envmap), the Cornell box (spectra, named references, a
twosided wall, a nested area light), instances, a hand-written scene with no
integrator, an exporter's scene (matrices, ids, principled, PLY), Mitsuba's
`aov` and `direct` integrators, lights the course does not model, every
reconstruction filter and every sampler.

For each: the lab renders it as Mitsuba renders it (same samples: the same
image up to the order of float additions); every shipped model on it
renders a finite image or is refused in one line naming what is not
supported. The corpus is the lab's own (tests/corpus/make_meshes.py writes
its meshes)."""

import pathlib
import subprocess
import sys

import numpy as np
import pytest

CORPUS = pathlib.Path(__file__).parent / "corpus"
SCENES = sorted(p.name for p in CORPUS.glob("*.xml"))
MODELS = ["course_phong", "cool_warm", "oren_nayar", "toon", "ward"]
#: What the lab refuses, and the words of its one line.
REFUSED = {"course_spot.xml": "course: emitter 'spot' of type SpotLight is not supported",
           # a nested emitter has no id: named by its shape (before: emitter '')
           "course_area_light.xml": "course: the emitter of shape 'shape_1' of type AreaLight is not supported"}
RENDERED = [name for name in SCENES if name not in REFUSED]
FILTERS = ["box", "tent", "gaussian", "mitchell", "catmullrom", "lanczos"]
SAMPLERS = ["independent", "stratified", "multijitter", "orthogonal", "ldsampler"]
SEED = 3


def lab_render(mi, name, model=None, box=False, **defines):
    """The lab's image of a corpus scene: loaded by the scene layer, rendered
    by rendering.render (what `mitsuba-phong render` does); its errors as the
    one line the command line prints (a ValueError). ``box``: every filter a
    box (each pixel then a mean of its own samples)."""
    from mitsuba_phong import rendering
    from mitsuba_phong.cli.errors import CLIError, plugin_errors
    from mitsuba_phong.scene import SceneFile

    try:
        with plugin_errors():
            file = SceneFile(str(CORPUS / name), defines, model=model)
            for rfilter in file.root.iter("rfilter") if box else ():
                rfilter.attrib, rfilter[:] = {"type": "box"}, []
            return np.array(rendering.render(file.load(), seed=SEED))
    except CLIError as error:
        raise ValueError(str(error)) from None


def mitsuba_render(mi, name, seed, **defines):
    """Plain Mitsuba's image: mi.load_file and mi.render (its path tracer
    where the scene names no integrator, as the lab renders it)."""
    scene = mi.load_file(str(CORPUS / name), **defines)
    integrator = None if scene.integrator() is not None else mi.load_dict({"type": "path"})
    return np.array(mi.render(scene, integrator=integrator, seed=seed))


def assert_as_mitsuba(mi, name, **defines):
    """The lab's image equals Mitsuba's for the same samples up to the order
    of float additions (a filter wider than a pixel adds a pixel's samples
    in an order that depends on the threads: ~1 ulp). The bound is 5% of the
    Monte Carlo noise σ (RMS of two seeds' difference / √2), so any change to
    the scene (a lost colour, another BSDF, a light) is caught, plus float32
    rounding of the largest value; it shows the image is not black."""
    ours = lab_render(mi, name, **defines)
    theirs = mitsuba_render(mi, name, SEED, **defines)
    other = mitsuba_render(mi, name, SEED + 1, **defines)
    assert ours.shape == theirs.shape and np.isfinite(ours).all()
    sigma = np.sqrt(np.mean((theirs - other) ** 2) / 2)
    rms = np.sqrt(np.mean((ours - theirs) ** 2))
    assert rms <= 0.05 * sigma + 1e-6 * (1 + np.abs(theirs).max()), (name, rms, sigma)
    assert theirs[..., :3].mean() > 0, f"{name} renders black: not a test of anything"


@pytest.mark.parametrize("name", RENDERED)
def test01_each_scene_renders_as_mitsuba_renders_it(mi, name):
    assert_as_mitsuba(mi, name)


@pytest.mark.parametrize("name", list(REFUSED))
def test02_what_the_lab_cannot_render_is_one_line_naming_it(mi, name):
    with pytest.raises(ValueError) as refused:
        lab_render(mi, name)
    assert REFUSED[name] in str(refused.value) and "\n" not in str(refused.value)


def check_model(mi, name, model):
    """``model`` on every BSDF of the scene: a finite image, not negative in
    its colour, or the scene's refusal. With box filters: a negative-lobed
    filter makes negative pixels of any light (Mitsuba's own images of
    these scenes go to −0.1), a box filter only from negative light."""
    if name in REFUSED:
        with pytest.raises(ValueError, match=REFUSED[name]):
            lab_render(mi, name, model=model, box=True)
        return
    image = lab_render(mi, name, model=model, box=True)
    assert np.isfinite(image).all() and image[..., :3].min() >= 0, (name, model)
    assert image[..., :3].mean() > 0, (name, model)


#: The default run: each scene with one model, every model on two scenes
#: (the whole product in test04, under -m slow).
PAIRS = [(name, MODELS[k % len(MODELS)]) for k, name in enumerate(SCENES)]


@pytest.mark.parametrize("name,model", PAIRS)
def test03_a_model_on_each_scene(mi, name, model):
    check_model(mi, name, model)


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("name", SCENES)
def test04_every_model_on_every_scene(mi, name, model):
    check_model(mi, name, model)


@pytest.mark.parametrize("rfilter", FILTERS)
def test05_every_reconstruction_filter(mi, rfilter):
    """The negative-lobed ones (mitchell, catmullrom, lanczos) too."""
    assert_as_mitsuba(mi, "filters_and_samplers.xml", rfilter=rfilter)


@pytest.mark.parametrize("sampler", SAMPLERS)
def test06_every_sampler(mi, sampler):
    assert_as_mitsuba(mi, "filters_and_samplers.xml", sampler=sampler)


def test07_the_serialized_mesh_is_its_ply_twin(mi):
    """make_meshes.py writes one icosphere as PLY and as .serialized: Mitsuba
    reads the same vertices from both (the corpus's .serialized is real)."""
    ply = mi.load_dict({"type": "ply", "filename": str(CORPUS / "meshes" / "ico.ply")})
    serialized = mi.load_dict({"type": "serialized", "filename": str(CORPUS / "meshes" / "ico.serialized")})
    for key in ("vertex_positions", "vertex_normals", "vertex_texcoords", "faces"):
        np.testing.assert_array_equal(np.array(mi.traverse(ply)[key]), np.array(mi.traverse(serialized)[key]))


def test08_the_command_line_on_the_cornell_box_with_a_model(tmp_path):
    """`--model course_phong` on the Cornell box: exit 0, the image written,
    and the note that its diffuse walls gain a highlight; the spot light
    under `course`: exit 1 and one line."""
    run = [sys.executable, "-m", "mitsuba_phong", "render"]
    result = subprocess.run([*run, CORPUS / "cornell_box.xml", "--model", "course_phong", "-o",
                             tmp_path / "box.exr"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert ("4 diffuse BSDFs ('white', the one in 'red', 'green', the one in 'shape_0') gain the model's white "
            "highlight") in result.stderr, result.stderr
    assert (tmp_path / "box.exr").exists()
    result = subprocess.run([*run, CORPUS / "course_spot.xml", "-o", tmp_path / "spot.exr"],
                            capture_output=True, text=True, timeout=300)
    lines = [line for line in result.stderr.splitlines() if line.startswith("mitsuba-phong")]
    assert result.returncode == 1 and len(lines) == 1 and REFUSED["course_spot.xml"] in lines[0], result.stderr
