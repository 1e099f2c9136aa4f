"""Each benchmark runs in its smoke mode (tiny sizes) and writes its results,
so the scripts cannot rot. No timing is asserted here."""

import json
import pathlib
import subprocess
import sys

import pytest

BENCHMARKS = pathlib.Path(__file__).parent.parent / "benchmarks"
SCRIPTS = ["effects", "throughput", "shininess", "accuracy", "startup", "memory", "opengl", "sweeps", "scaling"]


@pytest.mark.parametrize("name", SCRIPTS)
def test01_smoke(tmp_path, name):
    result = subprocess.run([sys.executable, str(BENCHMARKS / f"{name}.py"), "--smoke", "--out", str(tmp_path)],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    if name == "opengl" and result.stdout.startswith("skipped"):
        pytest.skip(result.stdout.strip())  # optional: needs moderngl and Mesa's EGL
    assert "|---|" in result.stdout  # it printed its markdown table
    data = json.loads((tmp_path / f"{name}.json").read_text())
    assert data["smoke"] is True and data["machine"]["cores"] >= 1
    assert (tmp_path / f"{name}.md").read_text().startswith(result.stdout.strip().splitlines()[0])
    assert (tmp_path / f"{name}.png").stat().st_size > 1000
