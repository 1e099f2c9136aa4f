"""Each benchmark runs in its smoke mode (tiny sizes) and writes its results,
so the scripts cannot rot. No timing is asserted here."""

import json
import pathlib
import re
import subprocess
import sys

import pytest

BENCHMARKS = pathlib.Path(__file__).parent.parent / "benchmarks"
SCRIPTS = ["effects", "kernel_budget", "throughput", "shininess", "accuracy", "target_error", "startup", "memory",
           "opengl", "viewer_latency", "sweeps", "scaling", "jerry", "traversal"]


@pytest.mark.slow  # about a minute in all: in CI's slow run (.ci/run), not the default one
@pytest.mark.parametrize("name", SCRIPTS)
def test01_smoke(tmp_path, name):
    result = subprocess.run([sys.executable, str(BENCHMARKS / f"{name}.py"), "--smoke", "--out", str(tmp_path)],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    if name in ("opengl", "viewer_latency") and result.stdout.startswith("skipped"):
        pytest.skip(result.stdout.strip())  # optional: moderngl and EGL; chromium and playwright
    if name == "opengl":
        # rasterizer parity at every pixel centre both renderers cover,
        # silhouettes included, per pixel (Phong) and per vertex (Gouraud), on
        # the fine and the 80-triangle icosphere: all but a few pixels (a ray
        # slipping between triangles, a rasterization tie) within 1e-4,
        # float32 shading of both
        data = json.loads((tmp_path / "opengl.json").read_text())
        for mesh in data["parity"].values():
            for parity in mesh.values():
                assert parity["outliers_above_1e-4"] <= 0.01 * parity["covered_pixels"], parity
                assert parity["covered_by_one"] <= 0.01 * parity["covered_pixels"], parity
    if name == "traversal":  # the course integrator's choice of traversal changes no hit
        data = json.loads((tmp_path / "traversal.json").read_text())
        assert all(r["same_bits"] for r in data["results"]), data["results"]
    assert "|---|" in result.stdout  # it printed its markdown table
    data = json.loads((tmp_path / f"{name}.json").read_text())
    assert data["smoke"] is True and data["machine"]["cores"] >= 1
    assert (tmp_path / f"{name}.md").read_text().startswith(result.stdout.strip().splitlines()[0])
    assert (tmp_path / f"{name}.png").stat().st_size > 1000


def test02_listed():
    """Every script (a file with a main guard) runs in the smoke test above and
    has a row in benchmarks/README.md; the shared modules have none."""
    files = {p.stem: p.read_text() for p in BENCHMARKS.glob("*.py")}
    scripts = sorted(name for name, text in files.items() if '__name__ == "__main__"' in text)
    assert scripts == sorted(SCRIPTS)
    rows = re.findall(r"^\| `(\w+)\.py` \|", (BENCHMARKS / "README.md").read_text(), re.MULTILINE)
    assert sorted(rows) == scripts  # one row a script, none for a shared module
