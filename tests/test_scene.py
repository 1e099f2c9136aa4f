"""The scene layer (mitsuba_phong.scene): one parse, -D refusals, the image's
aspect, includes, file names, ids, a model on every BSDF, models from a
script, and every face loading through it."""

import builtins
import os
import pathlib
import subprocess
import sys
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest

import helpers as h

SCENES = pathlib.Path(__file__).parent.parent / "scenes"

MINIMAL = """<scene version="3.0.0">
    <default name="spp" value="1"/>
    <integrator type="course"/>
    <sensor type="perspective">
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/>
            <rfilter type="box"/></film>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
    </sensor>
    <emitter type="point"><point name="position" x="2" y="3" z="4"/></emitter>
    {body}
</scene>
"""

WRAP = '''
import drjit as dr
from mitsuba_phong.models import ShadingModel, register_model


class Wrap(ShadingModel):
    parameters = {"wrap": 0.5}
    bounds = {"wrap": (0.0, 1.0)}
    shades_past_terminator = True

    def diffuse(self, wi, wo, p):
        return p.diffuse_reflectance * dr.inv_pi * dr.maximum((wo.z + p.wrap) / (1 + p.wrap), 0)


register_model("student_wrap", Wrap)
'''


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "mitsuba_phong", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def test01_load_is_mitsubas_scene_checked(mi):
    """mitsuba_phong.load gives the scene mi.load_file gives for a bundled
    scene: the same pixels (box filter, power-of-two count: bit for bit)."""
    import mitsuba_phong

    ours = mitsuba_phong.load("sphere", res=16, spp=2)
    theirs = mi.load_file(str(SCENES / "sphere.xml"), res="16", spp="2")
    h.assert_same_pixels(ours, None, mi.render(ours, seed=1), mi.render(theirs, seed=1))


def test02_a_cli_render_reads_and_parses_the_file_once(mi, tmp_path, monkeypatch):
    """The scene file is opened once and parsed once for a whole render (its
    checks, the load, the listing of its inputs); Mitsuba gets the text."""
    from mitsuba_phong import cli
    from mitsuba_phong.scene import limits as scene_limits

    path = tmp_path / "s.xml"
    path.write_text(MINIMAL.format(body='<shape type="sphere"/>'))
    opened, parsed = [], []
    real_open, real_read, real_parse = builtins.open, scene_limits.Budget.read, scene_limits.parse
    monkeypatch.setattr(builtins, "open", lambda file, *a, **k: (
        opened.append(file) if os.fspath(file) == str(path) else None) or real_open(file, *a, **k))
    monkeypatch.setattr(scene_limits.Budget, "read", lambda self, file: opened.append(file) or real_read(self, file))
    monkeypatch.setattr(scene_limits, "parse", lambda text, lines: parsed.append(1) or real_parse(text, lines))
    monkeypatch.setattr(mi, "load_file", lambda *a, **k: pytest.fail("Mitsuba read the file itself"))
    assert cli.main(["render", str(path), "-o", str(tmp_path / "out.exr")]) == 0
    assert len(opened) == 1 and len(parsed) == 1


@pytest.mark.parametrize("defines, message", [
    ({"colour": "1"}, "unused parameters: $colour=1 (scene '"),
    ({"spp": "$x"}, "-D spp=$x: a value may not hold '$'"),
    ({"spp": ""}, "-D spp= has an empty value (Mitsuba would read it as 0)"),
    ({"spp": "  "}, "-D spp= has an empty value"),
    ({"2x": "1"}, "-D '2x': a parameter name is letters, digits and '_'"),
])
def test03_defines_are_used_and_have_values(mi, tmp_path, defines, message):
    from mitsuba_phong.scene import SceneFile

    path = tmp_path / "s.xml"
    path.write_text(MINIMAL.format(body='<shape type="sphere"/>'))
    with pytest.raises(ValueError, match=None) as error:
        SceneFile(str(path), defines)
    assert message in str(error.value) and "\n" not in str(error.value)


def test04_undefined_parameter_names_the_file(mi, tmp_path):
    from mitsuba_phong.scene import SceneFile

    path = tmp_path / "u.xml"
    path.write_text(MINIMAL.format(body='<shape type="sphere"><float name="radius" value="$radius"/></shape>'))
    with pytest.raises(ValueError, match=r"u.xml': undefined parameter: \$radius \(give it with -D radius=VALUE"):
        SceneFile(str(path))


@pytest.mark.parametrize("name", ["sphere", "shininess", "metal_vs_plastic", "textured", "ambient", "plane",
                                  "sphere_on_plane"])
def test05_res_scales_the_whole_image(mi, name):
    """-D res=N gives every bundled scene an image of its own aspect, N high;
    a width given as well wins."""
    from mitsuba_phong.scene import SceneFile

    defaults = {d.get("name"): d.get("value") for d in ElementTree.parse(SCENES / f"{name}.xml").iter("default")}
    aspect = int(defaults.get("width", defaults["res"])) / int(defaults["res"])
    film = mitsuba_loaded_film(SceneFile(name, {"res": 32}))
    assert film == (round(32 * aspect), 32)
    if "width" in defaults:
        assert mitsuba_loaded_film(SceneFile(name, {"res": 32, "width": 40})) == (40, 32)


def mitsuba_loaded_film(scene_file):
    root = scene_file.root
    film = root.find("sensor").find("film")
    return tuple(int(film.find(f"integer[@name='{side}']").get("value")) for side in ("width", "height"))


def test06_includes_inlined_and_file_names_absolute(mi, tmp_path, monkeypatch):
    """An <include> in another folder, whose mesh is named relative to it:
    the tree holds both, with absolute names, loads from any working folder,
    lists every file it reads, and notes the mesh found where Mitsuba does
    not look; a file that includes itself is refused."""
    from mitsuba_phong.meshes import bumpy_sphere, write_obj
    from mitsuba_phong.scene import SceneFile

    (tmp_path / "parts" / "meshes").mkdir(parents=True)
    write_obj(bumpy_sphere(1), str(tmp_path / "parts" / "meshes" / "ball.obj"))
    (tmp_path / "parts" / "ball.xml").write_text(
        '<scene version="3.0.0"><shape type="obj" id="ball"><string name="filename" value="meshes/ball.obj"/>'
        '<bsdf type="course_phong"><float name="shininess" value="$s"/></bsdf></shape></scene>')
    main = tmp_path / "main.xml"
    main.write_text(MINIMAL.format(body='<default name="s" value="8"/><include filename="parts/ball.xml"/>'))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    scene_file = SceneFile(str(main), {"s": "20"})
    assert scene_file.inputs == [str(main), str(tmp_path / "parts" / "ball.xml"),
                                 str(tmp_path / "parts" / "meshes" / "ball.obj")]
    assert 'value="' + str(tmp_path / "parts" / "meshes" / "ball.obj") + '"' in scene_file.xml()
    # found beside its include, where Mitsuba does not look (its scene would not load there): said so
    assert [n for n in scene_file.notes if "beside the file that includes it" in n]
    scene = scene_file.load()
    assert mi.traverse(scene)["ball.bsdf.shininess"][0] == 20.0
    (tmp_path / "loop.xml").write_text('<scene version="3.0.0"><include filename="loop.xml"/></scene>')
    with pytest.raises(ValueError, match="runs in a circle"):
        SceneFile(str(tmp_path / "loop.xml"))


def test07_unnamed_plugins_get_ids(mi, tmp_path):
    """Top-level shapes, emitters and sensors without an id get one that no
    other plugin has; named ones keep theirs."""
    from mitsuba_phong.scene import SceneFile

    path = tmp_path / "s.xml"
    path.write_text(MINIMAL.format(body='<shape type="sphere" id="shape_0"/><shape type="sphere"/>'))
    root = SceneFile(str(path)).root
    assert [e.get("id") for e in root.iter("shape")] == ["shape_0", "shape_1"]
    assert root.find("emitter").get("id") == "emitter_0" and root.find("sensor").get("id") == "sensor_0"


def test08_a_model_on_every_bsdf(mi, tmp_path):
    """model= puts the shading model on every BSDF: the reflectances carry
    over (a Mitsuba diffuse's reflectance as the diffuse one), the model's
    own parameters where given, nothing else; a twosided keeps its wrapper."""
    from mitsuba_phong.scene import SceneFile

    path = tmp_path / "s.xml"
    path.write_text(MINIMAL.format(body='''
        <shape type="sphere" id="a"><bsdf type="course_phong"><rgb name="diffuse_reflectance" value="0.2, 0.3, 0.4"/>
            <float name="shininess" value="3"/></bsdf></shape>
        <shape type="sphere" id="b"><bsdf type="twosided"><bsdf type="diffuse">
            <rgb name="reflectance" value="0.7, 0.1, 0.1"/></bsdf></bsdf></shape>
        <shape type="sphere" id="c"><bsdf type="course_phong"><float name="shininess" value="3"/></bsdf></shape>'''))
    scene = SceneFile(str(path), model="toon").load()
    params = mi.traverse(scene)
    assert {shape.id(): shape.bsdf().switches()["model"][1] for shape in scene.shapes()
            if callable(getattr(shape.bsdf(), "switches", None))} == {"a": "toon", "c": "toon"}
    assert "b.bsdf.brdf_0.bands" in params.keys()  # inside its twosided
    assert np.allclose(np.ravel(params["a.bsdf.diffuse_reflectance.value"]), [0.2, 0.3, 0.4])
    assert np.allclose(np.ravel(params["b.bsdf.brdf_0.diffuse_reflectance.value"]), [0.7, 0.1, 0.1])
    assert not [k for k in params.keys() if k.endswith("shininess")]
    with pytest.raises(ValueError, match="model 'gooch' is not registered; the models: .*cool_warm, course_phong"):
        SceneFile(str(path), model="gooch")


def test09_a_scripts_model_on_a_bundled_scene(tmp_path):
    """--models FILE.py registers a student's model for the command; --model
    puts it on a bundled scene; `models` lists it; a script that registers
    nothing, or fails, is one line."""
    (tmp_path / "wrap.py").write_text(WRAP)
    result = run("render", "sphere", "--models", "wrap.py", "--model", "student_wrap", "-D", "res=16",
                 "--spp", 1, "-o", "out.exr", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out.exr").is_file()
    listing = run("models", "--models", tmp_path / "wrap.py")
    assert listing.returncode == 0 and "student_wrap: registered by mitsuba_phong_models_wrap:Wrap" in listing.stdout
    assert "past terminator:    yes" in listing.stdout
    (tmp_path / "empty.py").write_text("x = 1\n")
    (tmp_path / "broken.py").write_text("raise RuntimeError('no luck')\n")
    for name, message in [("empty.py", "it registered no model; call mitsuba_phong.models.register_model"),
                          ("broken.py", "failed to load: RuntimeError: no luck"), ("gone.py", "no such file: gone.py")]:
        result = run("render", "sphere", "--models", name, "-o", "x.exr", cwd=tmp_path)
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 1 and len(lines) == 1 and message in lines[0], result.stderr


def test10_every_face_refuses_an_unused_define(tmp_path):
    """render, sweep and view load through the scene layer alike."""
    for args in (["render", "sphere", "-o", tmp_path / "x.exr"],
                 ["sweep", "sphere", "--param", "shininess", "--values", "1,2", "-o", tmp_path],
                 ["view", "sphere", "--no-browser", "--port", "0"]):
        result = run(*args, "-D", "nonsense=1")
        assert result.returncode == 1 and "unused parameters: $nonsense=1" in result.stderr, (args, result.stderr)


@pytest.mark.parametrize("body, defines, message", [
    ('<default value="7"/>', {}, "a <default> needs a name (and a value)"),
    ('<shape type="sphere"><string name="id" value="$$spp"/></shape>', {}, "holds a '$' that is not a parameter"),
    ('<include filename="nope.xml"/>', {}, "<include> of 'nope.xml': no such file"),
    ('<shape type="sphere"/>', {"spp": "\udcff"}, "-D spp=…: the value is not valid UTF-8 text"),
    ('<shape type="sphere"/><shape type="sphere"', {}, "is not well-formed XML: not well-formed (invalid token): line"),
])
def test11_what_the_file_or_the_defines_get_wrong_is_one_line(tmp_path, body, defines, message):
    """Refused before Mitsuba reads anything (no variant needed): a ValueError of one line."""
    from mitsuba_phong.scene import SceneFile

    path = tmp_path / "s.xml"
    path.write_text(MINIMAL.format(body=body))
    with pytest.raises(ValueError) as error:
        SceneFile(str(path), defines)
    assert message in str(error.value) and "\n" not in str(error.value)


def test12_python_values_and_folders(mi, tmp_path):
    """load() takes Python values (a tuple is a colour), and names a folder as one."""
    import mitsuba_phong

    scene = mitsuba_phong.load("ambient", res=8, ground=(0.85, 0.9, 1.0))
    assert np.allclose(np.ravel(mi.traverse(scene)["environment.ground"]), [0.85, 0.9, 1.0])
    with pytest.raises(ValueError, match="is a folder, not a scene file"):
        mitsuba_phong.load(str(tmp_path))


def test13_a_model_on_referenced_and_missing_bsdfs(mi, tmp_path):
    """A twosided whose BSDF is a reference keeps its wrapper (the referenced
    BSDF gets the model); a shape without a BSDF gets one."""
    from mitsuba_phong.scene import SceneFile

    path = tmp_path / "s.xml"
    path.write_text(MINIMAL.format(body='''
        <bsdf type="diffuse" id="red"><rgb name="reflectance" value="1, 0, 0"/></bsdf>
        <shape type="sphere" id="a"><bsdf type="twosided"><ref id="red"/></bsdf></shape>
        <shape type="sphere" id="b"/>'''))
    scene = SceneFile(str(path), model="toon").load()
    params = mi.traverse(scene)
    assert np.allclose(np.ravel(params["red.diffuse_reflectance.value"]), [1, 0, 0])
    assert {s.id(): s.bsdf().class_name() for s in scene.shapes()}["a"] == "TwoSidedBRDF"
    assert "b.bsdf.bands" in params.keys()


def test14_models_scripts_and_modules(tmp_path):
    """A module name is found in the working folder too; a file that is not
    .py, a script that exits, one that takes a shipped model's name: one line."""
    (tmp_path / "student_models.py").write_text(WRAP)
    listing = run("models", "--models", "student_models", cwd=tmp_path)
    assert listing.returncode == 0 and "student_wrap:" in listing.stdout, listing.stderr
    (tmp_path / "wrap.txt").write_text(WRAP)
    (tmp_path / "exits.py").write_text("import sys\nsys.exit(3)\n")
    (tmp_path / "taken.py").write_text(WRAP.replace('register_model("student_wrap"', 'register_model("course_phong"'))
    for name, message in [("wrap.txt", "a Python file (NAME.py) or a module name"),
                          ("exits.py", "called sys.exit(3)"),
                          ("taken.py", "'course_phong' is a shipped model (mitsuba_phong.models.course_phong")]:
        result = run("models", "--models", name, cwd=tmp_path)
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 1 and len(lines) == 1 and message in lines[0], (name, result.stderr)


def test15_what_no_integrator_renders_and_what_renders_black(mi, tmp_path):
    """The hemisphere under ptracer is refused by name (Mitsuba: a trampoline
    error); a scene without an emitter renders, with a note that it is black."""
    from mitsuba_phong.scene import SceneFile

    path = tmp_path / "p.xml"
    path.write_text(MINIMAL.replace('<integrator type="course"/>', '<integrator type="ptracer"/>').format(
        body='<emitter type="hemisphere"/><shape type="sphere"/>'))
    with pytest.raises(ValueError, match=r"hemisphere: light tracing \(ptracer\) is not supported"):
        SceneFile(str(path)).load()
    dark = tmp_path / "dark.xml"
    dark.write_text(MINIMAL.replace('<emitter type="point"><point name="position" x="2" y="3" z="4"/></emitter>',
                                    "").format(body='<shape type="sphere"/>'))
    result = run("render", dark, "-o", tmp_path / "dark.exr")
    assert result.returncode == 0 and "error" not in result.stderr, result.stderr  # notes: on either stream
    assert (f"note: scene '{dark}' has no emitter (no point light, no environment): its image is black"
            in result.stdout + result.stderr)


def scene_file_error(source, defines=None, sampler=None, timeout=60):
    """SceneFile(source, …)'s refusal in a fresh process (a hang guard: the
    cases it checks used to run for minutes); its one line."""
    code = (f"from mitsuba_phong.scene import SceneFile\n"
            f"try:\n    SceneFile({str(source)!r}, {defines!r}, sampler={sampler!r})\n"
            f"except ValueError as error:\n    print(error)\nelse:\n    print('accepted')\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


def test16_what_is_no_regular_file_is_named_as_what_it_is(mi, tmp_path):
    """A folder, a device or a FIFO as the scene or an <include> is said to be
    one (not "does not exist"), and a FIFO is never opened (it would hang)."""
    import mitsuba_phong
    from mitsuba_phong.scene import SceneFile

    fifo = tmp_path / "pipe.xml"
    os.mkfifo(fifo)
    for source, what in [(tmp_path, "a folder"), ("/dev/zero", "a device"), (fifo, "a FIFO (named pipe)")]:
        with pytest.raises(ValueError, match=None) as error:
            mitsuba_phong.load(str(source))
        assert str(error.value) == f"scene '{source}' is {what}, not a scene file"
        path = tmp_path / "s.xml"
        path.write_text(MINIMAL.format(body=f'<include filename="{source}"/>'))
        with pytest.raises(ValueError, match=None) as error:
            SceneFile(str(path))
        assert str(error.value) == f"scene '{path}': <include> of '{source}': {what}, not a scene file"
        # a mesh or texture file name alike (before: Mitsuba opened the FIFO and waited for ever)
        path.write_text(MINIMAL.format(body=f'<shape type="obj"><string name="filename" value="{source}"/></shape>'))
        with pytest.raises(ValueError, match=None) as error:
            SceneFile(str(path))
        assert str(error.value) == f"scene '{path}': '{source}' is {what}, not a file"


def test17_what_a_scene_may_make_the_lab_read_is_bounded(tmp_path):
    """One file's bytes, the bytes of the tree with its includes inlined, the
    number of includes and their depth: each refused past its bound, by
    name, before more is read (an include tree 10 wide and 6 deep)."""
    from mitsuba_phong.scene import limits as scene_limits

    big = tmp_path / "big.xml"
    with open(big, "wb") as file:  # a sparse file: no disk used
        file.truncate(scene_limits.MAX_FILE_BYTES + 1)
    assert scene_file_error(big) == (f"scene file '{big}' holds {scene_limits.MAX_FILE_BYTES + 1:,} bytes; a "
                                     f"scene file may hold at most {scene_limits.MAX_FILE_BYTES:,} (put meshes "
                                     f"in OBJ or PLY files)")
    for level in range(6):  # level k includes level k + 1 ten times
        inner = "".join(f'<include filename="l{level + 1}.xml"/>' for _ in range(10)) if level < 5 else ""
        (tmp_path / f"l{level}.xml").write_text(f'<scene version="3.0.0">{inner}</scene>')
    main = tmp_path / "wide.xml"
    main.write_text(MINIMAL.format(body='<include filename="l0.xml"/>'))
    assert scene_file_error(main).startswith(f"scene '{main}': more than {scene_limits.MAX_INCLUDES} <include> "
                                             f"elements (the most a scene may inline); at '")
    half = tmp_path / "third.xml"  # three includes of a file of more than a third of the total
    half.write_text('<scene version="3.0.0"><!--' + "x" * (scene_limits.MAX_TOTAL_BYTES // 3) + "--></scene>")
    twice = tmp_path / "thrice.xml"
    twice.write_text(MINIMAL.format(body='<include filename="third.xml"/>' * 3))
    assert scene_file_error(twice) == (f"scene '{twice}': its files with their includes inlined exceed "
                                       f"{scene_limits.MAX_TOTAL_BYTES:,} bytes (the most a scene may expand "
                                       f"to); at '{half}'")
    for k in range(18):  # a chain of 18 files
        (tmp_path / f"c{k}.xml").write_text(f'<scene version="3.0.0"><include filename="c{k + 1}.xml"/></scene>'
                                            if k < 17 else '<scene version="3.0.0"/>')
    assert scene_file_error(tmp_path / "c0.xml") == (f"scene '{tmp_path / 'c0.xml'}': <include> of "
                                                     f"'{tmp_path / 'c17.xml'}' is deeper than 16 files (the "
                                                     f"most a chain may reach)")


def test18_a_duplicate_id_is_named_at_the_users_file_and_line(mi, tmp_path):
    """Not at a line of the lab's rewritten text (Mitsuba's message): the file
    and line of each of the two, an included file's own."""
    import mitsuba_phong

    (tmp_path / "lights.xml").write_text('<scene version="3.0.0">\n\n<emitter type="point" id="camera"/>\n</scene>')
    path = tmp_path / "s.xml"
    path.write_text(MINIMAL.replace('<sensor type="perspective">', '<sensor type="perspective" id="camera">')
                    .format(body='<include filename="lights.xml"/>'))
    with pytest.raises(ValueError, match=None) as error:
        mitsuba_phong.load(str(path))
    assert str(error.value) == (f"scene '{path}': duplicate id \"camera\" at {tmp_path / 'lights.xml'}:3 (first "
                                f"at {path}:4)")


def test19_a_scene_without_an_integrator_renders_with_the_path_tracer(mi, tmp_path):
    """Mitsuba loads it with none, and then nothing renders it (an
    AttributeError in the command line): the lab gives it Mitsuba's path
    tracer, and says so."""
    from mitsuba_phong.scene import SceneFile

    path = tmp_path / "bare.xml"
    path.write_text(MINIMAL.replace('<integrator type="course"/>', "").format(body='<shape type="sphere"/>'))
    scene = SceneFile(str(path))
    assert scene.load().integrator().class_name() == "PathIntegrator"
    note = f"scene '{path}' has no <integrator>: it renders with Mitsuba's path tracer (<integrator type=\"path\"/>)"
    assert scene.notes == [note]
    result = run("render", path, "-o", tmp_path / "bare.exr")
    assert result.returncode == 0 and f"note: {note}" in result.stdout + result.stderr, result.stderr
    assert "Error" not in result.stdout + result.stderr


@pytest.mark.parametrize("defines, sampler, message", [
    ({"spp": "9" * 5000}, None, "the sampler: 'sample_count' must be a whole number from 1 to 2147483647, got a "
                                "number of 5,000 digits"),
    ({"spp": str(10 ** 30)}, "stratified", "the sampler: 'sample_count' must be a whole number from 1 to "
                                           "2147483647, got a number of 31 digits"),
    ({"spp": str(10 ** 40)}, "orthogonal", "the sampler: 'sample_count' must be a whole number from 1 to "
                                           "2147483647, got a number of 41 digits"),
    ({"spp": "2147483648"}, None, "the sampler: 'sample_count' must be a whole number from 1 to 2147483647, "
                                  "got 2147483648"),
    ({"width": "3000000000"}, None, "the film: 'width' must be a whole number from 1 to 2147483647, got 3000000000"),
])
def test20_counts_past_32_bits_are_refused_before_anything_uses_them(tmp_path, defines, sampler, message):
    """A count of more digits than Python reads, one whose rounding used to
    search primes for minutes, one past Mitsuba's 32 bits: refused by name
    with the allowed range."""
    path = tmp_path / "s.xml"
    path.write_text(MINIMAL.replace('value="8"/><integer name="height"', 'value="$width"/><integer name="height"')
                    .replace('<default name="spp" value="1"/>', '<default name="spp" value="1"/>'
                             '<default name="width" value="8"/>').format(body='<shape type="sphere"/>'))
    assert scene_file_error(path, defines, sampler) == f"{path}: {message}"


@pytest.mark.parametrize("holder", [
    '<shape type="sphere" id="a"><ref name="bsdf" id="mat"/></shape>',
    '<shape type="sphere" id="a"><bsdf type="twosided"><ref name="front" id="mat"/></bsdf></shape>',
    '<bsdf type="twosided" id="outer"><ref name="bsdf" id="mat"/></bsdf>'
    '<shape type="sphere" id="a"><ref name="bsdf" id="outer"/></shape>',
], ids=["named ref in a shape", "named ref in a twosided", "a wrapper by named ref"])
def test21_a_model_on_bsdfs_held_by_named_references(mi, tmp_path, holder):
    """Mitsuba's documentation scenes name their references (`<ref
    name="bsdf" id="mat"/>`, a twosided's `<ref name="front" …/>`): the
    referenced BSDF gets the model with its colour, the shape no second BSDF
    (before: 'Only a single BSDF child object can be specified per shape')
    and a wrapper stays (before: replaced, the colour lost)."""
    from mitsuba_phong.scene import SceneFile

    path = tmp_path / "s.xml"
    path.write_text(MINIMAL.format(body='<bsdf type="diffuse" id="mat"><rgb name="reflectance" '
                                        f'value="0.7, 0.2, 0.1"/></bsdf>{holder}'))
    scene = SceneFile(str(path), model="course_phong").load()
    params = mi.traverse(scene)
    assert np.allclose(np.ravel(params["mat.diffuse_reflectance.value"]), [0.7, 0.2, 0.1])
    (shape,) = scene.shapes()
    if "twosided" in holder:
        assert shape.bsdf().class_name() == "TwoSidedBRDF"
    else:
        assert shape.bsdf().id() == "mat"


def test22_the_first_default_of_a_name_counts_as_in_mitsuba(mi, tmp_path):
    """Two `<default name="r">`: Mitsuba takes the first (before: the lab
    took the last, so the same file gave two scenes)."""
    import mitsuba_phong

    path = tmp_path / "s.xml"
    path.write_text(MINIMAL.replace('<default name="spp" value="1"/>',
                                    '<default name="spp" value="1"/><default name="r" value="0.25"/>'
                                    '<default name="r" value="0.75"/>').format(
        body='<shape type="sphere" id="a"><float name="radius" value="$r"/></shape>'))
    ours, theirs = mitsuba_phong.load(str(path)), mi.load_file(str(path))
    assert np.allclose(np.ravel(ours.bbox().max), np.ravel(theirs.bbox().max))
    assert np.allclose(np.ravel(ours.bbox().max), 0.25)


def test23_a_diffuse_scene_that_gains_a_highlight_is_noted(mi, tmp_path):
    """--model course_phong on a diffuse-only scene adds a white highlight
    (specular_reflectance 1) to every wall: noted, naming them; a BSDF that
    gives its own specular reflectance, or a model without a highlight, is
    not."""
    from mitsuba_phong.scene import SceneFile

    path = tmp_path / "s.xml"
    path.write_text(MINIMAL.format(body='''
        <bsdf type="diffuse" id="wall"><rgb name="reflectance" value="0.5"/></bsdf>
        <bsdf type="plastic" id="shiny"><rgb name="specular_reflectance" value="0.5"/></bsdf>
        <shape type="sphere" id="a"><ref id="wall"/></shape>
        <shape type="sphere" id="b"><ref id="shiny"/></shape>
        <shape type="sphere" id="c"/>'''))
    notes = SceneFile(str(path), model="course_phong").notes
    assert [n for n in notes if "highlight" in n] == [
        "--model course_phong: 2 diffuse BSDFs ('wall', shape 'c') gain the model's white highlight "
        "(specular_reflectance 1); for a matte look give them <rgb name=\"specular_reflectance\" value=\"0\"/>"]
    assert not [n for n in SceneFile(str(path), model="oren_nayar").notes if "highlight" in n]


@pytest.mark.parametrize("name", ["é", "aé", "1a", "a-b", ""])
def test24_a_define_name_is_refused_the_same_from_the_cli_and_python(mi, tmp_path, capsys, name):
    """One rule for -D names, the scene layer's (ASCII letters, digits and
    '_', not a digit first): the command line only splits NAME=VALUE, so
    the same name is refused with the same line from both (before: the
    command line took str.isidentifier's, which lets 'é' through and
    called '1a=2' bad syntax)."""
    from mitsuba_phong import cli
    from mitsuba_phong.scene import SceneFile

    path = tmp_path / "s.xml"
    path.write_text(MINIMAL.format(body='<shape type="sphere"/>'))
    with pytest.raises(ValueError) as error:
        SceneFile(str(path), {name: "1"})
    assert f"-D '{name}': a parameter name is letters, digits and '_'" in str(error.value)
    assert cli.main(["render", str(path), "-D", f"{name}=1", "-o", str(tmp_path / "out.exr")]) != 0
    assert str(error.value) in capsys.readouterr().err
    assert not (tmp_path / "out.exr").exists()


def test25_a_copy_of_the_tree_edited_by_traverse_key(mi, tmp_path):
    """SceneFile.copy gives a tree that the scene layer's edits change
    alone (the viewer's switches and saves): a property of the plugin that
    holds a key, one plugin's choice (a model's keeps what the new model
    takes), the integrator's property; the file's own tree stays."""
    from mitsuba_phong.scene import SceneFile

    path = tmp_path / "s.xml"
    path.write_text(MINIMAL.format(body='''
        <shape type="sphere" id="a"><bsdf type="shading_model"><string name="model" value="course_phong"/>
            <float name="shininess" value="32"/><rgb name="diffuse_reflectance" value="0.5"/></bsdf></shape>
        <bsdf type="diffuse" id="mat"/><shape type="sphere" id="b"><ref id="mat"/></shape>'''))
    scene_file = SceneFile(str(path))
    before = scene_file.xml()
    tree = scene_file.copy()
    assert tree.holder("a.bsdf.shininess") == ("bsdf", "shininess") and tree.holder("nowhere.x") is None
    assert tree.sensor_id() == "sensor_0"
    assert (tree.bsdf_prefix("a", "x"), tree.bsdf_prefix("b", "mat"), tree.bsdf_prefix("c", "x")) == \
        ("a.bsdf", "mat", None)
    tree.set_property("a.bsdf.shininess", "float", 8.000000001)
    tree.set_property("a.bsdf.diffuse_reflectance", "rgb", [0.25, 0.5, 1 / 3])
    tree.set_property("sensor_0.x_fov", "float", 40, name="fov")
    tree.set_property("sensor_0.to_world", "transform", [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 5, 0, 0, 0, 1])
    tree.set_integrator_property("string", "aovs", "diffuse")
    text = tree.xml()
    assert '<float name="shininess" value="8" />' in text
    assert '<rgb name="diffuse_reflectance" value="0.25, 0.5, 0.333333333" />' in text
    assert '<float name="fov" value="40" />' in text and 'value="1 0 0 0 0 1 0 0 0 0 1 5 0 0 0 1"' in text
    assert '<string name="aovs" value="diffuse" />' in text
    with pytest.raises(ValueError, match="no plugin of the scene holds 'nowhere.x'"):
        tree.set_property("nowhere.x", "float", 1)
    tree.set_choice("a.bsdf", "model", "oren_nayar")
    text = tree.xml()
    assert 'name="shininess"' not in text and '<string name="model" value="oren_nayar" />' in text
    assert 'name="diffuse_reflectance"' in text
    tree.load()
    assert scene_file.xml() == before
    assert tree.load_integrator(aovs="diffuse").class_name() == scene_file.load().integrator().class_name()
    assert scene_file.xml() == before


@pytest.mark.parametrize("falloff,intensity,noted", [("none", 30.0, True), ("none", 1.5, False),
                                                     ("inverse_square", 30.0, False)])
def test26_a_point_light_written_for_one_over_d_squared_is_noted(mi, tmp_path, falloff, intensity, noted):
    """Porting: a Mitsuba scene's point light (intensity 30 for 1/d²) under
    the course's falloff "none" whites out what it faces: noted, with the
    fix; a light near 1, or the inverse-square falloff, is not."""
    from mitsuba_phong.scene import SceneFile

    path = tmp_path / "s.xml"
    path.write_text(MINIMAL.replace('<integrator type="course"/>',
                                    f'<integrator type="course"><string name="falloff" value="{falloff}"/>'
                                    '</integrator>').replace(
        '<point name="position" x="2" y="3" z="4"/>',
        f'<point name="position" x="2" y="3" z="4"/><rgb name="intensity" value="{intensity}"/>').format(
        body='<shape type="sphere"/>'))
    file = SceneFile(str(path))
    file.load()
    said = [n for n in file.notes if "falloff" in n]
    assert said == (["point light 'emitter_0' has intensity 30 and the course integrator's falloff is \"none\" "
                     "(no 1/d²): surfaces it faces come out white; for a scene written for Mitsuba's point "
                     "lights set <string name=\"falloff\" value=\"inverse_square\"/>, or an intensity near 1"]
                    if noted else [])
