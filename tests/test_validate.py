"""The validation gate: the same one-line refusal whichever way a value comes
(XML, dict, -D, sweep, params.update), and no bad value reaches an image."""

import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

import helpers as h

SCENES = pathlib.Path(__file__).parent.parent / "scenes"
NAN, INF = float("nan"), float("inf")


def sphere_scene(mi, res=8):
    return mi.load_file(str(SCENES / "sphere.xml"), res=str(res), spp="1")


def render(mi, scene):
    return np.array(mi.render(scene, spp=1))


def cause(error):
    """Errors raised inside mi.render arrive wrapped: the plugin's is the cause."""
    return str(error.__cause__ or error)


@pytest.mark.parametrize("key, value, message", [
    ("sphere.bsdf.shininess", NAN, "course_phong: 'shininess' must be a finite number >= 0 and <= 1e+06, got nan"),
    ("sphere.bsdf.shininess", -1.0, "course_phong: 'shininess' must be a finite number >= 0 and <= 1e+06, got -1.0"),
    ("sphere.bsdf.shininess", 1e7, "course_phong: 'shininess' must be a finite number >= 0 and <= 1e+06"),
    ("sphere.bsdf.diffuse_reflectance.value", [NAN, 0, 0],
     "course_phong: 'diffuse_reflectance' must be a colour with finite channels >= 0 and <= 1e+06, got [nan, 0.0, 0.0]"),
    ("sphere.bsdf.specular_reflectance.value", [0, -1, 0], "course_phong: 'specular_reflectance' must be a colour"),
    ("environment.sky", [INF, 0, 0], "hemisphere: 'sky' must be a colour with finite channels >= 0 and <= 1e+09, got [inf, 0.0, 0.0]"),
    ("environment.ground", [-1, 0, 0], "hemisphere: 'ground' must be a colour with finite channels"),
    ("environment.up", [0, 0, 0], "hemisphere: 'up' must be a finite non-zero vector, got [0.0, 0.0, 0.0]"),
])
def test01_params_update_refuses_and_keeps_the_previous_value(mi, key, value, message):
    """params.update() passes the constructor's checks; a refused value is
    replaced by the last accepted one, so the next render is the same image."""
    scene = sphere_scene(mi)
    before = render(mi, scene)
    params = mi.traverse(scene)
    params[key] = type(params[key])(value)
    with pytest.raises(ValueError) as info:
        params.update()
    assert message in str(info.value) and "\n" not in str(info.value)
    h.assert_same_pixels(scene, 1, render(mi, scene), before)


def test02_shading_model_parameters_pass_the_gate(mi):
    bsdf = mi.load_dict({"type": "shading_model", "model": "oren_nayar"})
    params = mi.traverse(bsdf)
    params["diffuse_reflectance.value"] = mi.Float(NAN)
    with pytest.raises(ValueError, match="shading_model \\(oren_nayar\\): 'diffuse_reflectance' must be a colour"):
        params.update()
    with pytest.raises(Exception, match="shading_model \\(toon\\): 'threshold' must be a finite number >= -1 and <= 1, got nan"):
        mi.load_dict({"type": "shading_model", "model": "toon", "threshold": NAN})


@pytest.mark.parametrize("key, value, message", [
    ("light.intensity.value", [NAN, 1, 1], "point light 'light': 'intensity' must be a colour with finite channels"),
    ("light.intensity.value", [INF, 1, 1], "point light 'light': 'intensity' must be a colour"),
    ("light.intensity.value", [-1, 1, 1], "point light 'light': 'intensity' must be a colour with finite channels >= 0"),
    ("light.intensity.value", [2e9, 1, 1], "and <= 1e+09, got [2000000000.0, 1.0, 1.0]"),
    ("light.position", [NAN, 4, 5], "point light 'light': 'position' must be a point with finite coordinates"),
    ("light.position", [1e20, 4, 5], "point light 'light': 'position' must be a point with finite coordinates >= -1e+15 and <= 1e+15"),
    ("camera.x_fov", NAN, "sensor 'camera': 'fov' must be a field of view in degrees > 0 and <= 180, got nan"),
])
def test03_course_checks_mitsubas_lights_and_sensor_when_it_traces(mi, key, value, message):
    """Mitsuba's point light and perspective sensor take NaN, infinite and
    negative values; the course integrator refuses them at render time."""
    scene = sphere_scene(mi)
    params = mi.traverse(scene)
    params[key] = type(params[key])(value)
    params.update()
    with pytest.raises(Exception) as info:
        mi.render(scene, spp=1)
    assert message in cause(info.value)


CLI_SCENE = """<scene version="3.0.0">
    <default name="intensity" value="1"/>
    <default name="fov" value="40"/>
    <default name="x" value="3"/>
    <integrator type="direct"/>
    <sensor type="perspective" id="camera">
        <float name="fov" value="$fov"/>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
        <sampler type="independent"><integer name="sample_count" value="1"/></sampler>
    </sensor>
    <emitter type="point" id="light">
        <point name="position" x="$x" y="4" z="5"/><rgb name="intensity" value="$intensity"/>
    </emitter>
    <shape type="sphere"><transform name="to_world"><translate z="4"/></transform>
        <bsdf type="{bsdf}"/></shape>
</scene>
"""


def run(*args):
    return subprocess.run([sys.executable, "-m", "mitsuba_phong", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("define, message", [
    ("intensity=nan", "point light 'light': 'intensity' must be a colour with finite channels"),
    ("intensity=-1", "point light 'light': 'intensity' must be a colour with finite channels >= 0"),
    ("x=inf", "point light 'light': 'position' must be a point with finite coordinates"),
    ("fov=nan", "sensor 'camera': 'fov' must be a field of view in degrees > 0 and <= 180, got nan"),
])
def test04_cli_checks_mitsubas_plugins_for_any_integrator(tmp_path, define, message):
    """-D values reach Mitsuba's own plugins unchecked; the command line
    checks them after loading, whichever integrator renders (here `direct`)."""
    scene = tmp_path / "s.xml"
    scene.write_text(CLI_SCENE.format(bsdf="course_phong"))
    result = run("render", scene, "-o", tmp_path / "s.exr", "-D", define)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1 and len(lines) == 1 and message in lines[0], result.stderr
    assert not (tmp_path / "s.exr").exists()


def test05_cli_reports_non_finite_pixels_and_exits_1(tmp_path):
    """Mitsuba's own `diffuse` takes a NaN reflectance (the gate covers the
    lab's plugins and the lights and sensor it reads): the command says how
    many pixels are bad and where the first is, writes the image beside the
    output for inspection and leaves an earlier output as it was."""
    scene = tmp_path / "s.xml"
    scene.write_text(CLI_SCENE.format(bsdf="diffuse").replace(
        '<bsdf type="diffuse"/>', '<bsdf type="diffuse"><rgb name="reflectance" value="nan"/></bsdf>'))
    (tmp_path / "s.exr").write_bytes(b"earlier render")
    result = run("render", scene, "-o", tmp_path / "s.exr")
    lines = [line for line in result.stderr.strip().splitlines()  # what runs may be said there too
             if not line.startswith(("rendering ", "note: "))]
    assert result.returncode == 1 and len(lines) == 1, result.stderr
    assert "pixels are not finite (NaN or infinite), the first at x=" in lines[0]
    assert f"written to {tmp_path / 's.nonfinite.exr'} for inspection" in lines[0]
    assert (tmp_path / "s.exr").read_bytes() == b"earlier render"
    assert (tmp_path / "s.nonfinite.exr").exists() and (tmp_path / "s.nonfinite.png").exists()


def test06_sweep_values_pass_the_gate_before_the_first_frame(mi):
    """A bad value anywhere in a sweep is refused before anything renders, for
    the lab's plugins and for Mitsuba's light alike; the scene is left as it was."""
    from mitsuba_phong.sweep import sweep

    scene = sphere_scene(mi)
    before = render(mi, scene)
    for name, values, message in [
            ("shininess", [4.0, NAN], "sweep: course_phong: 'shininess' must be a finite number"),
            ("light.position", [[0, 4, 5], [0, NAN, 5]], "sweep: point light 'light': 'position'"),
            ("light.intensity.value", [1.0, -2.0], "sweep: point light 'light': 'intensity'")]:
        with pytest.raises(ValueError, match=message):  # by sweep() itself, before it returns its frames
            sweep(scene, name, values)
    h.assert_same_pixels(scene, 1, render(mi, scene), before)


def test07_the_largest_allowed_values_stay_finite(mi):
    """The bounds are what keeps the model's products inside float32: the
    largest reflectances, light and shininess, with the energy normalization
    and the inverse square of a light close to the surface, give finite
    pixels (the bounds' arithmetic is in mitsuba_phong.validate)."""
    from mitsuba_phong import validate

    top = validate.MAX_REFLECTANCE
    for falloff in ["none", "inverse_square"]:
        scene = mi.load_dict({
            "type": "scene", "integrator": {"type": "course", "falloff": falloff},
            "sensor": {"type": "perspective", "film": {"type": "hdrfilm", "width": 16, "height": 16},
                       "to_world": mi.ScalarTransform4f().look_at([0, 0, 3], [0, 0, 0], [0, 1, 0])},
            "sphere": {"type": "sphere", "bsdf": {
                "type": "course_phong", "normalization": "energy", "shininess": validate.MAX_SHININESS,
                "diffuse_reflectance": {"type": "uniform", "value": top},
                "specular_reflectance": {"type": "uniform", "value": top}}},
            "light": {"type": "point", "position": [0, 0, 1 + 2e-6],
                      "intensity": {"type": "rgb", "value": [validate.MAX_RADIANCE] * 3}},
            "env": {"type": "hemisphere", "sky": [validate.MAX_RADIANCE] * 3,
                    "ground": [validate.MAX_RADIANCE] * 3}})
        image = render(mi, scene)
        assert np.all(np.isfinite(image)) and image.max() > validate.MAX_RADIANCE, falloff


@pytest.mark.parametrize("distance", [4.3e9, 1e15])
def test08_a_light_anywhere_inside_the_bounds_shines_as_the_formula_says(mi, distance):
    """falloff="none": brightness does not depend on the light's distance, up
    to the largest allowed coordinate (the light straight above the eye:
    N·L = V·R = 1 where the axis meets the sphere, so that pixel is tex·c +
    spec·c plus the ambient)."""
    from mitsuba_phong import validate

    assert distance <= validate.MAX_COORDINATE
    scene = mi.load_dict({
        "type": "scene", "integrator": {"type": "course"},
        "sensor": {"type": "perspective", "fov": 10,
                   "film": {"type": "hdrfilm", "width": 9, "height": 9, "rfilter": {"type": "box"}},
                   "sampler": {"type": "stratified", "sample_count": 1, "jitter": False},
                   "to_world": mi.ScalarTransform4f().look_at([0, 0, 3], [0, 0, 0], [0, 1, 0])},
        "sphere": {"type": "sphere", "bsdf": {"type": "course_phong", "shininess": 4.0}},
        "light": {"type": "point", "position": [0, 0, distance]}})
    image = render(mi, scene)
    assert np.all(np.isfinite(image))
    # tex 0.5, spec 1, c 1; the centre pixel's normal is within 1e-3 of the axis
    np.testing.assert_allclose(image[4, 4], 1.5, rtol=2e-3)


def test09_a_bound_itself_is_allowed_after_float32_rounding(mi):
    """oren_nayar's roughness may be 1.6, its upper bound: stored as the
    float32 1.600000024, it still passes the gate on params.update()."""
    bsdf = mi.load_dict({"type": "shading_model", "model": "oren_nayar", "roughness": 1.6})
    params = mi.traverse(bsdf)
    params["roughness"] = mi.Float(1.6)
    params.update()
    params["roughness"] = mi.Float(1.7)
    with pytest.raises(ValueError, match="'roughness' must be a finite number >= 0 and <= 1.6, got 1.7"):
        params.update()


def test10_found_by_trying_to_break_it(mi, tmp_path):
    """What a hostile review found, each now refused or right: the file for
    inspection of a non-finite render may not overwrite an input; an `up` of
    1e20 or 1e-20 is the same direction as (0, 1, 0); a value of another
    width; NaN clip distances and shape transforms; a colour parameter swept
    by its name."""
    from mitsuba_phong.sweep import parameter_keys

    scene_file = tmp_path / "o.nonfinite.exr"
    scene_file.write_text((SCENES / "sphere.xml").read_text())
    result = run("render", scene_file, "-D", "res=8", "-D", "spp=1", "-o", tmp_path / "o.exr")
    assert result.returncode == 1 and "would overwrite" in result.stderr, result.stderr
    assert scene_file.read_text() == (SCENES / "sphere.xml").read_text()

    scene = sphere_scene(mi)
    params = mi.traverse(scene)
    reference = render(mi, scene)
    for up in ([0, 1e20, 0], [0, 1e-20, 0], [0, 3.4e38, 0], [0, 2e-38, 0], [1e-30, 1, 0]):
        params["environment.up"] = mi.Vector3f(up)
        params.update()
        np.testing.assert_allclose(render(mi, scene), reference, rtol=1e-6, atol=1e-7)
    params["environment.up"] = mi.Vector3f(0, 1e-39, 0)  # below float32's normal numbers
    with pytest.raises(ValueError, match="'up' must be a finite non-zero vector"):
        params.update()
    params["sphere.bsdf.shininess"] = mi.Float([1.0, 2.0])
    with pytest.raises(ValueError, match="'shininess' must keep its 1 value"):
        params.update()
    for key, value, message in [("camera.near_clip", NAN, "sensor 'camera': 'near_clip' must be a distance > 0"),
                                ("sphere.to_world", mi.Transform4f().scale(NAN),
                                 "shape 'sphere': 'to_world' must be a transform with finite entries")]:
        scene = sphere_scene(mi)
        params = mi.traverse(scene)
        params[key] = value
        params.update()
        with pytest.raises(Exception) as info:
            mi.render(scene, spp=1)
        assert message in cause(info.value)
    tinted = mi.load_dict({"type": "scene", "s": {"type": "sphere", "bsdf": {
        "type": "shading_model", "model": "cool_warm"}}})
    colour = [k for k in mi.traverse(tinted).keys() if k.endswith(".value")][0].split(".")[-2]
    assert parameter_keys(tinted, colour) == [k for k in mi.traverse(tinted).keys()
                                              if k.endswith(f".{colour}.value")]


def test12_every_key_a_sweep_takes_is_checked_or_refused_by_name(mi):
    """A film's size (Mitsuba rendered 2×2 for 2.7 and labelled it 2.7) and a
    light's sampling weight are refused by name; a singular camera or shape matrix
    (a black image, exit 0) and a NaN in Mitsuba's own diffuse BSDF are
    refused as values, before any frame."""
    from mitsuba_phong.sweep import sweep

    scene = sphere_scene(mi)
    singular = mi.ScalarTransform4f(np.diag([1.0, 1.0, 1.0, 0.0]))  # Mitsuba's camera takes it: black
    for name, values, message in [
            ("camera.film.size", [[8, 8]], "'camera.film.size' is not a parameter the lab checks"),
            ("light.sampling_weight", [2.0], "'light.sampling_weight' is not a parameter the lab checks"),
            ("camera.to_world", [singular], "sensor 'camera': 'to_world' must be an invertible affine transform"),
            ("sphere.to_world", [mi.ScalarTransform4f().scale([1.0, 0.0, 1.0])],
             "shape 'sphere': 'to_world' must be an invertible affine transform")]:
        with pytest.raises(ValueError, match=re.escape(f"sweep: {message}")):
            sweep(scene, name, values)
    diffuse = mi.load_dict(h.scene(mi, [{"type": "sphere", "bsdf": {"type": "diffuse", "reflectance": h.rgb([0.5] * 3)}}],
                                   width=8, height=8))
    with pytest.raises(ValueError, match=re.escape("'shape0.bsdf.reflectance.value' must be a colour with finite")):
        sweep(diffuse, "shape0.bsdf.reflectance.value", [[NAN, 0.5, 0.5]])
    assert len(list(sweep(diffuse, "shape0.bsdf.reflectance.value", [[0.2, 0.5, 0.5]], spp=1))) == 1


def test13_subnormal_values_are_refused_by_name(mi):
    """A non-zero value below float32's smallest normal number (2^-126) would
    be flushed to 0 in the kernels (shininess 1e-39 rendered as s = 0):
    refused, from a dict or XML and by params.update(), saying so. (Mitsuba's
    own plugins store such a value as 0 already.)"""
    message = ("'shininess' must be a finite number >= 0 and <= 1e+06, each value 0 or at least 2^-126 (1.2e-38) "
               "in magnitude (float32 flushes smaller ones to 0), got 1e-39")
    with pytest.raises(RuntimeError, match=None) as error:  # Mitsuba wraps a constructor's error
        mi.load_dict({"type": "course_phong", "shininess": 1e-39})
    assert message in str(error.value)
    scene = sphere_scene(mi)
    params = mi.traverse(scene)
    params["sphere.bsdf.shininess"] = mi.Float(1e-39)
    with pytest.raises(ValueError, match="each value 0 or at least 2\\^-126"):
        params.update()

