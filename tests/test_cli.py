"""The command line: renders, and a one-line error for each kind of bad input."""

import os
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

from helpers import BROKEN_MESHES, said

SCENES = pathlib.Path(__file__).parent.parent / "scenes"


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "mitsuba_phong", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def write(path, text):
    path.write_text(text)
    return path


MINIMAL = """<scene version="3.0.0">
    <default name="spp" value="1"/>
    <integrator type="course"/>
    <sensor type="perspective">
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/>
            <rfilter type="box"/></film>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
    </sensor>
    <emitter type="hemisphere"/>
    {body}
</scene>
"""


def test01_render_writes_exr_and_png(mi, tmp_path):
    out = tmp_path / "sphere.exr"
    result = run("render", SCENES / "sphere.xml", "-o", out, "--spp", 2, "-D", "res=16")
    assert result.returncode == 0, result.stderr
    assert out.exists() and (tmp_path / "sphere.png").exists()
    image = np.array(mi.Bitmap(str(out)))
    assert image.shape == (16, 16, 3) and np.all(np.isfinite(image)) and image.max() > 0.05
    png = mi.Bitmap(str(tmp_path / "sphere.png"))
    assert png.pixel_format() == mi.Bitmap.PixelFormat.RGB and png.component_format() == mi.Struct.Type.UInt8
    assert sorted(os.listdir(tmp_path)) == ["sphere.exr", "sphere.png"]  # no temporary left
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask  # as any new file, not mkstemp's 0600


def test02_pixel_centers_match_the_library(mi, tmp_path):
    """--pixel-centers gives the image of one sample at each pixel centre."""
    import mitsuba_phong.rendering as rendering

    out = tmp_path / "c.exr"
    result = run("render", SCENES / "sphere.xml", "-o", out, "--pixel-centers", "-D", "res=16")
    assert result.returncode == 0, result.stderr
    scene = mi.load_file(str(SCENES / "sphere.xml"), res="16")
    expected = np.array(rendering.render(scene, pixel_centers=True))
    np.testing.assert_array_equal(np.array(mi.Bitmap(str(out))), expected)
    # one sample per pixel and no filter: a second render is bitwise the same
    np.testing.assert_array_equal(np.array(rendering.render(scene, pixel_centers=True)), expected)


@pytest.mark.parametrize("case", ["missing scene", "malformed xml", "unknown plugin",
                                  "unknown parameter", "bad parameter value", "undefined $name",
                                  "unused -D", "bad -D syntax", "output folder is a file",
                                  "output not exr", "output is a folder", "bad spp", "bad seed",
                                  "unknown variant", "no sensor", "missing mesh", "unreadable mesh",
                                  "unsupported emitter", "environment map", "sample_count 0",
                                  "target error with spp", "bad target error", "adaptive alone",
                                  "adaptive gaussian",
                                  "sample_count negative", "film width 0", "film crop 0",
                                  "film over 32-bit sizes", "empty obj", "binary obj",
                                  "obj without faces", "obj index out of range", "empty ply",
                                  "garbage ply", "ply without faces", "ply index out of range",
                                  "truncated ply"])
def test03_bad_input_is_one_line_error(mi, tmp_path, case):
    good = write(tmp_path / "good.xml", MINIMAL.format(body='<shape type="sphere"/>'))
    (tmp_path / "dir.exr").mkdir()
    (tmp_path / "bad.obj").write_text("v 1 2\nf 1 2 3\n")
    for name, content in BROKEN_MESHES.items():
        (tmp_path / name).write_bytes(content)

    def mesh_scene(name):
        return write(tmp_path / f"{name}.xml", MINIMAL.format(
            body=f'<shape type="{name[-3:]}"><string name="filename" value="{name}"/></shape>'))

    def film_scene(film):
        return write(tmp_path / f"f{len(film)}.xml", MINIMAL.replace(
            '<integer name="width" value="8"/><integer name="height" value="8"/>', film).format(
            body='<shape type="sphere"/>'))
    mi.Bitmap(np.ones((4, 8, 3), np.float32)).write(str(tmp_path / "sky.exr"))
    out = tmp_path / "out.exr"
    args, fragment = {
        "missing scene": (["render", tmp_path / "nope.xml", "-o", out], "does not exist"),
        "malformed xml": (["render", write(tmp_path / "bad.xml", "<scene><shape></scene>"), "-o", out],
                          "bad.xml' is not well-formed XML: mismatched tag: line 1, column 16"),
        "unknown plugin": (["render", write(tmp_path / "p.xml", MINIMAL.format(
            body='<shape type="sphere"><bsdf type="phongg"/></shape>')), "-o", out],
            'Plugin "phongg" not found'),
        "unknown parameter": (["render", write(tmp_path / "q.xml", MINIMAL.format(
            body='<shape type="sphere"><bsdf type="course_phong"><float name="shinyness" value="3"/>'
                 '</bsdf></shape>')), "-o", out], 'unreferenced property'),
        "bad parameter value": (["render", write(tmp_path / "r.xml", MINIMAL.format(
            body='<shape type="sphere"><bsdf type="course_phong"><string name="lobe" value="ggx"/>'
                 '</bsdf></shape>')), "-o", out], "course_phong: 'lobe' must be one of"),
        "undefined $name": (["render", write(tmp_path / "u.xml", MINIMAL.format(
            body='<shape type="sphere"><float name="radius" value="$radius"/></shape>')), "-o", out],
            "undefined parameter: $radius"),
        "unused -D": (["render", good, "-o", out, "-D", "colour=1"], "unused parameters: $colour=1"),
        "bad -D syntax": (["render", good, "-o", out, "-D", "spp"], "-D expects name=value"),
        "output folder is a file": (["render", good, "-o", tmp_path / "bad.obj" / "x.exr"],
                                    "is a file, not a folder"),
        "output not exr": (["render", good, "-o", tmp_path / "x.png"], "must end in .exr"),
        "bad spp": (["render", good, "-o", out, "--spp", "0"], "--spp must be a positive integer"),
        "output is a folder": (["render", good, "-o", tmp_path / "dir.exr"], "is a folder"),
        "unsupported emitter": (["render", write(tmp_path / "e.xml", MINIMAL.format(
            body='<shape type="sphere"/><emitter type="directional" id="sun"/>')), "-o", out],
            "course: emitter 'sun' of type DirectionalEmitter is not supported"),
        "environment map": (["render", write(tmp_path / "v.xml", MINIMAL.replace(
            '<emitter type="hemisphere"/>', '<emitter type="envmap" id="sky">'
            '<string name="filename" value="sky.exr"/></emitter>').format(body='<shape type="sphere"/>')),
            "-o", out], "course: emitter 'sky' of type EnvironmentMapEmitter is not supported"),
        "bad seed": (["render", good, "-o", out, "--seed", "-3"], "--seed must be an integer from 0"),
        "target error with spp": (["render", good, "-o", out, "--target-error", "0.01", "--spp", "4"],
                                  "--target-error chooses the samples itself"),
        "bad target error": (["render", good, "-o", out, "--target-error", "nan"],
                             "--target-error must be a positive finite number"),
        "tiny target error": (["render", good, "-o", out, "--target-error", "1e-200"],
                              "--target-error must be a positive finite number (an RMS error"),
        "huge spp": (["render", good, "-o", out, "--spp", "99999999999"],
                     "--spp must be a positive integer of at most 2147483647, got 99999999999"),
        "adaptive alone": (["render", good, "-o", out, "--adaptive"], "give --target-error E with it"),
        "adaptive gaussian": (["render", write(tmp_path / "g.xml", MINIMAL.replace('<rfilter type="box"/>', "")),
                               "-o", out, "--target-error", "0.05", "--adaptive"],
                              "adaptive sampling needs a box filter"),
        "missing mesh": (["render", write(tmp_path / "m.xml", MINIMAL.format(
            body='<shape type="obj"><string name="filename" value="gone.obj"/></shape>')), "-o", out],
            'Error while loading OBJ file "gone.obj": file not found'),
        "unreadable mesh": (["render", write(tmp_path / "b.xml", MINIMAL.format(
            body='<shape type="obj"><string name="filename" value="bad.obj"/></shape>')), "-o", out],
            'Error while loading OBJ file "bad.obj": could not parse line "v 1 2"'),
        "no sensor": (["render", write(tmp_path / "n.xml", '<scene version="3.0.0"><shape type="sphere"/>'
                                       '</scene>'), "-o", out], "the scene has no sensor"),
        "unknown variant": (["render", good, "-o", out, "--variant", "llvm_ad_rgbb"],
                            "unknown variant 'llvm_ad_rgbb'"),
        # Mitsuba: SIGFPE (0), "value -2 is out of bounds, must be in the range [0, …]"
        "sample_count 0": (["render", good, "-o", out, "-D", "spp=0"],
                           "the sampler: 'sample_count' must be a whole number >= 1, got 0"),
        "sample_count negative": (["render", good, "-o", out, "-D", "spp=-2"],
                                  "the sampler: 'sample_count' must be a whole number >= 1, got -2"),
        # Mitsuba: "The horizontal field of view must be in the range [0, 180]!"
        "film width 0": (["render", film_scene('<integer name="width" value="0"/>'), "-o", out],
                         "the film: 'width' must be a whole number >= 1, got 0"),
        # Mitsuba: "jit_var_shr(…): operands have incompatible sizes!"
        "film crop 0": (["render", film_scene('<integer name="crop_height" value="0"/>'), "-o", out],
                        "the film: 'crop_height' must be a whole number >= 1, got 0"),
        # refused before anything is allocated (Mitsuba: segfault)
        "film over 32-bit sizes": (["render", film_scene(
            '<integer name="width" value="70000"/><integer name="height" value="70000"/>'), "-o", out],
            "more than drjit's 32-bit sizes allow"),
        # Mitsuba: "Could not map "empty.obj" to memory!"
        "empty obj": (["render", mesh_scene("empty.obj"), "-o", out], "empty.obj' is empty"),
        # Mitsuba: "Storing new normals in a Mesh that didn't have normals …"
        "binary obj": (["render", mesh_scene("binary.obj"), "-o", out], "binary.obj' is not an OBJ file"),
        "obj without faces": (["render", mesh_scene("nofaces.obj"), "-o", out],
                              "nofaces.obj' has no faces"),
        "obj index out of range": (["render", mesh_scene("range.obj"), "-o", out],
                                   'Error while loading OBJ file "range.obj": reference to invalid vertex 7'),
        # Mitsuba: "I/O error while attempting to read a line of text"
        "empty ply": (["render", mesh_scene("empty.ply"), "-o", out], "empty.ply' is empty"),
        # Mitsuba: "'utf-8' codec can't decode byte …"
        "garbage ply": (["render", mesh_scene("binary.ply"), "-o", out],
                        "binary.ply' is not a PLY file: it has no 'ply … end_header' header"),
        # Mitsuba: "jit_var_fma(…): operands have incompatible sizes!"
        "ply without faces": (["render", mesh_scene("nofaces.ply"), "-o", out],
                              "nofaces.ply' has no faces"),
        # Mitsuba reads past its buffer and renders
        "ply index out of range": (["render", mesh_scene("range.ply"), "-o", out],
                                   "range.ply': face 0 has a vertex index 9, but only 3 vertices"),
        "truncated ply": (["render", mesh_scene("truncated.ply"), "-o", out],
                          'truncated.ply": read 0 out of 36 bytes'),
    }[case]
    result = run(*args)
    assert result.returncode == 1, result.stderr  # not killed by a signal (< 0)
    # the error is one line; the diagnostics before it (notes, what renders) are lines of their own
    lines = said(result.stderr)
    assert len(lines) == 1 and lines[0].startswith("mitsuba-phong: error: "), result.stderr
    assert fragment in lines[0]
    assert "Traceback" not in result.stderr
    assert not out.exists()


def test04_failed_render_keeps_earlier_output(tmp_path):
    """An error leaves an earlier file of that name intact and no partial file."""
    out = tmp_path / "out.exr"
    out.write_bytes(b"earlier render")
    (tmp_path / "out.png").write_bytes(b"earlier preview")
    bad = write(tmp_path / "bad.xml", MINIMAL.format(body='<shape type="sphere"><bsdf type="course_phong">'
                                                     '<float name="shininess" value="-2"/></bsdf></shape>'))
    result = run("render", bad, "-o", out)
    assert result.returncode == 1 and "'shininess' must be a finite number >= 0" in result.stderr
    assert out.read_bytes() == b"earlier render"
    assert (tmp_path / "out.png").read_bytes() == b"earlier preview"
    assert sorted(os.listdir(tmp_path)) == ["bad.xml", "out.exr", "out.png"]


def test05_interrupted_write_leaves_no_partial_file(mi, tmp_path):
    """An exception (as Ctrl-C raises) while a file is written removes the
    temporary and keeps the earlier file."""
    import mitsuba_phong.io

    out = tmp_path / "out.exr"
    out.write_bytes(b"earlier render")

    def interrupted(tmp):
        pathlib.Path(tmp).write_bytes(b"half a file")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        mitsuba_phong.io.atomic_write(str(out), interrupted)
    assert out.read_bytes() == b"earlier render"
    assert os.listdir(tmp_path) == ["out.exr"]


def test06_ctrl_c_during_a_render_writes_nothing(tmp_path):
    """SIGINT while the render runs: exit status 130, one line, the earlier
    files of that name intact, no temporary file left."""
    import signal

    out = tmp_path / "out.exr"
    out.write_bytes(b"earlier render")
    (tmp_path / "out.png").write_bytes(b"earlier preview")
    process = subprocess.Popen(
        [sys.executable, "-m", "mitsuba_phong", "render", str(SCENES / "sphere_on_plane.xml"),
         "-D", "integrator=path", "-D", "res=384", "--spp", str(64 * os.cpu_count()), "-o", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # the CLI says when the render starts; it lasts ~2 s of CPU per core here
    assert process.stderr.readline().startswith("rendering ")
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=300)
    assert process.returncode == 130, stderr
    # one line, after the progress bar's (ended, if it was drawn before the signal came)
    *bar, last = stderr.strip().replace("\r", "\n").splitlines()
    assert last == "mitsuba-phong: interrupted; no output written"
    assert all(line.startswith(("render:", "note: ")) for line in bar if line.strip()), stderr
    assert out.read_bytes() == b"earlier render"
    assert (tmp_path / "out.png").read_bytes() == b"earlier preview"
    assert sorted(os.listdir(tmp_path)) == ["out.exr", "out.png"]


def test07_unreadable_scene_and_unwritable_folder(tmp_path, monkeypatch, capsys):
    """As root every file is readable and writable: os.access is made to
    answer as it would for another user, and the CLI runs in this process."""
    from mitsuba_phong import cli

    scene = write(tmp_path / "s.xml", MINIMAL.format(body='<shape type="sphere"/>'))
    locked = tmp_path / "locked"
    locked.mkdir()
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda path, mode: False if os.fspath(path) in (
        str(scene), str(locked)) else real_access(path, mode))
    assert cli.main(["render", str(scene), "-o", str(tmp_path / "x.exr")]) == 1
    assert capsys.readouterr().err.strip() == f"mitsuba-phong: error: scene file '{scene}' is not readable"
    other = write(tmp_path / "t.xml", MINIMAL.format(body='<shape type="sphere"/>'))
    assert cli.main(["render", str(other), "-o", str(locked / "x.exr")]) == 1
    assert capsys.readouterr().err.strip() == f"mitsuba-phong: error: output folder '{locked}' is not writable"


def test08_variant_that_cannot_start_here(tmp_path):
    """--variant cuda_ad_rgb on a machine without a CUDA device: one line."""
    scene = write(tmp_path / "s.xml", MINIMAL.format(body='<shape type="sphere"/>'))
    result = run("render", scene, "-o", tmp_path / "x.exr", "--variant", "cuda_ad_rgb")
    if result.returncode == 0:
        pytest.skip("a CUDA device is present")
    lines = said(result.stderr)
    assert len(lines) == 1 and "cannot use variant 'cuda_ad_rgb'" in lines[0]


def test09_aovs_are_layers_of_one_exr(tmp_path):
    """With aovs the EXR carries ambient.R, …, albedo.B beside R, G, B, readable
    by OpenEXR, and the colour is the sum of the three terms channel by channel."""
    import OpenEXR

    scene = write(tmp_path / "a.xml", MINIMAL.replace('<integrator type="course"/>',
                                                      '<integrator type="course"><string name="aovs" '
                                                      'value="all"/></integrator>').format(
        body='<emitter type="point"><point name="position" x="1" y="1" z="-2"/></emitter>'
             '<shape type="sphere"><point name="center" x="0" y="0" z="3"/></shape>'))
    out = tmp_path / "a.exr"
    result = run("render", scene, "-o", out, "--spp", "4")
    assert result.returncode == 0, result.stderr
    with OpenEXR.File(str(out), separate_channels=True) as exr:
        channels = {name: c.pixels.astype(np.float64) for name, c in exr.channels().items()}
    layers = ["ambient", "diffuse", "specular", "normal", "position", "albedo"]
    axes = {"normal": "XYZ", "position": "XYZ"}
    assert set(channels) == {"R", "G", "B"} | {f"{l}.{a}" for l in layers for a in axes.get(l, "RGB")}
    for c in "RGB":
        total = channels[f"ambient.{c}"] + channels[f"diffuse.{c}"] + channels[f"specular.{c}"]
        np.testing.assert_allclose(channels[c], total, rtol=4 * 2.0 ** -24, atol=1e-7)
    assert channels["diffuse.R"].max() > 0.05


def test10_gallery_writes_every_figure_and_a_contact_sheet(tmp_path):
    """Every figure, the lecture's and a row of every shipped shading model,
    into an output folder that does not exist yet (created with its parents)."""
    from mitsuba_phong.gallery import figures

    folder = tmp_path / "g" / "h"
    result = run("gallery", folder, "--res", "16", "--spp", "1")
    assert result.returncode == 0, result.stderr
    tmp_path = folder
    exrs = sorted(p.name for p in tmp_path.glob("*.exr"))
    assert exrs == sorted(f"{stem}.exr" for _, stem, _ in figures(16))
    assert {"shading_vertex.exr", "ellipsoid_wrong.exr", "gold_metal.exr"} <= set(exrs)
    assert {f"model_{name}.exr" for name in ("course_phong", "toon", "oren_nayar", "ward", "cool_warm")} <= set(exrs)
    assert (tmp_path / "gallery.png").stat().st_size > 10000



def test10b_missing_output_folders_are_created_after_the_checks(tmp_path):
    """render -o and sweep -o create their output folder (and its parents;
    gallery: test10) — once the scene is loaded: a failing command creates none."""
    scene = str(SCENES / "sphere.xml")
    assert run("render", scene, "-D", "res=8", "--spp", 1, "-o", tmp_path / "a" / "b" / "x.exr").returncode == 0
    assert (tmp_path / "a" / "b" / "x.exr").is_file() and (tmp_path / "a" / "b" / "x.png").is_file()
    result = run("sweep", scene, "-D", "res=8", "--spp", 1, "--param", "shininess", "--values", "4,8",
                 "-o", tmp_path / "s" / "t")
    assert result.returncode == 0 and len(list((tmp_path / "s" / "t").glob("*.exr"))) == 2
    result = run("render", scene, "-D", "nonsense=1", "-o", tmp_path / "never" / "x.exr")
    assert result.returncode == 1 and not (tmp_path / "never").exists()


def test10c_bundled_scenes_by_name(mi, tmp_path):
    """A bundled scene's name renders it, writing SCENE.exr in the working
    folder; a file of that name comes first; `scenes` lists them; a scene
    file's default output is beside it, as with Mitsuba's `mitsuba`."""
    import mitsuba_phong
    from mitsuba_phong import bundled

    listing = run("scenes")
    assert listing.returncode == 0
    assert [line.split()[0] for line in listing.stdout.splitlines()[:-1]] == bundled.names()
    assert "sphere" in bundled.names() and "textured" in bundled.names()
    assert pathlib.Path(mitsuba_phong.scene_path("sphere")).read_bytes() == \
        (SCENES / "sphere.xml").read_bytes()
    result = run("render", "sphere", "-D", "res=8", "--spp", 1, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "sphere.exr").is_file() and (tmp_path / "sphere.png").is_file()
    # a file named like a bundled scene is the one rendered (here: a 4x2 film)
    write(tmp_path / "sphere", MINIMAL.replace('value="8"/><integer name="height" value="8"/>',
                                             'value="4"/><integer name="height" value="2"/>')
          .format(body='<shape type="sphere"/>'))
    result = run("render", "sphere", "-o", tmp_path / "own.exr", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert tuple(mi.Bitmap(str(tmp_path / "own.exr")).size()) == (4, 2)
    (tmp_path / "sub").mkdir()
    own = write(tmp_path / "sub" / "mine.xml", MINIMAL.format(body='<shape type="sphere"/>'))
    assert run("render", own).returncode == 0
    assert (tmp_path / "sub" / "mine.exr").is_file()
    result = run("render", "nonesuch")
    assert result.returncode == 1 and "neither a scene file nor a bundled scene" in result.stderr
    with pytest.raises(ValueError, match="not a bundled scene; the bundled scenes are: ambient"):
        mitsuba_phong.scene_path("../scenes/sphere")


#: Runs the command line with a pause (it prints "paused" and sleeps) at one
#: point, so that a test can send a signal exactly there.
PAUSED = """
import builtins, sys, time

from mitsuba_phong import cli

where, argv = sys.argv[1], sys.argv[2:]


def pause():
    print("paused", flush=True)
    # short sleeps: a signal that lands on another thread (drjit's, tqdm's)
    # runs its Python handler only when the main thread next runs Python
    for _ in range(6000):
        time.sleep(0.05)


def paused_after(function, calls=1):
    done = []

    def wrapped(*args, **kwargs):
        if len(done) == calls - 1:
            pause()
        done.append(1)
        return function(*args, **kwargs)
    return wrapped


if where == "parse arguments":
    cli.parser = paused_after(cli.parser)
elif where == "import mitsuba":  # before Python imports it
    real_import = builtins.__import__

    def hooked(name, *args, **kwargs):
        if name == "mitsuba" and "mitsuba" not in sys.modules:
            builtins.__import__ = real_import
            pause()
        return real_import(name, *args, **kwargs)
    builtins.__import__ = hooked
elif where == "set the variant":  # where drjit starts its LLVM backend
    import mitsuba
    mitsuba.set_variant = paused_after(mitsuba.set_variant)
else:  # "write_exr" (its temporary file written) or "write_images N" (before the Nth)
    from mitsuba_phong import io
    if where == "write_exr":
        real_write_exr = io.write_exr

        def write_exr(*args):
            real_write_exr(*args)
            pause()
        io.write_exr = write_exr
    else:
        io.write_images = paused_after(io.write_images, int(where.split()[1]))
sys.exit(cli.main(argv))
"""


def signalled(where, signum, *args):
    """Run the CLI paused at ``where``, send ``signum`` there; returns the
    exit status and the lines of stderr that are not progress bars."""

    process = subprocess.Popen([sys.executable, "-c", PAUSED, where, *map(str, args)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in process.stdout:
        if line.strip() == "paused":
            break
    else:
        raise AssertionError(f"never paused at {where}: {process.communicate(timeout=300)}")
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=300)
    assert "Traceback" not in stderr, stderr
    # a message that shares a line with a progress bar fails here
    lines = [line for line in stderr.splitlines() if "mitsuba-phong" in line]
    return process.returncode, lines


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM", "SIGHUP"])
def test11_signal_while_writing_removes_the_temporary(tmp_path, name):
    """Ctrl-C, SIGTERM or SIGHUP once the EXR's temporary file is written: the
    temporaries removed, the earlier pair intact, one line, exit 128 + signum."""
    import signal

    signum = getattr(signal, name)
    out = tmp_path / "out.exr"
    out.write_bytes(b"earlier render")
    (tmp_path / "out.png").write_bytes(b"earlier preview")
    status, lines = signalled("write_exr", signum, "render", SCENES / "sphere.xml", "-D", "res=16",
                              "--spp", 1, "-o", out)
    by = "" if name == "SIGINT" else f" by {name}"
    assert (status, lines) == (128 + signum, [f"mitsuba-phong: interrupted{by}; no output written"])
    assert out.read_bytes() == b"earlier render"
    assert (tmp_path / "out.png").read_bytes() == b"earlier preview"
    assert sorted(os.listdir(tmp_path)) == ["out.exr", "out.png"]


@pytest.mark.parametrize("where", ["parse arguments", "import mitsuba", "set the variant"])
def test12_ctrl_c_during_start_up(tmp_path, where):
    import signal

    status, lines = signalled(where, signal.SIGINT, "render", SCENES / "sphere.xml",
                              "-o", tmp_path / "out.exr")
    assert (status, lines) == (130, ["mitsuba-phong: interrupted; no output written"])
    assert os.listdir(tmp_path) == []


def test13_interrupted_sweep_and_gallery_say_what_was_written(tmp_path):
    """Ctrl-C before the 4th frame of a sweep, before the 2nd figure of the
    gallery: the line names what was written, and the contact sheet's absence."""
    import signal

    scene = write(tmp_path / "s.xml", MINIMAL.format(body='<shape type="sphere"><bsdf '
                                                     'type="course_phong"/></shape>'))
    status, lines = signalled("write_images 4", signal.SIGINT, "sweep", scene, "--param", "shininess",
                              "--values", "1,2,3,4,5", "-o", tmp_path)
    frame = str(tmp_path / "s_shininess_{}.exr")
    assert (status, lines) == (130, [
        f"mitsuba-phong: interrupted; wrote 3 of 5 frames ({frame.format(1)} … {frame.format(3)}, "
        f"each with its .png preview); the contact sheet {tmp_path / 's_shininess_sheet.png'} "
        f"was not written"])
    assert sorted(os.listdir(tmp_path)) == sorted(["s.xml"] + [f"s_shininess_{v}.{e}" for v in (1, 2, 3)
                                                                 for e in ("exr", "png")])
    from mitsuba_phong.gallery import figures

    gallery = tmp_path / "gallery"
    gallery.mkdir()
    status, lines = signalled("write_images 2", signal.SIGINT, "gallery", gallery, "--res", 8,
                              "--spp", 1)
    assert (status, lines) == (130, [
        f"mitsuba-phong: interrupted; wrote 1 of {len(list(figures(8)))} figures ({gallery / 'ambient_flat.exr'}, with its "
        f".png preview); the contact sheet {gallery / 'gallery.png'} was not written"])
    assert sorted(os.listdir(gallery)) == ["ambient_flat.exr", "ambient_flat.png"]


def test14_full_disk_keeps_the_earlier_pair(tmp_path):
    """A 64 KiB tmpfs (mounting needs root): the new EXR does not fit. One
    line, the earlier EXR and PNG intact, no temporary left."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        out = disk / "out.exr"
        out.write_bytes(b"earlier render")
        (disk / "out.png").write_bytes(b"earlier preview")
        result = run("render", SCENES / "sphere_on_plane.xml", "-D", "res=128", "--spp", 1, "-o", out)
        assert result.returncode == 1, result.stderr
        assert said(result.stderr) == [
            f"mitsuba-phong: error: cannot write '{out}': No space left on device"]
        assert out.read_bytes() == b"earlier render"
        assert (disk / "out.png").read_bytes() == b"earlier preview"
        assert sorted(os.listdir(disk)) == ["out.exr", "out.png"]
    finally:
        subprocess.run(["umount", str(disk)], check=True)


def test15_failed_second_rename_undoes_the_first(mi, tmp_path):
    """A folder where the PNG preview goes: the EXR written first is taken
    back (the earlier one restored, or none left), one line naming the PNG."""
    import mitsuba_phong.io

    out = tmp_path / "out.exr"
    (tmp_path / "out.png").mkdir()
    with pytest.raises(IsADirectoryError) as error:
        mitsuba_phong.io.write_images(np.ones((4, 4, 3)), str(out))
    assert error.value.filename == str(tmp_path / "out.png")
    assert os.listdir(tmp_path) == ["out.png"]
    out.write_bytes(b"earlier render")
    result = run("render", SCENES / "sphere.xml", "-D", "res=8", "--spp", 1, "-o", out)
    assert result.returncode == 1
    assert said(result.stderr) == [
        f"mitsuba-phong: error: cannot write '{tmp_path / 'out.png'}': Is a directory"]
    assert out.read_bytes() == b"earlier render"
    assert sorted(os.listdir(tmp_path)) == ["out.exr", "out.png"]


@pytest.mark.parametrize("case", ["preview is a texture", "output links to the scene",
                                  "sweep frame is a $texture"])
def test16_output_that_is_an_input_is_refused(mi, tmp_path, case):
    """Before rendering: one line naming the output and the input it would
    overwrite; the input unchanged."""
    texture = tmp_path / "tex.png"
    mi.Bitmap(np.full((2, 2, 3), 0.5, np.float32)).convert(
        mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, srgb_gamma=True).write(str(texture))
    scene = write(tmp_path / "s.xml", MINIMAL.format(
        body='<shape type="sphere"><bsdf type="course_phong"><texture type="bitmap" '
             'name="diffuse_reflectance"><string name="filename" value="$tex"/></texture>'
             '</bsdf></shape>'))
    defines = ["-D", "tex=tex.png"]
    args, output, source = {
        "preview is a texture": (["render", scene, *defines, "-o", tmp_path / "tex.exr"], texture, texture),
        "output links to the scene": (["render", scene, *defines, "-o", tmp_path / "link.exr"],
                                      tmp_path / "link.exr", scene),
        "sweep frame is a $texture": (["sweep", scene, "-D", "tex=s_shininess_4.png", "--param",
                                       "shininess", "--values", "2,4", "-o", tmp_path],
                                      tmp_path / "s_shininess_4.png", tmp_path / "s_shininess_4.png"),
    }[case]
    (tmp_path / "link.exr").symlink_to(scene)
    if case.startswith("sweep"):
        texture.rename(output)
    before = {p: p.read_bytes() for p in (scene, output)}
    result = run(*args, cwd=tmp_path)
    assert result.returncode == 1
    assert said(result.stderr) == [
        f"mitsuba-phong: error: output '{output}' would overwrite '{source}', an input of the "
        f"render; choose another output name"]
    assert "rendering" not in result.stderr
    assert {p: p.read_bytes() for p in before} == before
def small_scene(mi, spp=1, width=8, height=8, pixel_format="rgb", aovs="", **film):
    return mi.load_dict({
        "type": "scene", "integrator": {"type": "course", "aovs": aovs},
        "sensor": {"type": "perspective",
                   "film": {"type": "hdrfilm", "width": width, "height": height,
                            "pixel_format": pixel_format, **film},
                   "sampler": {"type": "independent", "sample_count": spp}},
        "env": {"type": "hemisphere"}, "sphere": {"type": "sphere"}})


def test17_sample_counts_below_one_are_refused(mi):
    """rendering.render and sweep refuse spp < 1 and a sampler of 0 samples
    (Mitsuba: SIGFPE), before rendering anything."""
    from mitsuba_phong import rendering
    from mitsuba_phong.sweep import sweep

    for spp in (0, -1):
        with pytest.raises(ValueError, match=f"spp must be a positive integer, got {spp}"):
            rendering.render(small_scene(mi), spp=spp)
        with pytest.raises(ValueError, match=f"spp must be a positive integer, got {spp}"):
            next(sweep(small_scene(mi), "sky", [0.1], spp=spp))
    empty = small_scene(mi, spp=0)
    for call in (lambda: rendering.render(empty), lambda: rendering.render(empty, pixel_centers=True),
                 lambda: next(sweep(empty, "sky", [0.1]))):
        with pytest.raises(ValueError, match="the sampler's sample_count must be a positive integer, got 0"):
            call()
    assert rendering.render(empty, spp=2).shape == (8, 8, 3)  # spp given: the sampler's count unused


def test18_films_are_checked_before_anything_is_allocated(mi, monkeypatch, tmp_path, capsys):
    """Empty crop windows, films over drjit's 32-bit sizes and films that need
    more memory than is available are refused, by the library and the CLI,
    for both kinds of render; the message says what it needs and has."""
    from mitsuba_phong import cli, memory, rendering

    assert 0 < memory.available_memory() <= os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    with pytest.raises(ValueError, match="a 8×0 crop window; width, height, crop_width and crop_height"):
        rendering.render(small_scene(mi, crop_height=0))
    for pixel_centers in (False, True):
        with pytest.raises(ValueError, match=r"70000×70000 film with 3 channels needs arrays of "
                                             r"[\d,]+ values \(\d+ a pixel\), more than drjit's 32-bit"):
            rendering.render(small_scene(mi, width=70000, height=70000), pixel_centers=pixel_centers)
    # 8000² floats: film block (5 channels) + image (3) + 64M lanes of 10 bytes: 2.5 GiB;
    # pixel centres: image + lanes, 1.3 GiB
    monkeypatch.setattr(memory, "available_memory", lambda: 2 ** 30)
    big = small_scene(mi, width=8000, height=8000)
    for pixel_centers, gb in ((False, 2.5), (True, 1.3)):
        with pytest.raises(ValueError, match=f"8000×8000 film with 3 channels needs about {gb} GiB of "
                                             f"memory; this machine has 1.0 GiB available: render a "
                                             f"smaller film, a crop window"):
            rendering.render(big, pixel_centers=pixel_centers)
    assert rendering.render(small_scene(mi, spp=4)).shape == (8, 8, 3)  # small ones still render
    scene = write(tmp_path / "big.xml", MINIMAL.replace('value="8"', 'value="8000"').format(body=""))
    assert cli.main(["render", str(scene), "-o", str(tmp_path / "big.exr")]) == 1
    assert "needs about 2.5 GiB of memory; this machine has 1.0 GiB" in capsys.readouterr().err


@pytest.mark.parametrize("pixel_format", ["rgb", "rgba", "luminance", "luminance_alpha", "xyz", "xyza"])
def test19_every_pixel_format_with_aovs(mi, tmp_path, pixel_format):
    """The EXR's channels are the film's (R, G, B, A; Y; X, Y, Z; …) then the
    AOVs, each AOV the same values as in an rgb film's render."""
    import OpenEXR

    from mitsuba_phong import cli, rendering

    def render(fmt):
        scene = write(tmp_path / f"{fmt}.xml", MINIMAL.replace('<integrator type="course"/>',
                                                               '<integrator type="course"><string name="aovs" '
                                                               'value="all"/></integrator>').replace(
            '</film>', f'<string name="pixel_format" value="{fmt}"/></film>').format(
            body='<shape type="sphere"><point name="center" x="0" y="0" z="3"/></shape>'))
        assert cli.main(["render", str(scene), "-o", str(tmp_path / f"{fmt}.exr")]) == 0
        assert (tmp_path / f"{fmt}.png").exists()
        with OpenEXR.File(str(tmp_path / f"{fmt}.exr"), separate_channels=True) as exr:
            return {name: c.pixels for name, c in exr.channels().items()}

    channels, rgb = render(pixel_format), render("rgb")
    base = {"rgb": "RGB", "rgba": "RGBA", "luminance": "Y", "luminance_alpha": "YA",
            "xyz": "XYZ", "xyza": "XYZA"}[pixel_format]
    aovs = set(rgb) - set("RGB")
    assert len(aovs) == 18 and set(channels) == set(base) | aovs
    assert rendering.reproducible(mi.load_file(str(tmp_path / "rgb.xml")))  # so: bit for bit
    for name in aovs:
        np.testing.assert_array_equal(channels[name], rgb[name])
    if "A" in base:
        alpha = channels["A"]  # coverage: 1 inside the sphere's outline, less across it
        assert 0.0 <= alpha.min() < 0.5 and 0.999 < alpha.max() <= 1.0 + 1e-6


def test20_only_hdrfilm_pixel_formats_are_written(mi):
    import mitsuba_phong.io

    with pytest.raises(ValueError, match="a IndependentSampler cannot be written as EXR; use an hdrfilm"):
        mitsuba_phong.io.pixel_format(mi.load_dict({"type": "independent"}))


def test21_version_and_help_say_what_the_tool_is():
    """--version is the package's one version (pyproject reads it from
    mitsuba_phong.__version__); --help starts with what the tool does and
    ends with the exit statuses."""
    import importlib.metadata

    import mitsuba_phong

    result = run("--version")
    assert result.returncode == 0 and result.stdout.strip() == f"mitsuba-phong {mitsuba_phong.__version__}"
    assert importlib.metadata.version("mitsuba-phong") == mitsuba_phong.__version__
    result = run("--help")
    assert result.returncode == 0
    assert "The classic course lighting model" in result.stdout
    assert "exit status: 0 success, 1 error, 2 usage, 3 a --target-error render" in result.stdout


def test22_an_output_folder_that_refuses_files_is_found_before_rendering(mi, tmp_path):
    """/proc accepts no new files, although its permissions say root may
    write: the command fails before it renders (no 'rendering' line), naming
    the folder, not a temporary file."""
    result = run("render", SCENES / "sphere.xml", "-D", "res=8", "-o", "/proc/x.exr")
    assert result.returncode == 1 and "rendering" not in result.stderr
    assert result.stderr.startswith("mitsuba-phong: error: output folder '/proc' is not writable: ")
    assert ".x.exr." not in result.stderr
    # and from Python: the OSError names the file asked for, not a temporary
    import numpy as np

    from mitsuba_phong import io

    with pytest.raises(OSError) as error:
        io.write_images(np.zeros((2, 2, 3), np.float32), "/proc/x.exr")
    assert error.value.filename == "/proc/x.exr"


def test24_the_python_writers_refuse_what_the_command_line_refuses(mi, tmp_path):
    """io.write_images refuses a name not ending in .exr (before: "x.png"
    became an EXR written over by its own preview), a folder, a pixel format
    Mitsuba does not name, an image that is not (height, width, channels)."""
    from mitsuba_phong import io

    (tmp_path / "dir.exr").mkdir()
    image = np.ones((2, 2, 3), np.float32)
    for args, message in [((str(tmp_path / "x.png"),), "must end in .exr (a PNG preview is written beside it)"),
                          ((str(tmp_path / "dir.exr"),), "is a folder; give a file name ending in .exr"),
                          ((str(tmp_path / "x.exr"), (), "rgbx"), "pixel_format must be one of rgb, rgba")]:
        with pytest.raises(ValueError, match=re.escape(message)):
            io.write_images(image, *args)
    with pytest.raises(ValueError, match=re.escape("must be (height, width, channels)")):
        io.write_images(np.ones((2, 2)), str(tmp_path / "x.exr"))
    assert sorted(os.listdir(tmp_path)) == ["dir.exr"]


def test25_samplers_and_target_errors(mi, tmp_path):
    """--sampler puts a sampler in the scene and --spp is rounded for it with
    a note (stratified: 10 -> 16); --target-error renders until the estimate
    is below it and says what it did."""
    out = tmp_path / "s.exr"
    result = run("render", "sphere", "-o", out, "-D", "res=16", "--sampler", "stratified", "--spp", "10")
    assert result.returncode == 0, result.stderr
    assert ("note: sampler 'stratified' takes square counts (1, 4, 9, 16, …): 10 samples per pixel "
            "rounded up to 16") in result.stderr
    result = run("render", "sphere", "-o", out, "-D", "res=16", "--target-error", "0.02")
    assert result.returncode == 0, result.stderr
    assert re.search(r"estimated RMS error \S+ \(target 0.02\) with the multijitter sampler, \d+ samples "
                     r"per pixel in \d+ rounds?, ", result.stderr), result.stderr
    result = run("render", "sphere", "-o", out, "-D", "res=16", "--target-error", "0.02", "--adaptive")
    assert result.returncode == 0, result.stderr
    assert re.search(r"\(target 0.02\) with the adaptive multijitter sampler, [\d.]+ samples per pixel",
                     result.stderr), result.stderr
    assert np.array(mi.Bitmap(str(out))).shape == (16, 16, 3)
    # a target no sample count reaches (the smallest allowed): the image is
    # written, the line says the lab cannot vouch and why, exit status 3
    result = run("render", "sphere", "-o", out, "-D", "res=4", "--target-error", "1e-12")
    assert result.returncode == 3, result.stderr
    assert "cannot vouch for RMS error 1e-12" in result.stderr and out.exists()
