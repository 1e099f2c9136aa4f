"""Sweeps: one loaded scene, many parameter values, one compiled kernel."""

import os
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

import helpers as h

SCENES = pathlib.Path(__file__).parent.parent / "scenes"


def test01_sweep_equals_separate_renders(mi):
    """Each frame equals a render with that value set by traverse/update, and
    the scene keeps its own value afterwards."""
    from mitsuba_phong.sweep import sweep

    scene = mi.load_file(str(SCENES / "shininess.xml"), res="24", width="48")
    params = mi.traverse(scene)
    keys = [k for k in params.keys() if k.endswith(".shininess")]
    assert len(keys) == 3
    before = [params[k][0] for k in keys]
    values = [1.0, 8.0, 300.0]
    frames = [(v, np.array(image)) for v, image in sweep(scene, "shininess", values, spp=2, seed=5)]
    assert [params[k][0] for k in keys] == before
    for value, image in frames:
        for k in keys:
            params[k] = value
        params.update()
        expected = np.array(mi.render(scene, spp=2, seed=5))
        np.testing.assert_allclose(image, expected, rtol=1e-6, atol=1e-7)
    assert not np.allclose(frames[0][1], frames[2][1])


def test02_one_kernel_for_the_whole_sweep(mi, monkeypatch):
    """Every frame runs the same render kernel (its hash does not change), and
    the integrator's Python code is not traced per frame: dr.freeze replays
    the recording (it records on its first calls, here at most 3 of 8)."""
    import drjit as dr

    from mitsuba_phong.plugins import course
    from mitsuba_phong.sweep import sweep

    traced = []
    sample = course.CourseIntegrator.sample
    monkeypatch.setattr(course.CourseIntegrator, "sample",
                        lambda self, *a, **k: traced.append(1) or sample(self, *a, **k))
    scene = mi.load_file(str(SCENES / "sphere.xml"), res="32", spp="1")
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()
        hashes = []
        for _, image in sweep(scene, "shininess", [2.0, 20.0, 200.0, 2000.0, 3.0, 30.0, 300.0, 1.0]):
            dr.eval(image)
            history = dr.kernel_history()
            biggest = max(history, key=lambda k: k.get("operation_count", 0))
            hashes.append(biggest["hash"])
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert len(set(hashes)) == 1
    assert len(traced) <= 3, len(traced)


def test03_unknown_parameter_is_named(mi):
    from mitsuba_phong.sweep import sweep

    scene = mi.load_file(str(SCENES / "sphere.xml"), res="8", spp="1")
    with pytest.raises(ValueError, match="sweep: the scene has no parameter 'gloss'"):
        next(sweep(scene, "gloss", [1.0]))


def test04_cli_writes_frames_and_a_contact_sheet(mi, tmp_path):
    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "sweep", str(SCENES / "sphere.xml"),
                             "--param", "shininess", "--values", "2,32", "-D", "res=16", "-o", str(tmp_path)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert sorted(os.listdir(tmp_path)) == ["sphere_shininess_2.exr", "sphere_shininess_2.png",
                                            "sphere_shininess_32.exr", "sphere_shininess_32.png",
                                            "sphere_shininess_sheet.png"]
    a, b = (np.array(mi.Bitmap(str(tmp_path / f"sphere_shininess_{v}.exr"))) for v in (2, 32))
    assert a.shape == (16, 16, 3) and not np.array_equal(a, b)


@pytest.mark.parametrize("args, message", [
    (["--param", "gloss", "--values", "1"], "sweep: the scene has no parameter 'gloss'"),
    (["--param", "shininess", "--values", "1,x"], "--values expects comma-separated numbers (or "
                                                   "space-separated vectors), got '1,x'"),
    (["--param", "shininess", "--values", "1,nan"], "sweep: course_phong: 'shininess' must be a finite number >= 0 and <= 1e+06, got nan"),
    (["--param", "shininess", "--values", "2,-1"], "sweep: course_phong: 'shininess' must be a finite number >= 0 and <= 1e+06, got -1"),
    (["--param", "shininess", "--values", "1,1.0"], "--values must be distinct and non-empty"),
])
def test05_cli_errors(tmp_path, args, message):
    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "sweep", str(SCENES / "sphere.xml"),
                             *args, "-D", "res=8", "-o", str(tmp_path)], capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 1
    lines = h.said(result.stderr)
    assert len(lines) == 1 and message in lines[0], result.stderr


@pytest.fixture
def traced(monkeypatch):
    """How often the course integrator's Python ``sample`` ran (traced)."""
    from mitsuba_phong.plugins import course

    calls = []
    sample = course.CourseIntegrator.sample
    monkeypatch.setattr(course.CourseIntegrator, "sample",
                        lambda self, *a, **k: calls.append(1) or sample(self, *a, **k))
    return calls


def render_kernel(dr, image):
    """The hash of the biggest kernel run since the last call (the render's)."""
    dr.eval(image)
    return max(dr.kernel_history(), key=lambda k: k.get("operation_count", 0))["hash"]


@pytest.mark.parametrize("name, values, structures", [
    ("light.position", [[3.0, 4.0, 5.0], [-3.0, 4.0, 5.0], [0.0, 1.0, 4.0], [1.0, 2.0, 6.0]], 1),
    ("sphere.bsdf.diffuse_reflectance.value", [[0.9, 0.1, 0.1], [0.1, 0.9, 0.1], [0.0, 0.0, 0.0],
                                               [0.2, 0.3, 0.4]], 1),
    ("camera.to_world", "camera", 1),
    # crosses black: the highlight stays in the kernel, one recording
    ("specular_reflectance.value", [0.5, 0.0, 0.2, 0.0, 0.8, 0.0, 0.3, 0.0, 0.6], 1),
])
def test06_sweeps_of_colours_positions_cameras(mi, traced, name, values, structures):
    """Every parameter type sweeps frozen: the integrator is traced at most
    twice per structure (drjit records a scene's frozen render on its first
    two calls) and not at all for the last frames, and every frame is bitwise
    equal to a plain render with that value set by traverse/update, by the
    same render kernel; except that a black specular colour's plain render
    has a kernel without the highlight, while the sweep's black frames keep
    it (one kernel for the whole sweep): the same pixels, bit for bit."""
    import drjit as dr

    from mitsuba_phong.sweep import sweep

    scene = mi.load_file(str(SCENES / "sphere.xml"), res="16", spp="2")
    params = mi.traverse(scene)
    if values == "camera":
        values = [mi.ScalarTransform4f().look_at(origin=[x, 0.6, 4.5], target=[0, 0, 0], up=[0, 1, 0])
                  for x in (0.0, 1.5, -1.0, 0.5)]
    keys = [k for k in params.keys() if k == name or k.endswith("." + name)]
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()
        frames, counts = [], []
        for value, image in sweep(scene, name, values, seed=3):
            frames.append((value, np.array(image), render_kernel(dr, image)))
            counts.append(len(traced))
        assert counts[-1] <= 2 * structures and counts[-3] == counts[-1], counts
        plain_kernels = []
        for value, image, kernel in frames:
            for k in keys:
                params[k] = type(params[k])(value)
            params.update()
            expected = mi.render(scene, spp=2, seed=3)
            plain_kernels.append(render_kernel(dr, expected))
            black = name.startswith("specular") and value == 0.0
            assert (plain_kernels[-1] != kernel) == black
            h.assert_same_pixels(scene, 2, image, expected)
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    distinct = {str(value) for value in values}
    assert len({image.tobytes() for _, image, _ in frames}) == len(distinct)
    assert len({kernel for _, _, kernel in frames}) == 1
    # a plain render of black has its own kernel, without the highlight
    assert len(set(plain_kernels)) == (2 if name.startswith("specular") else 1)


@pytest.mark.parametrize("model, name, values", [
    ("toon", "threshold", [0.99, 0.9, 0.8, 0.6, 0.4, 0.2]),
    ("oren_nayar", "roughness", [0.0, 0.3, 0.6, 0.9, 1.2, 1.5]),
])
def test07_model_parameter_sweeps_frozen(mi, monkeypatch, model, name, values):
    """A shading model's declared parameter sweeps frozen: one render kernel
    (hash) for every frame, the integrator traced at most 3 times, every
    frame different and equal to a render with that value set by
    traverse/update."""
    import drjit as dr

    from mitsuba_phong.plugins import course
    from mitsuba_phong.sweep import sweep


    traced = []
    sample = course.CourseIntegrator.sample
    monkeypatch.setattr(course.CourseIntegrator, "sample",
                        lambda self, *a, **k: traced.append(1) or sample(self, *a, **k))
    bsdf = {"type": "shading_model", "model": model, "diffuse_reflectance": h.rgb([0.8, 0.6, 0.4])}
    scene = mi.load_dict(h.scene(mi, [{"type": "sphere", "bsdf": bsdf}], lights=[([3.0, 2.0, 4.0],
                                  [20.0, 20.0, 20.0])], width=24, height=24))
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()
        hashes, frames = [], []
        for _, image in sweep(scene, name, values):
            dr.eval(image)
            history = dr.kernel_history()
            hashes.append(max(history, key=lambda k: k.get("operation_count", 0))["hash"])
            frames.append(np.array(image))
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert len(set(hashes)) == 1, hashes
    assert len(traced) <= 3, len(traced)
    assert len({frame.tobytes() for frame in frames}) == len(values)
    params = mi.traverse(scene)
    key = f"shape0.bsdf.{name}"
    params[key] = values[-1]
    params.update()
    np.testing.assert_allclose(frames[-1], np.array(mi.render(scene)), rtol=1e-6, atol=1e-7)


def test08_progress_ends_at_n_of_n(tmp_path):
    """The command's progress bar ends at 3/3 (it stopped at 2/3)."""
    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "sweep", str(SCENES / "sphere.xml"),
                             "--param", "shininess", "--values", "1,2,3", "-D", "res=8", "-o",
                             str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    # the bar's last state (tqdm redraws with \r on a terminal, a line each
    # elsewhere; how many states it shows before depends on the machine's speed)
    last = [part for part in re.split(r"[\r\n]", result.stderr) if part.strip()][-1]
    assert "3/3" in last, result.stderr


@pytest.mark.parametrize("command", [
    ["sweep", str(SCENES / "sphere.xml"), "--param", "shininess", "--values", "1,8", "-D", "res=8",
     "-o", "{out}"],
    ["render", str(SCENES / "sphere_on_plane.xml"), "-D", "res=8", "-o", "{out}/x.exr"],
    ["gallery", "{out}", "--res", "8", "--spp", "1"],
])
def test09_no_file_is_left_unclosed(tmp_path, command):
    """In development mode (-X dev), with ResourceWarning an error: a file
    left to the garbage collector is printed as "Exception ignored in: …
    ResourceWarning: unclosed file" (the exit status stays 0), one warned
    about in the command's own flow ends it with a traceback."""
    result = subprocess.run([sys.executable, "-X", "dev", "-W", "error::ResourceWarning", "-m",
                             "mitsuba_phong", *(a.format(out=tmp_path) for a in command)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and "ResourceWarning" not in result.stderr, result.stderr


def test10_a_vector_of_another_length_is_one_line(tmp_path):
    """--values "3 4 5,-3 4" for a point: refused before the first frame, in one line."""
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "sweep", str(SCENES / "sphere.xml"),
                             "-D", "res=8", "--param", "light.position", "--values", "3 4 5,-3 4",
                             "-o", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 1
    assert h.said(result.stderr) == [
        "mitsuba-phong: error: sweep: a value for 'light.position' does not fit its type Point3f: "
        "mitsuba.Point3f.__init__(): Input has the wrong size (expected 3 elements, got 2)."]
    assert not list(tmp_path.iterdir())


def test11_the_scene_checks_run_only_where_they_check_something(mi):
    """A sweep of a BSDF's values leaves Mitsuba's lights and sensor as they
    were, so their checks are skipped; a point light's intensity (a texture
    of the light) and position are the light's to check, the camera's
    transform the camera's, the environment's colours the environment's."""
    from mitsuba_phong.validate import checked_objects

    scene = mi.load_file(str(SCENES / "sphere.xml"))
    params = mi.traverse(scene)
    light, camera = [e for e in scene.emitters() if e.id() == "light"][0], scene.sensors()[0]
    environment = [e for e in scene.emitters() if e.id() == "environment"][0]
    expected = {"sphere.bsdf.shininess": [], "sphere.bsdf.diffuse_reflectance.value": [],
                "light.intensity.value": [light], "light.position": [light], "camera.to_world": [camera],
                "environment.sky": [environment]}
    for key, objects in expected.items():
        found = checked_objects(scene, [params.properties[key][2]])
        assert len(found) == len(objects) and all(a is b for a, b in zip(found, objects)), key


SHARED_SPECULAR = """<scene version="3.0.0">
    <integrator type="course"/>
    <sensor type="perspective">
        <transform name="to_world"><lookat origin="0, 0.6, 4.5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="2"/></sampler>
        <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="16"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="point"><point name="position" x="3" y="4" z="5"/></emitter>
    <spectrum type="srgb" id="spec"><rgb name="color" value="{v}"/></spectrum>
    <shape type="sphere"><point name="center" x="-1" y="0" z="0"/><float name="radius" value="0.8"/>
        <bsdf type="course_phong"><ref name="specular_reflectance" id="spec"/></bsdf></shape>
    <shape type="sphere"><point name="center" x="1" y="0" z="0"/><float name="radius" value="0.8"/>
        <bsdf type="course_phong"><ref name="specular_reflectance" id="spec"/>
            <float name="shininess" value="8"/></bsdf></shape>
</scene>"""


@pytest.mark.parametrize("layout", ["inside twosided", "one colour, two BSDFs"])
def test12_highlights_of_nested_and_shared_bsdfs(mi, layout):
    """The highlight's presence follows its colour where the BSDF is inside
    another (``twosided``: the sweep finds it through the scene graph) and
    where one scene-level colour serves two BSDFs (Mitsuba's update tells
    neither: the highlight goes back in once the black value is replaced):
    set by traverse/update (after a frozen render recorded the first value),
    and through black in a sweep, every image, plain or frozen, is bitwise
    equal to a fresh load with that value."""
    from mitsuba_phong.frozen import FrozenRenderer, shading_bsdfs
    from mitsuba_phong.sweep import sweep


    if layout == "inside twosided":
        def load(v):
            bsdf = {"type": "course_phong", "specular_reflectance": h.rgb([v] * 3), "shininess": 32.0}
            return mi.load_dict(h.scene(mi, [{"type": "sphere", "bsdf": {"type": "twosided", "bsdf": bsdf}}],
                                        width=24, height=16))
        name, start = "specular_reflectance", 0.6
    else:
        def load(v):
            return mi.load_string(SHARED_SPECULAR.format(v=v))
        name, start = "spec.value", 0.0

    def image(scene):
        return np.array(mi.render(scene, spp=4, seed=3))

    scene = load(start)
    assert len(shading_bsdfs(scene)) == (1 if layout == "inside twosided" else 2)
    values = [0.5, 0.0, 0.3, 0.0]
    frames = [(v, np.array(frame)) for v, frame in sweep(scene, name, values, spp=4, seed=3)]
    for v, frame in frames:
        h.assert_same_pixels(scene, 4, frame, image(load(v)))
    assert not np.array_equal(frames[0][1], frames[1][1])
    frozen = FrozenRenderer()
    for _ in range(3):  # recorded (twice), then replayed
        h.assert_same_pixels(scene, 4, frozen(scene, 4, 3), image(load(start)))
    params = mi.traverse(scene)
    key = next(k for k in params.keys() if k == name or k.endswith(f".{name}.value"))
    params[key] = mi.Color3f(0.7)
    params.update()
    h.assert_same_pixels(scene, 4, image(scene), image(load(0.7)), frozen(scene, 4, 3))


def test13_long_sweeps_keep_little_and_refuse_what_cannot_fit(mi, tmp_path, monkeypatch, capsys):
    """A sweep keeps a small preview of at most 64 frames for its sheet
    (before: every full frame, until a sweep of 10,000 values died of a
    MemoryError after minutes), and refuses before the first frame what the
    disk cannot hold."""
    import shutil

    from mitsuba_phong import cli, io

    assert io.sheet_choice(10) == list(range(10))
    chosen = io.sheet_choice(10_000)
    assert len(chosen) == 64 and chosen[0] == 0 and chosen[-1] == 9_999
    assert io.for_sheet(np.ones((1024, 512, 4), np.float32)).shape == (256, 128, 3)
    real = shutil.disk_usage
    monkeypatch.setattr(shutil, "disk_usage", lambda path: real(path)._replace(free=10_000_000))
    values = ",".join(str(v) for v in range(1, 2001))
    assert cli.main(["sweep", str(SCENES / "sphere.xml"), "-D", "res=64", "--param", "shininess", "--values",
                     values, "-o", str(tmp_path / "frames")]) == 1
    assert "2,000 frames of 64×64 need up to 0.1 GiB; the disk of" in capsys.readouterr().err
    assert not (tmp_path / "frames").exists()
