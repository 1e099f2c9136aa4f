"""The model registry as packages and users see it: a third-party package's
model arriving through its entry point (installed, not imported), a broken
entry point named in one line, and ``mitsuba-phong models``."""

import math
import os
import pathlib
import subprocess
import sys
import textwrap

import pytest
import tomllib

ROOT = pathlib.Path(__file__).parent.parent
SCENES = ROOT / "scenes"

#: A third-party package's module: a ShadingModel subclass, nothing registered.
MODULE = '''
import drjit as dr
from mitsuba_phong.models import ShadingModel


class Wrap(ShadingModel):
    """Wrap lighting: Lambert that reaches past the terminator."""
    parameters = {"wrap": 0.5, "tint": (1.0, 0.5, 0.25)}
    bounds = {"wrap": (0.0, 1.0), "tint": (0.0, 2.0)}
    options = {"falloff": ("linear", "square")}
    reciprocal = True

    def __init__(self, falloff="linear"):
        super().__init__()
        self.square = falloff == "square"

    def diffuse(self, wi, wo, p):
        x = dr.maximum((wo.z + p.wrap) / (1 + p.wrap), 0)
        return p.tint * p.diffuse_reflectance * dr.inv_pi * (dr.square(x) if self.square else x)
'''

#: Its pyproject.toml: the entry point a user's package declares.
PYPROJECT = '''
[build-system]
requires = ["setuptools>=61"]
build-backend = "setuptools.build_meta"

[project]
name = "lab-wrap-model"
version = "0.1"
dependencies = ["mitsuba-phong"]

[project.entry-points."mitsuba_phong.models"]
lab_wrap = "lab_wrap_model:Wrap"

[tool.setuptools]
py-modules = ["lab_wrap_model"]
'''


def install(site: pathlib.Path, source: pathlib.Path) -> None:
    """What ``pip install`` leaves in site-packages for the package in
    ``source`` (offline, outside the shared venv): its module and a dist-info
    folder whose entry_points.txt comes from the pyproject's table, where
    importlib.metadata finds it on sys.path."""
    project = tomllib.loads((source / "pyproject.toml").read_text())["project"]
    for module in source.glob("*.py"):
        (site / module.name).write_text(module.read_text())
    info = site / f"{project['name'].replace('-', '_')}-{project['version']}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\n"
                                   f"Version: {project['version']}\n")
    groups = project["entry-points"]
    (info / "entry_points.txt").write_text("".join(
        f"[{group}]\n" + "".join(f"{name} = {value}\n" for name, value in entries.items()) + "\n"
        for group, entries in groups.items()))
    (info / "INSTALLER").write_text("pip\n")


@pytest.fixture
def site(tmp_path):
    """A site folder with the lab-wrap-model package installed in it."""
    source, site = tmp_path / "lab-wrap-model", tmp_path / "site"
    source.mkdir()
    site.mkdir()
    (source / "lab_wrap_model.py").write_text(MODULE)
    (source / "pyproject.toml").write_text(PYPROJECT)
    install(site, source)
    return site


def broken(site: pathlib.Path) -> None:
    """Install a second package whose entry point names a module that is missing."""
    source = site.parent / "lab-broken"
    source.mkdir()
    (source / "pyproject.toml").write_text(PYPROJECT.replace("lab-wrap-model", "lab-broken").replace(
        'lab_wrap = "lab_wrap_model:Wrap"', 'lab_gone = "lab_missing_module:Gone"'))
    install(site, source)


def run(site, *args, timeout=300):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(site), str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env,
                          timeout=timeout, cwd=site.parent)


RENDER = textwrap.dedent('''
    import sys

    import numpy as np
    import mitsuba_phong

    assert "lab_wrap_model" not in sys.modules
    mi = mitsuba_phong.init()
    mi = mitsuba_phong.init()  # twice: the entry point registers again, harmlessly
    from mitsuba_phong.models import MODELS
    assert MODELS["lab_wrap"].__module__ == "lab_wrap_model", MODELS

    def render(**bsdf):
        scene = mi.load_dict({
            "type": "scene", "integrator": {"type": "direct"},
            "sensor": {"type": "perspective", "fov": 30,
                       "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 4], target=[0, 0, 0],
                                                                  up=[0, 1, 0]),
                       "film": {"type": "hdrfilm", "width": 12, "height": 12, "pixel_format": "rgb"}},
            "sphere": {"type": "sphere", "bsdf": dict({"type": "shading_model", "model": "lab_wrap"},
                                                      **bsdf)},
            "light": {"type": "directional", "direction": [1, 0, 0],
                      "irradiance": {"type": "rgb", "value": [1, 1, 1]}}})
        params = mi.traverse(scene)
        image = np.array(mi.render(scene, spp=4))
        return image, params

    image, params = render()
    assert np.all(np.isfinite(image)) and image.max() > 0, image.max()
    assert "sphere.bsdf.wrap" in params.keys(), params.keys()
    # the declared tint (1, 0.5, 0.25) colours the diffuse light
    lit = image[image[..., 0] > 0.5 * image[..., 0].max()].mean(axis=0)
    assert np.allclose(lit / lit[0], [1, 0.5, 0.25], atol=1e-3), lit
    # the wrap parameter arrives: (cos + w)/(1 + w) >= cos, brighter with w
    wider, _ = render(wrap=1.0)
    none, _ = render(wrap=0.0)
    assert wider.sum() > 1.2 * none.sum(), (wider.sum(), none.sum())
    squared, _ = render(falloff="square")
    assert not np.allclose(squared, image)
    print("ok")
''')


def test01_installed_entry_point_model_renders(site):
    """A package that declares a model in the entry-point group is available
    after mitsuba_phong.init(), without being imported: loaded, traversed,
    rendered, its options and parameters honoured; init() twice is harmless."""
    result = run(site, "-c", RENDER)
    assert result.returncode == 0 and result.stdout.strip().endswith("ok"), result.stderr


def test02_models_lists_the_installed_one(site):
    result = run(site, "-m", "mitsuba_phong", "models")
    assert result.returncode == 0, result.stderr
    section = result.stdout.split("lab_wrap:", 1)[1].split("\n\n")[0]
    assert "entry point of lab-wrap-model (lab_wrap_model:Wrap)" in section
    assert "components:         diffuse\n" in section
    assert "energy conserving:  no" in section and "reciprocal:         yes" in section
    rows = [line.split() for line in section.splitlines()]
    assert ["wrap", "0.5", "[0,", "1]"] in rows
    assert ["tint", "(1,", "0.5,", "0.25)", "each", "channel", "[0,", "2]"] in rows
    assert ["falloff", "linear,", "square"] in rows


def test03_broken_entry_point_is_one_line(site):
    """A package whose entry point's module is missing: init() raises an
    ImportError naming the entry point; the CLI prints that as one line."""
    broken(site)
    expected = "the model entry point 'lab_gone = lab_missing_module:Gone' failed to load"
    result = run(site, "-c", "import mitsuba_phong; mitsuba_phong.init()")
    assert result.returncode == 1
    assert f"ImportError: mitsuba_phong: {expected}: No module named 'lab_missing_module'" \
        in result.stderr, result.stderr
    for command in (["render", str(SCENES / "sphere.xml"), "-D", "res=8", "-o",
                     str(site.parent / "out.exr")], ["models"]):
        result = run(site, "-m", "mitsuba_phong", *command)
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 1 and len(lines) == 1, result.stderr
        assert lines[0].startswith(f"mitsuba-phong: error: {expected}"), lines
    assert not (site.parent / "out.exr").exists()


def test04_entry_point_that_is_no_model_is_one_line(site):
    (site / "lab_wrap_model.py").write_text("class Wrap:\n    pass\n")
    result = run(site, "-m", "mitsuba_phong", "models")
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1 and len(lines) == 1, result.stderr
    assert "register_model: 'lab_wrap' must be a ShadingModel subclass" in lines[0]


def test05_models_lists_every_shipped_model(mi):
    """Each registered model with its declared parameters, defaults and
    bounds, its options and components; course_phong's claims follow its
    normalization option."""
    from mitsuba_phong.models import MODELS
    from mitsuba_phong.models.parameters import parameters_of

    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "models"], capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0 and not result.stderr, result.stderr
    sections = {block.split(":", 1)[0]: block for block in result.stdout.split("\n\n")[1:]}
    # the shipped ones: other tests of this process register models of their own
    shipped = {name: model for name, model in MODELS.items()
               if model.__module__.startswith("mitsuba_phong.models.")}
    assert {"course_phong", "toon", "oren_nayar"} <= set(shipped)
    assert set(sections) == set(shipped)
    for name, model in shipped.items():
        section = sections[name]
        assert f"components:         {', '.join(model.components())}\n" in section
        rows = [" ".join(line.split()) for line in section.splitlines()]
        for key, parameter in parameters_of(model).items():
            low, high = parameter.bounds
            default = parameter.default
            shown = f"{default:g}" if isinstance(default, float) else "(" + ", ".join(f"{x:g}" for x in default) + ")"
            bounds = f"[{low:g}, {high:g}]" if math.isfinite(low) or math.isfinite(high) \
                else "any finite value"
            assert any(row.startswith(f"{key} {shown} ") and row.endswith(bounds) for row in rows), \
                (key, section)
        for key, choices in model.options.items():
            assert f"{key} {', '.join(choices)}" in rows, (key, section)
    course = sections["course_phong"]
    assert "energy conserving:  with normalization=energy" in course
    assert "reciprocal:         with normalization=energy" in course
    assert "shininess  16       [0, 1e+06]" in course
    assert "energy conserving:  yes" in sections["ward"]
    assert "energy conserving:  no" in sections["oren_nayar"]  # false near grazing (issue 26)
    assert "energy conserving:  no" in sections["toon"]


def test06_claims_read_from_the_instances():
    from mitsuba_phong.models import ShadingModel
    from mitsuba_phong.models.describe import claim

    class Both(ShadingModel):
        options = {"a": ("x", "y"), "b": ("u", "v")}

        def __init__(self, a="x", b="u"):
            self.energy_conserving = a == "y" and b == "v"

        def diffuse(self, wi, wo, p):
            return p.diffuse_reflectance

    assert claim(Both, "energy_conserving") == "depends on the options"
    assert claim(Both, "reciprocal") == "no"


def test07_entry_point_may_not_replace_a_registered_model(site):
    """A package's entry point named like a shipped model is refused by name,
    not silently put in its place."""
    source = site.parent / "lab-clash"
    source.mkdir()
    (source / "pyproject.toml").write_text(PYPROJECT.replace("lab-wrap-model", "lab-clash").replace(
        'lab_wrap = "lab_wrap_model:Wrap"', 'toon = "lab_wrap_model:Wrap"'))
    install(site, source)
    result = run(site, "-m", "mitsuba_phong", "models")
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1 and len(lines) == 1, result.stderr
    assert "the model entry point 'toon = lab_wrap_model:Wrap' takes a name already registered " \
           "(mitsuba_phong.models.toon.Toon)" in lines[0]


@pytest.mark.parametrize("declaration, message", [
    ({"parameters": {"_sources": 1.0}}, "cannot declare a parameter '_sources'"),
    ({"parameters": {"lambda": 1.0}}, "cannot declare a parameter 'lambda'"),
    ({"parameters": {"k": 0.5}, "nondifferentiable": ("q",)}, "nondifferentiable must name declared parameters"),
    ({"parameters": {"k": 0.5}, "bounds": {"k": (0.0, 1.0)}, "discontinuities": {"k": (2.0,)}},
     "discontinuities['k'] must be finite values within the bounds"),
    ({"parameters": {"k": 0.5}, "branches": {"k": (float("nan"),)}}, "branches['k'] must be finite values"),
    ({"parameters": {"k": 0.5}, "branches": {"q": (0.0,)}}, "branches['q'] must be"),
], ids=["the shading point's own", "a keyword", "nondifferentiable undeclared", "jump out of bounds",
        "NaN branch", "branch of no parameter"])
def test08_declarations_the_harness_cannot_honour_are_refused(mi, declaration, message):
    """Names p.<name> could not read or that shadow the shading point's own,
    and places (jumps, branches, nondifferentiable) the harness could not
    draw or compare, refused when registering (issue 26)."""
    import drjit as dr

    from mitsuba_phong.models import MODELS, ShadingModel, register_model

    class Declared(ShadingModel):
        def diffuse(self, wi, wo, p):
            return p.diffuse_reflectance * dr.inv_pi * wo.z

    for key, value in declaration.items():
        setattr(Declared, key, value)
    with pytest.raises(TypeError, match=f"register_model: 'declared': .*{message}".replace("[", "\\[").replace("]", "\\]").replace("(", "\\(")):
        register_model("declared", Declared)
    assert "declared" not in MODELS
