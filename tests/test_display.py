"""Display transforms (mitsuba_phong.display): the 8-bit values of the PNG
previews, contact sheets and the gallery under --display srgb|shader, and
EXRs that stay linear whatever the display.

Expectations come from the formulas, not from the code under test:
shader round(255·clamp(x, 0, 1)); sRGB 255·OETF(clamp(x, 0, 1)) with the
OETF 12.92·x up to 0.0031308, 1.055·x^(1/2.4) − 0.055 above, rounded down
or up by Mitsuba's dithering (so compared pixel by pixel within one, and
on average over a flat area)."""

import pathlib
import subprocess
import sys

import numpy as np
import pytest

SCENES = pathlib.Path(__file__).parent.parent / "scenes"
GOLD = (1.0, 0.71, 0.29)  # the metal-vs-plastic figure's diffuse colour


def shader_8bit(x):
    """round(255·clamp(x, 0, 1)), in float64 (exact for float32 x)."""
    return np.round(255.0 * np.clip(np.asarray(x, np.float64), 0.0, 1.0))


def srgb_unrounded(x):
    """255·OETF(clamp(x, 0, 1)), before quantization."""
    x = np.clip(np.asarray(x, np.float64), 0.0, 1.0)
    return 255.0 * np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


def png(mi, path):
    return np.array(mi.Bitmap(str(path))).astype(np.float64)


def run(*args):
    return subprocess.run([sys.executable, "-m", "mitsuba_phong", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def test01_flat_gold_by_each_display(mi, tmp_path):
    """A flat gold image: shader gives (255, 181, 74) everywhere, sRGB the
    pale cream around (255, 219.2, 146.6); the EXRs are the same bytes."""
    from mitsuba_phong import io
    from mitsuba_phong.display import SHADER, SRGB

    image = np.broadcast_to(np.array(GOLD, np.float32), (64, 64, 3))
    paths = {d: io.write_images(image, str(tmp_path / f"{d.name}.exr"), display=d) for d in (SRGB, SHADER)}
    shader = png(mi, paths[SHADER][1])
    np.testing.assert_array_equal(shader, np.broadcast_to(shader_8bit(np.float32(GOLD)), shader.shape))
    assert tuple(shader[0, 0]) == (255, 181, 74)  # the formula's value, spelled out
    srgb, expected = png(mi, paths[SRGB][1]), srgb_unrounded(np.float32(GOLD))
    assert np.all(np.abs(srgb - expected) < 1)  # floor or ceil
    np.testing.assert_allclose(srgb.mean(axis=(0, 1)), expected, atol=0.02)  # dithered, not biased
    assert pathlib.Path(paths[SRGB][0]).read_bytes() == pathlib.Path(paths[SHADER][0]).read_bytes()
    # the default is sRGB, written as before the option existed: Mitsuba's conversion
    default = io.write_images(image, str(tmp_path / "default.exr"))
    stream = mi.MemoryStream()
    mi.Bitmap(np.ascontiguousarray(image)).convert(
        mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, srgb_gamma=True).write(stream, mi.Bitmap.FileFormat.PNG)
    assert pathlib.Path(default[1]).read_bytes() == pathlib.Path(paths[SRGB][1]).read_bytes() \
        == bytes(stream.raw_buffer())


def test02_shader_clamps_rounds_and_converts_the_pixel_format(mi, tmp_path):
    """Below 0, above 1, NaN and the one tie (0.5 → 127.5 → 128), and a
    luminance film (Y replicated to R, G, B)."""
    from mitsuba_phong import io
    from mitsuba_phong.display import SHADER

    values = np.array([-1.0, 0.0, 0.3 / 255, 0.5, 0.71, 1.0, 3.0, np.inf, np.nan], np.float32)
    _, path = io.write_images(np.repeat(values[None, :, None], 3, axis=2), str(tmp_path / "a.exr"),
                              display=SHADER)
    expected = shader_8bit(np.nan_to_num(values, nan=0.0))  # NaN as 0, as D3D's rule for UNORM
    np.testing.assert_array_equal(png(mi, path)[0], np.repeat(expected[:, None], 3, axis=1))
    _, path = io.write_images(np.full((2, 2, 2), [0.29, 1.0], np.float32), str(tmp_path / "y.exr"),
                              pixel_format="ya", display=SHADER)
    np.testing.assert_array_equal(png(mi, path), np.full((2, 2, 3), shader_8bit(np.float32(0.29))))


def test03_contact_sheet_honours_the_display(mi, tmp_path):
    """The centre of one flat gold tile is the display's colour."""
    from mitsuba_phong import io
    from mitsuba_phong.display import SHADER, SRGB

    image = np.broadcast_to(np.array(GOLD, np.float32), (32, 32, 3))
    for display, expected, tolerance in ((SHADER, shader_8bit(np.float32(GOLD)), 0),
                                         (SRGB, srgb_unrounded(np.float32(GOLD)), 1)):
        sheet = tmp_path / f"{display.name}.png"
        io.contact_sheet([image], str(sheet), ["gold"], display=display)
        pixels = png(mi, sheet)
        centre = pixels[pixels.shape[0] // 2, pixels.shape[1] // 2, :3]
        assert np.all(np.abs(centre - expected) <= tolerance), (display, centre, expected)


def test04_named_lookup_and_the_command_line_refusal():
    """An unknown name: a ValueError naming the choices; on the command line
    (every command that writes previews) exit status 2 and that line."""
    from mitsuba_phong.display import DISPLAYS, SHADER, named

    assert named("shader") is SHADER and list(DISPLAYS) == ["srgb", "shader"]
    with pytest.raises(ValueError, match=r"^unknown display 'gl'; choose from srgb, shader$"):
        named("gl")
    for command in (["render", SCENES / "sphere.xml"], ["sweep", SCENES / "sphere.xml", "--param", "s",
                                                        "--values", "1"], ["gallery", "."]):
        result = run(*command, "--display", "gl")
        assert result.returncode == 2
        assert result.stderr.splitlines()[-1] == (f"mitsuba-phong {command[0]}: error: argument --display: "
                                                  f"unknown display 'gl'; choose from srgb, shader")


def test05_render_and_sweep_flag(mi, tmp_path):
    """The PNG is the EXR by the display (shader: round(255·clamp) of each
    EXR value, exactly); the EXR does not depend on it. The sweep's frames
    and sheet too."""
    scene = SCENES / "sphere.xml"
    for name in ("srgb", "shader"):
        result = run("render", scene, "-D", "res=16", "--spp", 1, "-o", tmp_path / f"{name}.exr",
                     "--display", name)
        assert result.returncode == 0, result.stderr
    exr = np.array(mi.Bitmap(str(tmp_path / "shader.exr")))
    assert (tmp_path / "shader.exr").read_bytes() == (tmp_path / "srgb.exr").read_bytes()
    np.testing.assert_array_equal(png(mi, tmp_path / "shader.png"), shader_8bit(exr))
    assert np.all(np.abs(png(mi, tmp_path / "srgb.png") - srgb_unrounded(exr)) < 1)
    assert not np.array_equal(png(mi, tmp_path / "shader.png"), png(mi, tmp_path / "srgb.png"))
    result = run("sweep", scene, "-D", "res=8", "--spp", 1, "--param", "shininess", "--values", "4,16",
                 "-o", tmp_path, "--display", "shader")
    assert result.returncode == 0, result.stderr
    frame = np.array(mi.Bitmap(str(tmp_path / "sphere_shininess_4.exr")))
    np.testing.assert_array_equal(png(mi, tmp_path / "sphere_shininess_4.png"), shader_8bit(frame))
    assert (tmp_path / "sphere_shininess_sheet.png").exists()


def test06_gallery_flag(mi, tmp_path):
    """--display shader through the gallery at 16², 1 spp: each figure's PNG
    is its EXR by the shader display (about 1.5 s)."""
    result = run("gallery", tmp_path, "--res", 16, "--spp", 1, "--display", "shader")
    assert result.returncode == 0, result.stderr
    for stem in ("gold_metal", "gold_plastic", "ambient_flat"):
        exr = np.array(mi.Bitmap(str(tmp_path / f"{stem}.exr")))
        np.testing.assert_array_equal(png(mi, tmp_path / f"{stem}.png"), shader_8bit(exr))
    assert (tmp_path / "gallery.png").exists()
