"""The default test run, again and again, while another process keeps every
core busy: the check that the suite does not flake on a loaded CI machine.

    .venv/bin/python scripts/busy_suite.py [--runs 10] [--command "make test"]

A busy loop per core (child processes of this script) spins for the
whole time; each run is the README's test command (``make test``: the
default pytest run, and the AVX2 rerun where the CPU has AVX-512). Prints a
line per run (exit status, minutes, the failed tests) and a summary; each
run's output goes to ``out/busy_suite/run-N.log``. Exit status 0 when every
run passed. It stops at the first failure unless ``--keep-going``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import pathlib
import re
import statistics
import subprocess
import sys
import time

REPO = pathlib.Path(__file__).resolve().parent.parent


def spin():
    while True:
        pass


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10, help="runs of the suite (default: 10)")
    parser.add_argument("--command", default="make test", help="the test command (default: make test)")
    parser.add_argument("--cores", type=int, default=os.cpu_count(),
                        help="busy workers (default: one per core)")
    parser.add_argument("--keep-going", action="store_true", help="do not stop at a failed run")
    args = parser.parse_args()

    logs = REPO / "out" / "busy_suite"
    logs.mkdir(parents=True, exist_ok=True)
    spinners = [multiprocessing.Process(target=spin, daemon=True) for _ in range(args.cores)]
    for spinner in spinners:
        spinner.start()
    print(f"{args.cores} busy processes; {args.runs} runs of `{args.command}`", flush=True)
    minutes, failures = [], 0
    try:
        for run in range(1, args.runs + 1):
            start = time.monotonic()
            log = logs / f"run-{run}.log"
            with open(log, "w") as out:
                status = subprocess.call(args.command, shell=True, cwd=REPO, stdout=out,
                                         stderr=subprocess.STDOUT)
            minutes.append((time.monotonic() - start) / 60)
            text = log.read_text(errors="replace")
            failed = re.findall(r"^FAILED (\S+)", text, re.MULTILINE)
            summaries = re.findall(r"^=+ (.*(?:passed|failed|error).*) =+$", text, re.MULTILINE)
            print(f"run {run}: exit {status}, {minutes[-1]:.1f} min; {' | '.join(summaries)}"
                  + (f"; failed: {', '.join(failed)}" if failed else ""), flush=True)
            if status != 0:
                failures += 1
                if not args.keep_going:
                    break
    finally:
        for spinner in spinners:
            spinner.terminate()
            spinner.join()
    print(f"{len(minutes) - failures} of {len(minutes)} runs passed; minutes per run: median "
          f"{statistics.median(minutes):.1f}, max {max(minutes):.1f}; logs in {logs}")
    return 0 if failures == 0 and len(minutes) == args.runs else 1


if __name__ == "__main__":
    sys.exit(main())
