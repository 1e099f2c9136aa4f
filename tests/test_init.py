"""init() and register(): variant choice, registration, errors before a variant."""

import os
import subprocess
import sys


def python(code, **env):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, env=dict(os.environ, **env))


def test01_register_twice_is_harmless(mi):
    import mitsuba_phong

    mitsuba_phong.register()
    assert mitsuba_phong.init().variant() == mi.variant()
    for plugin in ["course_phong", "hemisphere", "course"]:
        assert mi.load_dict({"type": plugin}) is not None


def test02_plugins_load_from_xml(mi):
    scene = mi.load_string("""<scene version="3.0.0">
        <integrator type="course"><string name="falloff" value="inverse_square"/></integrator>
        <emitter type="hemisphere"><rgb name="sky" value="1, 1, 1"/></emitter>
        <shape type="sphere"><bsdf type="course_phong"><string name="lobe" value="blinn_phong"/></bsdf></shape>
    </scene>""")
    assert "falloff=\"inverse_square\"" in str(scene.integrator())
    assert 'lobe = "blinn_phong"' in str(scene.shapes()[0].bsdf())


def test03_variant_from_argument_and_environment():
    """An argument wins over $MITSUBA_PHONG_VARIANT, which wins over the default;
    an unknown or unsupported variant is refused by name."""
    code = "import mitsuba_phong; print(mitsuba_phong.init({}).variant())"
    assert python(code.format(""), MITSUBA_PHONG_VARIANT="").stdout.strip() == "llvm_ad_rgb"
    result = python(code.format(""), MITSUBA_PHONG_VARIANT="scalar_rgb")
    assert result.returncode != 0 and "variant 'scalar_rgb' is not supported" in result.stderr
    assert python(code.format("'llvm_ad_rgb'"), MITSUBA_PHONG_VARIANT="scalar_rgb").stdout.strip() == "llvm_ad_rgb"
    result = python(code.format("'llvm_rgbb'"))
    assert result.returncode != 0 and "unknown variant 'llvm_rgbb'" in result.stderr


def test04_plugins_before_a_variant_say_what_to_call():
    result = python("import mitsuba_phong.plugins.course_phong")
    assert result.returncode != 0
    assert "no Mitsuba variant is set; call mitsuba_phong.init()" in result.stderr
    result = python("import mitsuba_phong; mitsuba_phong.register()")
    assert result.returncode != 0 and "no Mitsuba variant is set" in result.stderr


def test05_another_variants_classes_leave_the_first_working():
    """register() for a second variant rebuilds the plugin classes (the modules
    are reloaded); scenes of the first variant still render with ambient."""
    code = """
import importlib, mitsuba_phong
mi = mitsuba_phong.init()
scene = mi.load_dict({"type": "scene", "integrator": {"type": "course"},
                      "env": {"type": "hemisphere"},
                      "sensor": {"type": "perspective", "film": {"type": "hdrfilm", "width": 4, "height": 4}},
                      "sphere": {"type": "sphere", "center": [0, 0, 3]}})
for name in ["shading_model", "course_phong", "hemisphere", "course"]:  # as register() does
    importlib.reload(importlib.import_module("mitsuba_phong.plugins." + name))
print(float(mi.render(scene).numpy().max()) > 0)
"""
    result = python(code)
    assert result.stdout.strip() == "True", result.stderr


def test06_plugins_used_without_registration_are_named():
    """Mitsuba's own message when the plugins were not registered for the
    variant in use (before init(), or after switching variant)."""
    result = python("import mitsuba as mi; mi.set_variant('llvm_ad_rgb'); "
                    "mi.load_dict({'type': 'course_phong'})")
    assert result.returncode != 0 and 'Plugin "course_phong" not found' in result.stderr
    result = python("import mitsuba_phong; mi = mitsuba_phong.init(); mi.set_variant('scalar_rgb'); "
                    "mi.load_dict({'type': 'hemisphere'})")
    assert result.returncode != 0 and 'Plugin "hemisphere" not found' in result.stderr


def test07_a_failed_init_leaves_the_process_as_it_found_it():
    """An unsupported variant is refused before Mitsuba switches to it: the
    variant set before stays, and its plugins still load (before: the
    refused variant stayed set, and the next caller's scenes failed)."""
    code = """
import mitsuba as mi, mitsuba_phong
mitsuba_phong.init()
try:
    mitsuba_phong.init("scalar_rgb")
except ValueError as error:
    print(error)
print(mi.variant())
mitsuba_phong.load("sphere", res=8, spp=1)
print("loaded")
"""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.stdout.splitlines() == [
        "mitsuba_phong: variant 'scalar_rgb' is not supported; use a JIT RGB variant (llvm_ad_rgb, cuda_ad_rgb)",
        "llvm_ad_rgb", "loaded"], result.stderr
