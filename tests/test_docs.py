"""The generated pages of docs/ are current, and each plugin's docstring
table is what its traverse puts (one source for both)."""

import pathlib
import subprocess
import sys

import pytest

DOCS = pathlib.Path(__file__).parent.parent / "docs"
sys.path.insert(0, str(DOCS))

import build  # noqa: E402  (docs/build.py)


def test01_generated_pages_are_current():
    result = subprocess.run([sys.executable, str(DOCS / "build.py"), "--check"], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr


@pytest.mark.parametrize("module, name, plugin, expected", [
    ("course_phong", "CoursePhong", {"type": "course_phong"}, set()),
    ("shading_model", "ShadingModelBSDF", {"type": "shading_model", "model": "toon"}, {"bands", "threshold"}),
    ("hemisphere", "Hemisphere", {"type": "hemisphere"}, set()),
    ("course", "CourseIntegrator", {"type": "course"}, set()),
])
def test02_traverse_mirrors_the_docstring_table(mi, module, name, plugin, expected):
    """The parameters a table marks exposed are the keys traverse puts (a
    texture's value as NAME.value); a shading_model adds its model's."""
    table = [row for row in build.plugin_section(module, name) if row.startswith("| `")]  # keys, not "(each …)"
    exposed = {row.split("`")[1] for row in table if row.rstrip(" |").endswith(("exposed", "differentiable"))}
    keys = {key.removesuffix(".value") for key in mi.traverse(mi.load_dict(plugin)).keys()}
    assert keys == exposed | expected
