"""The render writer (mitsuba_phong.io.write_images / write_checked): every
integrator's channels by their real names, and bad arguments refused by
name before anything is written.

Expectations come from Mitsuba's own outputs (the rendered tensor, the
film's channel names), not from the code under test."""

import os
import re

import numpy as np
import pytest


def exr_channels(path):
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as exr:
        return {name: np.array(channel.pixels) for name, channel in exr.channels().items()}


def aov_scene(mi, nested, pixel_format="rgb"):
    """A sphere under a constant light seen by Mitsuba's ``aov`` integrator
    (depth and shading normal) with the integrators ``nested`` in it."""
    integrator = {"type": "aov", "aovs": "dd:depth,nn:sh_normal"}
    integrator.update({name: {"type": kind} for name, kind in nested})
    return mi.load_dict({
        "type": "scene", "integrator": integrator,
        "sensor": {"type": "perspective", "to_world": mi.ScalarTransform4f().look_at([0, 0, 5], [0, 0, 0], [0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": 8, "height": 8, "pixel_format": pixel_format,
                            "rfilter": {"type": "box"}}},
        "shape": {"type": "sphere", "bsdf": {"type": "diffuse"}}, "light": {"type": "constant"}})


@pytest.mark.parametrize("nested, pixel_format", [([("inner", "path")], "rgb"), ([("inner", "path")], "rgba"),
                                                  ([], "rgb"), ([("a", "path"), ("b", "direct")], "rgb")],
                         ids=["path nested", "rgba", "none nested", "two nested"])
def test01_mitsubas_aov_integrator_is_written_channel_by_channel(mi, tmp_path, nested, pixel_format):
    """Mitsuba's aov integrator renders each nested integrator's image, then
    its own AOVs (not the NAME.R/G/B/A its aov_names() begin with): the EXR
    holds each of them under its name (before: "at least 8 channels ... got
    (16, 16, 4)", a traceback), the first nested integrator's colour as R, G,
    B; without one nested, only the AOVs."""
    from mitsuba_phong import io

    scene = aov_scene(mi, nested, pixel_format)
    image = np.array(mi.render(scene, spp=1))
    exr, png = io.write_checked(image, str(tmp_path / "a.exr"), scene.integrator().aov_names(),
                                io.pixel_format(scene.sensors()[0].film()))
    channels = exr_channels(exr)
    colour = list(pixel_format.upper()) if nested else []
    later = [f"{name}.{c}" for name, _ in nested[1:] for c in pixel_format.upper()]
    expected = colour + later + ["dd.T", "nn.X", "nn.Y", "nn.Z"]
    assert sorted(channels) == sorted(expected) and image.shape[-1] == len(expected)
    for k, name in enumerate(expected):
        np.testing.assert_array_equal(channels[name], image[..., k], err_msg=name)
    centre = channels["dd.T"][4, 4]
    assert 3.9 < centre < 4.1  # the sphere's front, 4 units from the eye
    assert os.path.isfile(png)


def test02_aov_names_that_collide_or_are_empty_are_refused(mi, tmp_path):
    """An AOV named like a colour channel wrote over it in the EXR (R, G read
    back 4, 5 while the PNG kept the colour); repeated and empty names are
    refused alike, and nothing is written."""
    from mitsuba_phong import io

    image = np.array([[[1.0, 2.0, 3.0, 4.0, 5.0]]], np.float32)
    for names, pixel_format, message in [
            (["R", "G"], "rgb", "the AOV name 'R' is a colour channel of the pixel format rgb (R, G, B)"),
            (["A", "x"], "rgba", "the AOV name 'A' is a colour channel of the pixel format rgba"),
            (["x.T", "x.T"], "rgb", "the AOV name 'x.T' is given 2 times"),
            (["x", ""], "rgb", "every AOV name must be a non-empty string, got ''"),
            ("xy", "rgb", "aov_names must be a list of channel names, got the string 'xy'")]:
        with pytest.raises(ValueError, match=re.escape(message)):
            io.write_images(image[..., :3 + len(names)], str(tmp_path / "x.exr"), names, pixel_format)
    assert os.listdir(tmp_path) == []
    io.write_images(image, str(tmp_path / "x.exr"), ["d.R", "d.G"])
    channels = exr_channels(tmp_path / "x.exr")
    assert [float(channels[n][0, 0]) for n in ("R", "G", "B", "d.R", "d.G")] == [1, 2, 3, 4, 5]


def test03_an_image_without_pixels_is_refused_by_name(mi, tmp_path):
    """A 0x0 (or 0-wide) image: one ValueError, not "libpng error"."""
    from mitsuba_phong import io

    for shape in [(0, 0, 3), (4, 0, 3), (2, 2, 0)]:
        with pytest.raises(ValueError, match=re.escape(f"the image has no pixels (the shape {shape})")):
            io.write_images(np.zeros(shape, np.float32), str(tmp_path / "x.exr"))
    assert os.listdir(tmp_path) == []


def test04_paths_as_bytes_and_pathlike_are_taken(mi, tmp_path):
    """A bytes path was refused as "must end in .exr" although it did; bytes,
    pathlib paths and str write the same pair, returned as str."""
    from mitsuba_phong import io

    image = np.full((2, 2, 3), 0.5, np.float32)
    for path in (os.fsencode(tmp_path / "b.exr"), tmp_path / "p.exr"):
        exr, png = io.write_checked(image, path)
        assert exr == os.fsdecode(path) and png == exr[:-4] + ".png"
        assert os.path.isfile(exr) and os.path.isfile(png)
    with pytest.raises(ValueError, match=re.escape("must end in .exr")):
        io.write_images(image, os.fsencode(tmp_path / "b.png"))


AOV_SCENE = """<scene version="3.0.0">
  <integrator type="aov"><string name="aovs" value="dd:depth"/><integrator type="path"/></integrator>
  <sensor type="perspective"><transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
    <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film></sensor>
  <shape type="sphere"><bsdf type="diffuse"/></shape>
  <emitter type="constant"/>
</scene>"""


def test05_the_command_line_renders_mitsubas_aov_integrator(mi, tmp_path):
    """The issue's scene: `mitsuba-phong render` wrote no file and printed a
    ValueError traceback ("at least 8 channels ... got (16, 16, 4)"); now
    the pair, the EXR with R, G, B and dd.T."""
    import subprocess
    import sys

    (tmp_path / "aov.xml").write_text(AOV_SCENE)
    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "render", str(tmp_path / "aov.xml"),
                             "-o", str(tmp_path / "aov.exr")], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    channels = exr_channels(tmp_path / "aov.exr")
    assert sorted(channels) == ["B", "G", "R", "dd.T"]
    assert 3.9 < channels["dd.T"][8, 8] < 4.1 and channels["R"][8, 8] > 0
    assert (tmp_path / "aov.png").is_file()
