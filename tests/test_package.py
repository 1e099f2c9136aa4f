"""The package as pip builds it: a wheel that works with the source tree out
of reach (its scenes and meshes are package data), and an sdist that holds
what the tests read. Built with this environment's setuptools, offline."""

import os
import pathlib
import subprocess
import sys
import tarfile
import zipfile

import pytest

ROOT = pathlib.Path(__file__).parent.parent
if not (ROOT / "pyproject.toml").is_file():
    pytest.skip("not a source tree or sdist: nothing to build", allow_module_level=True)


def build(kind: str, out: pathlib.Path) -> pathlib.Path:
    """Build a wheel or an sdist of the repository into ``out`` (PEP 517
    hooks of setuptools, in a subprocess: no build isolation, no network)."""
    out.mkdir()
    code = (f"from setuptools import build_meta; print(build_meta.build_{kind}({str(out)!r}))")
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    return out / result.stdout.strip().splitlines()[-1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The wheel unpacked as pip installs it (``--target``), and an environment
    that imports the package from there, never from the source tree."""
    tmp = tmp_path_factory.mktemp("wheel")
    wheel = build("wheel", tmp / "dist")
    site = tmp / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index",
                    "--target", str(site), str(wheel)], check=True, timeout=300)
    env = dict(os.environ, PYTHONPATH=str(site))
    return wheel, site, env


def run(env, cwd, *args):
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)


def test01_wheel_holds_the_scenes_meshes_licence_and_type_marker(installed):
    wheel, _, _ = installed
    names = zipfile.ZipFile(wheel).namelist()
    scenes = sorted(p.name for p in (ROOT / "scenes").glob("*.xml"))
    assert sorted(n.rsplit("/", 1)[1] for n in names if n.startswith("mitsuba_phong/scenes/")
                  and n.endswith(".xml")) == scenes
    assert "mitsuba_phong/scenes/meshes/bumpy_sphere.obj" in names
    assert "mitsuba_phong/py.typed" in names
    assert "mitsuba_phong/viewer/static/index.html" in names  # the viewer's page, no CDN
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    assert not any(n.startswith(("tests/", "scenes/")) for n in names)


@pytest.mark.slow  # builds and installs the wheel: in CI's slow run (.ci/run)
def test02_installed_package_renders_the_gallery_from_another_folder(installed, tmp_path):
    """From a folder with nothing in it: the package, its bundled scenes and the
    gallery's folder (created) all come from the wheel."""
    _, site, env = installed
    where = run(env, tmp_path, "-c", "import mitsuba_phong as m; print(m.__file__); "
                                     "print(m.scene_path('ambient'))")
    assert where.returncode == 0, where.stderr
    package, ambient = where.stdout.split()
    assert package.startswith(str(site)) and ambient.startswith(str(site))
    result = run(env, tmp_path, "-m", "mitsuba_phong", "gallery", "out/gallery", "--res", "8",
                 "--spp", "1")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out" / "gallery" / "gallery.png").is_file()
    assert (tmp_path / "out" / "gallery" / "ambient_two_tone.exr").is_file()
    listing = run(env, tmp_path, "-m", "mitsuba_phong", "scenes")
    assert listing.returncode == 0 and str(site) in listing.stdout


@pytest.mark.slow  # builds the sdist and runs its tests: in CI's slow run (.ci/run)
def test03_sdist_holds_what_the_tests_read_and_its_tests_run(tmp_path):
    sdist = build("sdist", tmp_path / "dist")
    with tarfile.open(sdist) as archive:
        archive.extractall(tmp_path / "unpacked", filter="data")
        names = {name.split("/", 1)[1] for name in archive.getnames() if "/" in name}
    for needed in ["tests/conftest.py", "tests/helpers.py", "tests/reference.py", "LICENSE",
                   "scenes/sphere.xml", "scenes/meshes/bumpy_sphere.obj", "pyproject.toml",
                   "README.md", "examples/inverse_rendering.py", "benchmarks/common.py"]:
        assert needed in names, needed
    assert not any("__pycache__" in name for name in names)
    root = next((tmp_path / "unpacked").iterdir())
    # the unpacked sdist's own package, scenes and tests
    env = dict(os.environ, PYTHONPATH=str(root))
    result = run(env, root, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/test_scenes.py")
    assert result.returncode == 0, result.stdout[-3000:]
    assert " passed" in result.stdout


def test04_matplotlib_only_where_plots_are_made(tmp_path):
    """A render loads no matplotlib (its contact sheets and plots import it
    inside the functions that draw); a sweep's contact sheet does."""
    def loads_matplotlib(*args) -> bool:
        code = (f"import sys; from mitsuba_phong import cli; assert cli.main({list(args)!r}) == 0; "
                f"print('matplotlib' in sys.modules)")
        result = run(dict(os.environ), tmp_path, "-c", code)
        assert result.returncode == 0, result.stderr
        return result.stdout.splitlines()[-1] == "True"

    assert not loads_matplotlib("render", "sphere", "-D", "res=8", "--spp", "1")
    assert loads_matplotlib("sweep", "sphere", "-D", "res=8", "--spp", "1", "--param", "shininess",
                            "--values", "4,8")
