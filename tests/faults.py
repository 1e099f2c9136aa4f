"""Faults at random moments, as probes that count what went wrong: signals
during writes (in a process whose drjit threads take signals too), kills
during writes, two writers of one pair, and signals at any moment of a
command line run. tests/test_faults.py runs them at a size the suite's
budget holds; scripts/fault_soak.py runs them at any size and prints the
figures.

A write here is ``io.write_images`` of a 1×1 image of value k/255 with the
``shader`` display: the EXR holds k/255, the PNG the byte k, so a pair is
consistent when both say the same k."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import textwrap
import time

from helpers import DIAGNOSTICS  # what runs, notes: stderr lines of their own

#: The writer child: writes pairs k = 1, 2, … and after each interrupted
#: write checks what is on disk; reports JSON counts on stdout at the end.
WRITER = textwrap.dedent("""
    import json, os, signal, sys, time
    import numpy as np
    import mitsuba_phong
    mi = mitsuba_phong.init()
    from mitsuba_phong import io
    from mitsuba_phong.display import SHADER

    folder, count, mode = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    exr = os.path.join(folder, "out.exr")
    png = os.path.join(folder, "out.png")
    # drjit's thread pool running: signals land on its threads too
    mi.render(mi.load_file(mitsuba_phong.scene_path("sphere"), res="8", spp="1"))

    writing = []  # a signal interrupts writes only: the checks around them run to the end

    def interrupt(signum, frame):
        if writing:
            raise KeyboardInterrupt
    if mode == "signals":
        for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(signum, interrupt)

    def on_disk():
        e = float(np.array(mi.Bitmap(exr))[0, 0, 0]) if os.path.exists(exr) else None
        p = int(np.array(mi.Bitmap(png))[0, 0, 0]) if os.path.exists(png) else None
        return None if e is None else round(255 * e), p

    def write(k):
        writing.append(1)
        try:
            io.write_images(np.full((1, 1, 3), k / 255.0, np.float32), exr, display=SHADER)
        finally:
            writing.clear()

    write(1)
    print("ready", flush=True)
    counts = {"writes": 0, "interrupted": 0, "lost": 0, "mismatched": 0, "hidden right after": 0,
              "temporaries": 0}
    k = 1
    for _ in range(count):
        k = k % 254 + 1
        before = on_disk()
        try:
            write(k)
            counts["writes"] += 1
            continue
        except KeyboardInterrupt:
            counts["interrupted"] += 1
        e, p = on_disk()
        if e is None or p is None:
            counts["lost"] += 1
        elif e != p or (e, p) not in (before, (k, k)):
            counts["mismatched"] += 1
        counts["hidden right after"] += sum(1 for name in os.listdir(folder) if name.startswith("."))
        # the next write into the folder, where no signal interrupts: it removes
        # what an interrupted one left (a signal in Python's own machinery can
        # skip a cleanup), and repairs a pair
        io.write_images(np.full((1, 1, 3), k / 255.0, np.float32), exr, display=SHADER)
        counts["temporaries"] += sum(1 for name in os.listdir(folder) if name.startswith("."))
    print("COUNTS " + json.dumps(counts), flush=True)
""")


def _writer(folder, count, mode):
    return subprocess.Popen([sys.executable, "-c", WRITER, str(folder), str(count), mode],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def signals_during_writes(folder, writes: int, seed: int = 0, gap: float = 0.03) -> dict:
    """One process writes pairs over and over; SIGTERM, SIGINT and SIGHUP come
    at random moments (1 ms to ``gap`` seconds apart). Returns the counts: writes completed,
    interrupted, and after an interrupted write: a file lost, a pair that is
    neither the earlier nor the new one, hidden files right after it, and
    temporaries left after the next write into the folder."""
    rng = random.Random(seed)
    child = _writer(folder, writes, "signals")
    assert child.stdout.readline().strip() == "ready", child.communicate()
    while child.poll() is None:
        time.sleep(rng.uniform(0.001, gap))
        child.send_signal(rng.choice([signal.SIGTERM, signal.SIGINT, signal.SIGHUP]))
    out, err = child.communicate()
    line = next((x for x in out.splitlines() if x.startswith("COUNTS ")), None)
    assert line, f"the writer died: {child.returncode}\n{err[-2000:]}"
    import json

    return json.loads(line.removeprefix("COUNTS "))


def kills_during_writes(folder, kills: int, seed: int = 0) -> dict:
    """A process writes pairs until SIGKILL ends it at a random moment, then
    the next write into the folder runs; ``kills`` times. Counts: right after
    the kill a file missing at its name, a mismatched pair that no journal
    completes; after the next write a mismatched pair or a hidden file left."""
    import numpy as np

    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    import mitsuba as mi

    from mitsuba_phong import atomic, io
    from mitsuba_phong.display import SHADER

    rng = random.Random(seed)
    exr, png = os.path.join(folder, "out.exr"), os.path.join(folder, "out.png")
    counts = {"kills": 0, "missing": 0, "mismatched": 0, "after next write: mismatched": 0,
              "after next write: hidden files": 0}

    def values():
        return (round(255 * float(np.array(mi.Bitmap(exr))[0, 0, 0])), int(np.array(mi.Bitmap(png))[0, 0, 0]))

    for _ in range(kills):
        child = _writer(folder, 10 ** 6, "kill")
        assert child.stdout.readline().strip() == "ready", child.communicate()
        time.sleep(rng.uniform(0.0, 0.05))
        child.kill()
        child.communicate()
        counts["kills"] += 1
        if not (os.path.exists(exr) and os.path.exists(png)):
            counts["missing"] += 1
        else:
            e, p = values()
            journaled = any(n.endswith(atomic.JOURNAL_SUFFIX) for n in os.listdir(folder))
            counts["mismatched"] += int(e != p and not journaled)
        io.write_images(np.full((1, 1, 3), 255 / 255.0, np.float32), os.path.join(folder, "other.exr"),
                        display=SHADER)  # the next write into the folder
        if os.path.exists(exr) and os.path.exists(png):
            e, p = values()
            counts["after next write: mismatched"] += int(e != p)
        counts["after next write: hidden files"] += sum(1 for n in os.listdir(folder) if n.startswith("."))
        for name in os.listdir(folder):
            if name.startswith("."):
                os.unlink(os.path.join(folder, name))
    return counts


CONCURRENT = textwrap.dedent("""
    import sys
    import numpy as np
    import mitsuba_phong
    mitsuba_phong.init()
    from mitsuba_phong import io
    from mitsuba_phong.display import SHADER
    exr, first, count = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    for k in range(first, first + 2 * count, 2):
        io.write_images(np.full((1, 1, 3), k / 255.0, np.float32), exr, display=SHADER)
""")


def concurrent_writers(folder, rounds: int, writes: int = 20) -> dict:
    """Two processes write one pair ``writes`` times each (odd and even
    values), ``rounds`` times: how often the pair left is not one writer's."""
    import mitsuba as mi
    import numpy as np

    exr, png = os.path.join(folder, "out.exr"), os.path.join(folder, "out.png")
    counts = {"rounds": 0, "mismatched": 0}
    for _ in range(rounds):
        writers = [subprocess.Popen([sys.executable, "-c", CONCURRENT, exr, str(first), str(writes)])
                   for first in (1, 2)]
        for writer in writers:
            assert writer.wait(timeout=300) == 0
        e = round(255 * float(np.array(mi.Bitmap(exr))[0, 0, 0]))
        p = int(np.array(mi.Bitmap(png))[0, 0, 0])
        counts["rounds"] += 1
        counts["mismatched"] += int(e != p)
    return counts


#: The command line, run as `mitsuba-phong` runs it, marking the first line
#: of its main: the installation of the signal handlers (before it a signal
#: has Python's default effect, as in any program; on a loaded machine 2 of
#: 300 moments drawn from a mark written just before ``cli.run()`` fell there)
COMMAND = ("import os; from mitsuba_phong import cli; install = cli._install_signals; "
           "cli._install_signals = lambda: (install(), os.write(1, b'main\\n')); cli.run()")


def signal_at_random_moment(args, folder, delay: float, signum: int) -> dict:
    """Run ``mitsuba-phong ARGS`` in ``folder`` (an earlier out.exr/out.png
    pair there), send ``signum`` ``delay`` seconds after its main starts;
    returns its exit status, stderr, and what is left in the folder."""
    process = subprocess.Popen([sys.executable, "-c", COMMAND, *map(str, args)], cwd=folder,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert process.stdout.read(5) == b"main\n"
    time.sleep(delay)
    sent = time.monotonic()
    process.send_signal(signum)
    out, err = process.communicate(timeout=300)
    return {"status": process.returncode, "stderr": err.decode(errors="replace"),
            "files": sorted(os.listdir(folder)), "lead": time.monotonic() - sent}


def classify(result: dict, signum: int) -> str:
    """What a run that got ``signum`` ended as: "interrupted" (128 + the
    signal, one line saying so, no hidden file), "finished" (exit 0: the
    signal came after the work was done, and the process ended within 0.2 s
    of it), or what went wrong."""
    lines = [line for line in result["stderr"].splitlines() if line.strip() and "\r" not in line
             and not line.startswith(("render:", "sweep", "gallery", *DIAGNOSTICS))]
    if any(name.startswith(".") for name in result["files"]):
        return "hidden file left"
    if "Traceback" in result["stderr"] or "Fatal Python" in result["stderr"] or "terminate called" in \
            result["stderr"]:
        return "traceback or fatal error"
    if result["status"] < 0:
        return f"killed by {signal.Signals(-result['status']).name}"
    if result["status"] == 0:  # the signal came once the work was done: it changes nothing
        return "finished" if result["lead"] < 0.2 else "finished, the signal ignored"
    if result["status"] == 128 + signum and len(lines) == 1 and lines[0].startswith("mitsuba-phong: interrupted"):
        return "interrupted"
    return f"exit {result['status']}: {' | '.join(lines)[:200]}"
