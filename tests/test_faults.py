"""Faults at random moments (tests/faults.py): signals during writes, kills
during writes, two writers of one pair, a signal at any moment of a command
line run, and a signal during a kernel that runs for minutes. The default
run takes samples a few hundred strong; `-m slow` (CI) larger ones. Each
count below is of failures, so the expected figure is 0 whatever the
randomness: the bound holds for every moment, not on average."""

import os
import random
import signal
import subprocess
import sys

import pytest

import faults

SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]


def test01_signals_during_writes_lose_nothing(tmp_path):
    """SIGTERM, SIGINT and SIGHUP every 1–8 ms while one process writes pairs
    (drjit's threads take some of them): no file lost, every pair the earlier
    one or the new one, no temporary left."""
    counts = faults.signals_during_writes(tmp_path, 300, seed=1, gap=0.008)
    assert counts["interrupted"] >= 30, counts  # the probe did interrupt
    assert (counts["lost"], counts["mismatched"], counts["temporaries"]) == (0, 0, 0), counts


def test02_kills_during_writes(tmp_path):
    """SIGKILL at a random moment of a writing loop: both files are always at
    their names, a pair is never mismatched without the journal that
    completes it, and the next write into the folder leaves nothing hidden."""
    counts = faults.kills_during_writes(tmp_path, 8, seed=2)
    assert counts == {"kills": 8, "missing": 0, "mismatched": 0, "after next write: mismatched": 0,
                      "after next write: hidden files": 0}


def test03_two_writers_of_one_pair(tmp_path):
    """The pair left by two processes that write it at once is one writer's."""
    assert faults.concurrent_writers(tmp_path, 3) == {"rounds": 3, "mismatched": 0}


def signal_runs(tmp_path, runs, seed):
    rng = random.Random(seed)
    outcomes = []
    for k in range(runs):
        folder = tmp_path / f"run{k}"
        folder.mkdir()
        (folder / "out.exr").write_bytes(b"earlier render")
        (folder / "out.png").write_bytes(b"earlier preview")
        signum = rng.choice(SIGNALS)
        result = faults.signal_at_random_moment(["render", "sphere", "-D", "res=32", "--spp", "4", "-o", "out.exr"],
                                                folder, rng.uniform(0.0, 1.0), signum)
        outcome = faults.classify(result, signum)
        pair = [(folder / name).read_bytes().startswith(b"earlier") for name in ("out.exr", "out.png")]
        if outcome in ("interrupted", "finished") and pair[0] != pair[1]:
            outcome += ", one file of each pair"
        outcomes.append(outcome)
    return outcomes


def test04_a_signal_at_any_moment_of_a_render(tmp_path):
    """SIGINT, SIGTERM or SIGHUP at a random moment from the first line of
    main to the process's exit: 128 + the signal with one line, or (once the
    work is done) exit 0; never a traceback, a crash, a temporary left or a
    pair of one old and one new file."""
    outcomes = signal_runs(tmp_path, 8, seed=4)  # 300 in the slow test05
    assert set(outcomes) <= {"interrupted", "finished"}, outcomes
    assert "interrupted" in outcomes  # the moments did fall inside the runs


@pytest.mark.slow
def test05_a_signal_at_any_moment_of_a_render_many_times(tmp_path):
    outcomes = signal_runs(tmp_path, 300, seed=5)
    assert set(outcomes) <= {"interrupted", "finished"}, sorted(set(outcomes))


def test06_a_signal_during_a_long_kernel(tmp_path):
    """A render of one pass whose single kernel runs for minutes (300,000
    ambient-occlusion rays a pixel): Ctrl-C still ends it, within seconds
    (here: before the 60 s this test waits), with 130, one line, the earlier
    files intact and no temporary."""
    scene = tmp_path / "long.xml"
    scene.write_text("""<scene version="3.0.0">
        <integrator type="course"><integer name="ambient_samples" value="300000"/></integrator>
        <sensor type="perspective">
            <film type="hdrfilm"><integer name="width" value="64"/><integer name="height" value="64"/>
                <rfilter type="box"/></film>
            <sampler type="independent"><integer name="sample_count" value="1"/></sampler>
        </sensor>
        <emitter type="hemisphere"/>
        <shape type="sphere"><point name="center" x="0" y="0" z="3"/></shape>
    </scene>""")
    (tmp_path / "out.exr").write_bytes(b"earlier render")
    (tmp_path / "out.png").write_bytes(b"earlier preview")
    process = subprocess.Popen([sys.executable, "-m", "mitsuba_phong", "render", str(scene), "-o",
                                str(tmp_path / "out.exr")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert process.stderr.readline().startswith("rendering ")
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    lines = [line for line in stderr.splitlines() if "mitsuba-phong" in line]
    assert process.returncode == 130 and lines == ["mitsuba-phong: interrupted; no output written"], stderr
    assert (tmp_path / "out.exr").read_bytes() == b"earlier render"
    assert sorted(os.listdir(tmp_path)) == ["long.xml", "out.exr", "out.png"]


def test07_the_folder_probe_has_no_name(tmp_path, monkeypatch):
    """The check that an output folder takes files makes an unnamed one
    (O_TMPFILE): while it exists the folder lists nothing, so no signal can
    leave it behind."""
    import tempfile

    from mitsuba_phong.cli import outputs

    seen = []
    real = tempfile.TemporaryFile

    def watched(*args, **kwargs):
        file = real(*args, **kwargs)
        seen.append(os.listdir(tmp_path))
        return file
    monkeypatch.setattr(tempfile, "TemporaryFile", watched)
    outputs.check_folder(str(tmp_path))
    assert seen == [[]] and os.listdir(tmp_path) == []
