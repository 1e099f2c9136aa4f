"""Faults at random moments, many times over, and what they did: the
figures behind docs/reliability.md (the tests run the same probes,
tests/faults.py, at a size their budget holds).

    .venv/bin/python scripts/fault_soak.py [--writes 1500] [--kills 100] [--rounds 20] [--runs 200]

- signals during writes: SIGTERM, SIGINT and SIGHUP at random moments while
  one process writes EXR + PNG pairs (drjit's threads running, so that
  signals land on them too): files lost, pairs mismatched, temporaries left;
- kills during writes: SIGKILL at a random moment, then the next write into
  the folder: a file missing at its name, a mismatched pair;
- two writers of one pair: how often the pair left is not one writer's;
- a signal at a random moment of `mitsuba-phong render` (from the first
  line of its main to its exit): how each run ended.
"""

import argparse
import collections
import os
import random
import signal
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))

import faults  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--writes", type=int, default=1500)
    parser.add_argument("--kills", type=int, default=100)
    parser.add_argument("--rounds", type=int, default=20)
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        # signals 1 to 8 ms apart: most writes are interrupted, at every moment of them
        print("signals during writes:", faults.signals_during_writes(folder, args.writes, args.seed, gap=0.008),
              flush=True)
    with tempfile.TemporaryDirectory() as folder:
        print("kills during writes:", faults.kills_during_writes(folder, args.kills, args.seed), flush=True)
    with tempfile.TemporaryDirectory() as folder:
        try:
            print("two writers of one pair:", faults.concurrent_writers(folder, args.rounds), flush=True)
        except AssertionError:
            print("two writers of one pair: a writer failed (its traceback above)", flush=True)
    rng = random.Random(args.seed)
    outcomes = collections.Counter()
    for _ in range(args.runs):
        signum = rng.choice([signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
        with tempfile.TemporaryDirectory() as folder:
            for name in ("out.exr", "out.png"):
                with open(os.path.join(folder, name), "wb") as file:
                    file.write(b"earlier " + name.encode())
            result = faults.signal_at_random_moment(
                ["render", "sphere", "-D", "res=32", "--spp", "4", "-o", "out.exr"], folder,
                rng.uniform(0.0, 1.2), signum)
            outcome = faults.classify(result, signum)
            if outcome == "interrupted":  # the earlier pair, or a new one: never one of each
                earlier = [open(os.path.join(folder, n), "rb").read().startswith(b"earlier") for n in
                           ("out.exr", "out.png")]
                outcome = "interrupted, mixed pair" if earlier[0] != earlier[1] else outcome
            outcomes[outcome] += 1
    print(f"a signal at a random moment of {args.runs} renders:", dict(outcomes.most_common()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
