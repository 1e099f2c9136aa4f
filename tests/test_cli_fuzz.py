"""A fuzzer of the command line: the bundled scenes, mutated (numbers replaced
by 0, −1, NaN, ±Inf, 1e38 or huge sizes; attributes dropped or duplicated;
properties duplicated; files truncated), rendered by `mitsuba-phong render`.

Every run ends with exit status 0 and a finite image, or exit status 1 and a
one-line message that is not "pixels are not finite" (what the validation
gate lets through renders finite pixels) — never a traceback or a signal —
and no file that existed before the run changes unless the run succeeded; no
temporary file is left.
"""

import hashlib
import json
import os
import pathlib
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers import DIAGNOSTICS  # what runs, notes: lines of their own before the error

SCENES = pathlib.Path(__file__).parent.parent / "scenes"
#: Each bundled scene made small (16 pixels high, 2 samples): the mutants
#: test what values do, not how fast large renders are.
SMALL = {r'name="res" value="\d+"': 'name="res" value="16"',
         r'name="width" value="\d+"': 'name="width" value="24"',
         r'name="spp" value="\d+"': 'name="spp" value="2"'}
BASES = {}
for path in sorted(SCENES.glob("*.xml")):
    text = path.read_text()
    for pattern, small in SMALL.items():
        text = re.sub(pattern, small, text)
    BASES[path.stem] = text

SPECIAL_NUMBERS = ["0", "-1", "nan", "inf", "-inf", "1e38", "-1e38", "100000", "4294967296"]
NUMBER = re.compile(r"-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")
ATTRIBUTE = re.compile(r'\s[\w:]+="[^"]*"')
PROPERTY = re.compile(r"^\s*<(?:float|integer|rgb|point|vector|string|boolean)\b[^>]*/>\s*$", re.M)


def numbers_in_attributes(text):
    """(start, end) of every number inside an attribute value."""
    spans = []
    for attribute in ATTRIBUTE.finditer(text):
        value_start = attribute.group().index('"') + attribute.start() + 1
        value = attribute.group()[attribute.group().index('"') + 1:-1]
        spans += [(value_start + m.start(), value_start + m.end()) for m in NUMBER.finditer(value)]
    return spans


def mutate(text, operation, index, special):
    """``text`` with one mutation; ``index`` picks where (modulo the count)."""
    def pick(spans):
        return spans[index % len(spans)] if spans else None

    if operation == "number":
        span = pick(numbers_in_attributes(text))
        return text if span is None else text[:span[0]] + special + text[span[1]:]
    if operation == "drop attribute":
        span = pick([m.span() for m in ATTRIBUTE.finditer(text)])
        return text if span is None else text[:span[0]] + text[span[1]:]
    if operation == "duplicate attribute":
        span = pick([m.span() for m in ATTRIBUTE.finditer(text)])
        return text if span is None else text[:span[1]] + text[span[0]:span[1]] + text[span[1]:]
    if operation == "duplicate property":
        span = pick([m.span() for m in PROPERTY.finditer(text)])
        return text if span is None else text[:span[1]] + "\n" + text[span[0]:span[1]] + text[span[1]:]
    if operation == "truncate":
        return text[:index % max(len(text), 1)]
    raise ValueError(operation)


mutants = st.tuples(st.sampled_from(sorted(BASES)),
                    st.lists(st.tuples(st.sampled_from(["number", "number", "number", "drop attribute",
                                                        "duplicate attribute", "duplicate property",
                                                        "truncate"]),
                                       st.integers(0, 10 ** 6), st.sampled_from(SPECIAL_NUMBERS)),
                             min_size=1, max_size=3))


class Worker:
    """tests/fuzz_worker.py in a subprocess, restarted after it dies."""

    def __init__(self):
        self.process = None

    def run(self, args, timeout=120):
        if self.process is None or self.process.poll() is not None:
            self.close()  # a worker that died: its pipes
            self.process = subprocess.Popen(
                [sys.executable, str(pathlib.Path(__file__).with_name("fuzz_worker.py"))],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        self.process.stdin.write(json.dumps([str(a) for a in args]) + "\n")
        self.process.stdin.flush()
        for line in self.process.stdout:
            # anywhere in the line: a coloured Mitsuba warning can leave its
            # reset code at the start of the next one
            if "FUZZ-RESULT " in line:
                return json.loads(line.split("FUZZ-RESULT ", 1)[1])
        return {"status": f"died: {self.process.wait(timeout)}", "stderr": ""}

    def close(self):
        """End of input (the worker exits), then its pipes closed and its status read."""
        if self.process is not None:
            self.process.communicate(timeout=60)


@pytest.fixture(scope="module")
def worker():
    w = Worker()
    yield w
    w.close()


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A folder with the scenes' meshes; each mutant is written beside them."""
    root = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(SCENES / "meshes", root / "meshes")
    return root


def digest(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def check_mutant(worker, folder, mutant, mi):
    name, mutations = mutant
    text = BASES[name]
    for operation, index, special in mutations:
        text = mutate(text, operation, index, special)
    scene = folder / "mutant.xml"
    scene.write_text(text)
    out = folder / "out.exr"
    out.write_bytes(b"earlier render")
    (folder / "out.png").write_bytes(b"earlier preview")
    before = digest(folder)

    result = worker.run(["render", scene, "-o", out])
    status, stderr = result["status"], result["stderr"]
    # what a terminal shows: a progress bar redraws its line after each '\r'
    lines = [line.split("\r")[-1] for line in stderr.split("\n")]
    lines = [line for line in lines if line.strip() and not line.startswith(DIAGNOSTICS)]
    assert status in (0, 1), (status, stderr, text)
    assert "Traceback" not in stderr, (stderr, text)
    after = digest(folder)
    assert not [p for p in os.listdir(folder) if p.startswith(".")], (os.listdir(folder), text)
    if status == 0:
        image = np.array(mi.Bitmap(str(out)))
        assert np.all(np.isfinite(image)), text
        assert {k: v for k, v in after.items() if k not in ("out.exr", "out.png")} == \
            {k: v for k, v in before.items() if k not in ("out.exr", "out.png")}, text
    else:
        assert len(lines) == 1 and lines[0].startswith("mitsuba-phong: error: "), (stderr, text)
        # the bundled scenes use only the lab's plugins and Mitsuba's point
        # light and camera, all behind the validation gate: what it lets
        # through must render finite pixels
        assert "not finite" not in lines[0], (lines, text)
        assert after == before, (lines, text)


@settings(max_examples=100, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(mutant=mutants)
def test01_mutated_scenes_fail_cleanly_or_render_finite_images(worker, folder, mi, mutant):
    check_mutant(worker, folder, mutant, mi)


@pytest.mark.slow
# derandomized too: CI must not fail by the draw (to look for new failures,
# run it with derandomize=False)
@settings(max_examples=3000, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(mutant=mutants)
def test02_many_more_mutants(worker, folder, mi, mutant):
    check_mutant(worker, folder, mutant, mi)


def test03_the_mutations_change_what_they_say():
    """The fuzzer's own operations, on a line of XML."""
    text = '<float name="fov" value="35"/>\n<rgb name="sky" value="0.3, 0.4"/>'
    assert mutate(text, "number", 0, "nan") == text.replace("35", "nan")
    assert mutate(text, "number", 2, "-1") == text.replace("0.4", "-1")
    assert mutate(text, "drop attribute", 1, "") == text.replace(' value="35"', "")
    assert mutate(text, "duplicate attribute", 0, "").count('name="fov"') == 2
    assert mutate(text, "duplicate property", 1, "").count("<rgb") == 2
    assert mutate(text, "truncate", 5, "") == text[:5]
