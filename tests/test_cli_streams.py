"""The command line's standard streams (issue 24 §3): stdout carries the
output (files written, listings, URLs), stderr the diagnostics; a reader
that goes away ends a command quietly with 141 (128 + SIGPIPE), the files
written so far kept; a closed or full stdout ends it with one line and 1;
no traceback in any case."""

import os
import subprocess
import sys

import pytest

import helpers as h

COMMAND = [sys.executable, "-m", "mitsuba_phong"]


def run_with_stdout(stdout, *args, cwd=None, preexec_fn=None):
    return subprocess.run([*COMMAND, *map(str, args)], stdout=stdout, stderr=subprocess.PIPE, text=True,
                          cwd=cwd, preexec_fn=preexec_fn, timeout=300)


def gone_reader():
    """A pipe whose reader is already gone: the first write to it fails (EPIPE)."""
    read, write = os.pipe()
    os.close(read)
    return write


@pytest.mark.parametrize("args", [["scenes"], ["llvm"], ["models"],
                                  ["render", "sphere", "-D", "res=8", "--spp", "1", "-o", "out.exr"]],
                         ids=["scenes", "llvm", "models", "render"])
def test01_a_reader_gone_ends_the_command_quietly(tmp_path, args):
    """`mitsuba-phong scenes | head -0`, and the like: 141, nothing on stderr
    but the diagnostics, no traceback; a render's files are kept."""
    write = gone_reader()
    try:
        result = run_with_stdout(write, *args, cwd=tmp_path)
    finally:
        os.close(write)
    assert result.returncode == 141, result.stderr
    assert "Traceback" not in result.stderr and "error" not in result.stderr, result.stderr
    if args[0] == "render":
        assert sorted(os.listdir(tmp_path)) == ["out.exr", "out.png"]


def test02_a_sweep_whose_reader_goes_keeps_the_frames_written(tmp_path):
    """`sweep … | head -1`: the reader takes the first frame's name and goes;
    the sweep ends at its next name (141), each frame written whole, no
    temporary left, nothing said."""
    process = subprocess.Popen([*COMMAND, "sweep", "sphere", "--param", "shininess", "--values", "4,16,64,128",
                                "-D", "res=8", "--spp", "1", "-o", str(tmp_path)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = process.stdout.readline()
    process.stdout.close()
    stderr = process.stderr.read()
    assert process.wait(timeout=300) == 141, stderr
    assert first.strip().endswith("sphere_shininess_4.exr")
    assert "Traceback" not in stderr and "mitsuba-phong:" not in stderr, stderr
    names = os.listdir(tmp_path)
    assert not [n for n in names if n.startswith(".")], names
    exrs = {n[:-4] for n in names if n.endswith(".exr")}
    assert exrs == {n[:-4] for n in names if n.endswith(".png") and "sheet" not in n}  # pairs whole


@pytest.mark.parametrize("how", ["closed", "full"])
def test03_a_closed_or_full_stdout_is_one_line(tmp_path, how):
    """`scenes >&-` (before: AttributeError) and `>/dev/full` (before:
    OSError): one line naming standard output, exit 1; a render done with a
    closed stdout still writes its files, and none is opened at descriptor 1
    (where C++ code would write)."""
    args = ["render", "sphere", "-D", "res=8", "--spp", "1", "-o", "out.exr"]
    if how == "closed":
        result = run_with_stdout(None, *args, cwd=tmp_path, preexec_fn=lambda: os.close(1))
        reason = "Bad file descriptor"
    else:
        with open("/dev/full", "w") as full:
            result = run_with_stdout(full, *args, cwd=tmp_path)
        reason = "No space left on device"
    lines = [line for line in result.stderr.splitlines() if line.startswith("mitsuba-phong")]
    assert result.returncode == 1 and lines == [
        f"mitsuba-phong: error: cannot write to standard output: {reason}"], result.stderr
    import numpy as np
    import OpenEXR

    with OpenEXR.File(str(tmp_path / "out.exr")) as exr:  # a whole EXR, nothing else written into it
        assert np.isfinite(exr.channels()["RGB"].pixels).all()
    assert sorted(os.listdir(tmp_path)) == ["out.exr", "out.png"]


def test04_stdout_carries_the_files_stderr_the_diagnostics(tmp_path):
    """A render's stdout is the names it wrote and nothing else; what runs
    and the notes are on stderr."""
    result = run_with_stdout(subprocess.PIPE, "render", "sphere", "-D", "res=8", "--sampler", "stratified",
                             "--spp", "3", "-o", tmp_path / "out.exr")
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == [str(tmp_path / "out.exr"), str(tmp_path / "out.png")]
    assert "rendering " in result.stderr and "note: sampler 'stratified'" in result.stderr


def render_with_failing_model(tmp_path, name, diffuse):
    """``render sphere`` with the model ``name`` (helpers.model_file):
    its exit status and the lines it printed of its own, and its stderr."""
    script = h.model_file(tmp_path, name, diffuse)
    result = run_with_stdout(subprocess.PIPE, "render", "sphere", "-D", "res=8", "--spp", "1", "--models", script,
                             "--model", name, "-o", tmp_path / "out.exr")
    return result.returncode, [line for line in result.stderr.splitlines() if line.startswith("mitsuba-phong")], \
        result.stderr


def test05_keyboardinterrupt_from_model_code_is_no_signal(tmp_path):
    """A model whose code raises KeyboardInterrupt, with no signal sent
    (before: 'interrupted', 130): one error line, exit 1."""
    status, lines, stderr = render_with_failing_model(tmp_path, "ctrl_c", "raise KeyboardInterrupt")
    assert status == 1, stderr
    assert lines == ["mitsuba-phong: error: KeyboardInterrupt raised by a plugin's or model's code, "
                     "not by a signal"], stderr


def test06_an_error_in_model_code_during_a_render_is_one_line_naming_the_model(tmp_path):
    """A model whose code fails inside the render kernel's trace (inside
    the course integrator's branch over packets, which drjit wraps in an
    error of its own): one line that names the model and the error, not
    drjit's "(see above)", exit 1."""
    status, lines, stderr = render_with_failing_model(tmp_path, "broken", "return {}['k']")
    assert status == 1, stderr
    assert len(lines) == 1 and "broken" in lines[0] and "KeyError: 'k'" in lines[0], stderr
    assert "see above" not in lines[0]
