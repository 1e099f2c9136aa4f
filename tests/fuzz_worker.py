"""Runs `mitsuba-phong` command lines one after another in one process, for
the fuzzer (tests/test_cli_fuzz.py): starting Python, Mitsuba and drjit once
instead of once per mutant makes hundreds of mutants fit the suite's budget.

Reads one JSON list of arguments per line on stdin; answers each with one line
``FUZZ-RESULT {"status": ..., "stderr": ...}`` on stdout (other lines on
stdout are Mitsuba's own log). ``status`` is main()'s exit status, or the
text of an exception that escaped it. A signal kills the process: the fuzzer
sees it as such.
"""

import contextlib
import io
import json
import sys
import traceback

from mitsuba_phong import cli


def run(args):
    stderr, stdout = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(stdout):
        try:
            status = cli.main(args)
        except SystemExit as exit:  # argparse's usage errors
            status = exit.code
        except BaseException:  # noqa: BLE001 - reported, not hidden: the fuzzer fails on it
            status = "exception: " + traceback.format_exc()
    return {"status": status, "stderr": stderr.getvalue()}


if __name__ == "__main__":
    for line in sys.stdin:
        print("FUZZ-RESULT " + json.dumps(run(json.loads(line))), flush=True)
