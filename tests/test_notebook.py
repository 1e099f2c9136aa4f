"""The Jupyter tutorial (examples/tutorial.ipynb), executed by a real kernel
through nbclient, and its outputs."""

import os
import pathlib
import re
import sys

import numpy as np
import pytest

MISSING = "the notebook test needs {} (pip install nbclient nbformat ipykernel: the `test` extra)"
nbformat = pytest.importorskip("nbformat", reason=MISSING.format("nbformat"))
nbclient = pytest.importorskip("nbclient", reason=MISSING.format("nbclient"))
ipykernel_kernelspec = pytest.importorskip("ipykernel.kernelspec", reason=MISSING.format("ipykernel"))

ROOT = pathlib.Path(__file__).parent.parent
NOTEBOOK = ROOT / "examples" / "tutorial.ipynb"
#: The cells that draw a figure inline.
FIGURES = ["render", "sweep", "plastic-metal", "user-model", "loss-plot"]
#: What the fit must achieve: the recovered colour within 0.01 of the truth
#: (root mean square over the channels, weighted as the loss weighs them).
COLOUR_TOLERANCE = 0.01
#: A probe appended to the notebook: which interpreter and package the kernel runs.
PROBE = "import sys, mitsuba_phong\nprint(sys.executable)\nprint(mitsuba_phong.__file__)"


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """The notebook, executed in a temporary folder by a `python3` kernel of
    this interpreter that imports this checkout's package."""
    from jupyter_client import KernelManager
    from jupyter_client.kernelspec import KernelSpecManager

    # A kernelspec of our own, not a user-wide one: its argv is sys.executable
    kernels = tmp_path_factory.mktemp("kernels")
    ipykernel_kernelspec.write_kernel_spec(path=str(kernels / "python3"))
    km = KernelManager(kernel_name="python3", kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(kernels)]))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    env.pop("MPLBACKEND", None)  # ipykernel keeps a backend set here (Agg: no inline figures)
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell(PROBE, id="probe"))
    folder = tmp_path_factory.mktemp("run")  # the kernel's working directory
    client = nbclient.NotebookClient(nb, km=km, kernel_name="python3", timeout=300,
                                     resources={"metadata": {"path": str(folder)}})
    client.execute(env=env)  # raises CellExecutionError at a cell that fails
    return {cell.id: cell for cell in nb.cells if cell.cell_type == "code"}, folder


def text_of(cell, stream="stdout"):
    return "".join(o.text for o in cell.outputs if o.output_type == "stream" and o.name == stream)


def test01_stored_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    assert code and all(not cell.outputs and cell.execution_count is None for cell in code)
    assert set(FIGURES + ["harness", "fit"]) <= {cell.id for cell in code}
    # Mitsuba's tutorial format: a title, an overview with what you will learn
    assert nb.cells[0].cell_type == "markdown" and nb.cells[0].source.startswith("# ")
    assert "## Overview" in nb.cells[1].source and "You will learn how to:" in nb.cells[1].source


def test02_every_cell_runs_quietly_in_this_interpreter(executed):
    """Every cell ran, in order, printed no warning, and the tutorial left no
    file behind (the harness writes no chi2_data.py)."""
    cells, folder = executed
    assert [cell.execution_count for cell in cells.values()] == list(range(1, len(cells) + 1))
    assert {cell_id: text_of(cell, "stderr") for cell_id, cell in cells.items() if text_of(cell, "stderr")} == {}
    executable, package = text_of(cells["probe"]).split()
    assert pathlib.Path(executable).resolve() == pathlib.Path(sys.executable).resolve()
    assert pathlib.Path(package).resolve() == (ROOT / "mitsuba_phong" / "__init__.py").resolve()
    assert list(folder.iterdir()) == []


def test03_figures_inline(executed):
    cells, _ = executed
    for cell_id in FIGURES:
        pngs = [o for o in cells[cell_id].outputs if o.output_type == "display_data" and "image/png" in o.data]
        assert len(pngs) == 1, cell_id


def test04_the_user_model_passes_the_harness(executed):
    cells, _ = executed
    assert re.search(r"check_model\('wrap'\) passed: sampling, energy, stability, terminator, turned away, gradient",
                     text_of(cells["harness"]))
    # the false claim of energy conservation is caught by the furnace
    assert "check_model(Boastful): energy: albedo" in text_of(cells["harness-claim"])


def test05_the_fit_recovers_the_colour(executed):
    """The image is linear in the diffuse colour c (tex·(ambient + light·N·L)
    plus a highlight that does not depend on it), and the fit renders with the
    reference's seed: the loss is Σ_k w_k·(c_k − truth_k)², with w_k ≥ 0 the
    mean squared shading of channel k. The initial error is d_k = 0.5 − truth_k,
    at most |d|_max = 0.38. A final/initial ratio below (ε/|d|_max)² gives
    Σ w_k e_k² < ε²·Σ w_k d_k²/|d|_max² ≤ ε²·Σ w_k: the final error e, weighted
    as the loss weighs it, within ε = 0.01."""
    cells, _ = executed
    out = text_of(cells["fit"])
    start, truth = (np.array(re.search(rf"{name} \[([^\]]*)\]", out)[1].split(), dtype=float)
                    for name in ("start", "truth"))
    initial = float(re.search(r"initial loss (\S+)", out)[1])
    final = float(re.search(r"final loss (\S+)", out)[1])
    largest = np.abs(start - truth).max()
    assert initial > 0 and final < (COLOUR_TOLERANCE / largest) ** 2 * initial, (initial, final)
