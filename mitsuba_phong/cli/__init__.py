"""Command line: ``mitsuba-phong render SCENE [-o OUT.exr] [options]``,
``mitsuba-phong sweep SCENE --param P --values A,B,... -o DIR``,
``mitsuba-phong gallery DIR``, ``mitsuba-phong view SCENE``,
``mitsuba-phong accuracy SCENE -o DIR`` (render time against RMS error for
the knobs the scene calls for),
``mitsuba-phong scenes`` (the bundled scenes), ``mitsuba-phong models`` (the
registered shading models, with what they declare), ``mitsuba-phong check
FILE.py`` (a file's shading models held to their claims), ``mitsuba-phong
llvm`` (the libLLVM drjit will use). SCENE is a scene file or, where no such file
exists, a bundled scene's name; it loads through
:class:`mitsuba_phong.scene.SceneFile` (``-D name=value`` substitutes
``$name`` in the XML, ``--model`` puts a shading model on every BSDF,
``--models FILE.py`` registers a script's models first).

Follows the ``mitsuba`` command's conventions (the image is written beside
the scene file). Output folders that do not exist are created. Every error
is one line on stderr and exit status 1; a usage error (an unknown option)
is exit status 2; a ``--target-error`` render the lab cannot vouch for is
exit status 3 (the image written, the line before saying why). Ctrl-C,
SIGTERM and SIGHUP, at any moment from the start of ``main`` (so while
mitsuba and drjit load too), remove temporary files and end with one line
saying what was written, exit status 128 + the signal's number (130 for
Ctrl-C). stdout carries the output (the files written, a listing, a URL),
stderr the diagnostics (what renders, notes, warnings as one line each). A
reader of stdout that goes away (``| head -1``) ends the command there,
quietly, as SIGPIPE ends a Unix tool: the files written so far kept, exit
status 141 (128 + SIGPIPE); a stdout that is closed or full ends it with one
line and status 1.

The package: this module (entry, signals, errors), :mod:`.commands` (one
class a command, :data:`~.commands.COMMANDS`), :mod:`.options` (the option
groups they share), :mod:`.outputs` (the output
policy), :mod:`.errors`.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import signal
import sys
import threading
import warnings

from mitsuba_phong import interrupts

from .commands import COMMANDS, Render
from .errors import CLIError, StdoutLost
from .outputs import RUN

__all__ = ["CLIError", "main", "parser", "run"]

#: The signals that end a command as Ctrl-C does.
INTERRUPTS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: Seconds a signal may wait for Python to take it (a kernel that runs on,
#: a loader in C++) before the command ends at once, as it would have.
GRACE = 1.0
#: The exit status of a command whose stdout's reader went away (128 + SIGPIPE).
BROKEN_PIPE = 128 + signal.SIGPIPE


def parser() -> argparse.ArgumentParser:
    """The argument parser, assembled from :data:`COMMANDS`."""
    from mitsuba_phong import __version__

    p = argparse.ArgumentParser(
        prog="mitsuba-phong",
        description="The classic course lighting model (two-tone ambient, Lambert, Phong) as "
                    "Mitsuba 3 plugins: render scenes, sweep a parameter, draw the lecture's "
                    "figures, view a scene live, list the bundled scenes and the shading models.",
        epilog=f"exit status: 0 success, 1 error, 2 usage, {Render.CANNOT_VOUCH} a --target-error render the "
               "lab cannot vouch for (the image written), 130 interrupted (128 + the signal), 141 the reader of "
               "stdout went away")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = p.add_subparsers(dest="command", required=True)
    for command in COMMANDS.values():
        sub = commands.add_parser(command.name, help=command.help,
                                  parents=[options() for options in command.parents])
        command.arguments(sub)
    return p


def _on_signal(signum, frame):
    """Record the signal: the work stops at its next safe point
    (:mod:`mitsuba_phong.interrupts`), or the watchdog ends it."""
    interrupts.request(signum)


def _closing_line(signum: int) -> str:
    by = "" if signum == signal.SIGINT else f" by {signal.Signals(signum).name}"
    return f"mitsuba-phong: interrupted{by}; {RUN.summary()}"


def _interrupted() -> int:
    signum = interrupts.requested() or signal.SIGINT
    if RUN.end():
        print(_closing_line(signum), file=sys.stderr)
    return 128 + signum


def _watch(wakeup: int) -> None:
    """The watchdog thread: each signal's number arrives on ``wakeup`` (the C
    handler writes it, whichever thread the signal landed on and whatever the
    main thread runs); one the main thread has not ended the command for
    within GRACE seconds ends it here: between atomic renames, never in one
    (:data:`mitsuba_phong.atomic.CRITICAL`), the temporaries removed, the
    closing line, the exit status."""
    import time

    from mitsuba_phong import atomic

    while True:
        try:
            data = os.read(wakeup, 64)
        except OSError:
            return
        numbers = [n for n in data if n in INTERRUPTS]
        if not numbers:
            continue
        time.sleep(GRACE)
        with atomic.CRITICAL:
            if not RUN.active or not RUN.end():
                continue  # no command runs, or the main thread is ending it
            for tmp in atomic.live_temporaries():
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
            with contextlib.suppress(Exception):  # a progress bar ends its line before the message
                from tqdm import tqdm

                for bar in list(tqdm._instances):
                    bar.close()
            signum = interrupts.requested() or numbers[0]
            os.write(2, (_closing_line(signum) + "\n").encode())
            os._exit(128 + signum)


_watchdog: list[threading.Thread] = []  # started once a process


def _install_signals() -> None:
    """The handlers of INTERRUPTS, and the watchdog that backs them."""
    for signum in INTERRUPTS:
        signal.signal(signum, _on_signal)
    if not _watchdog:
        read, write = os.pipe()
        os.set_blocking(write, False)
        signal.set_wakeup_fd(write, warn_on_full_buffer=False)
        _watchdog.append(threading.Thread(target=_watch, args=(read,), name="mitsuba-phong signals", daemon=True))
        _watchdog[0].start()


def main(argv=None) -> int:
    """Run one command in this process; returns the exit status. The signal
    handlers it installs are put back afterwards."""
    return _main(argv, restore=True)


def _main(argv, restore: bool) -> int:
    RUN.reset()
    previous = {}
    if threading.current_thread() is threading.main_thread():
        # first: a signal while mitsuba and drjit load must not print a traceback
        previous = {signum: signal.getsignal(signum) for signum in INTERRUPTS}
        _install_signals()
    RUN.active = True
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _warning
            return _command(argv)
    finally:
        RUN.active = False  # the command is over: a signal from here on changes nothing
        if restore:  # a caller in this process gets its own back
            for signum, handler in previous.items():
                signal.signal(signum, handler)


def _error(message: str) -> int:
    if RUN.end():
        print(f"mitsuba-phong: error: {message}", file=sys.stderr)
    return 1


def _warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning (the library's: an untrusted file ignored, a count rounded) as one line."""
    print(f"mitsuba-phong: warning: {message}", file=sys.stderr, flush=True)


def _command(argv) -> int:
    try:
        args = parser().parse_args(argv)
        status = COMMANDS[args.command].run(args) or 0  # Render.CANNOT_VOUCH: the lab cannot vouch for the error
        interrupts.check()  # a signal during the last steps: the line says what was written
    except KeyboardInterrupt:
        if not interrupts.requested():  # the handlers only record signals: code raised it
            return _error("KeyboardInterrupt raised by a plugin's or model's code, not by a signal")
        return _interrupted()
    except (BrokenPipeError, StdoutLost) as error:
        if interrupts.requested():
            return _interrupted()
        if getattr(error, "errno", None) == errno.EPIPE:
            RUN.end()  # quietly, as SIGPIPE ends a Unix tool
            return BROKEN_PIPE
        return _error(f"cannot write to standard output: {error}")
    except CLIError as error:
        if interrupts.requested():
            return _interrupted()
        return _error(str(error))
    except Exception:
        if interrupts.requested():  # a signal surfaced as another error
            return _interrupted()
        raise
    except SystemExit as exit:  # argparse's usage errors, --help, --version
        if interrupts.requested():
            return _interrupted()
        return exit.code if isinstance(exit.code, int) else 2
    return status


def _standard_streams() -> None:
    """A standard stream the process started without (``>&-``) gets
    /dev/null at its descriptor, so that no file the command opens takes
    that number (C++ code writes to 1 and 2 whatever Python's sys.stdout).
    A closed stdout stays None for :func:`~.outputs.show` to refuse; a closed
    stderr becomes /dev/null for Python too."""
    for fd, mode in ((0, os.O_RDONLY), (1, os.O_WRONLY), (2, os.O_WRONLY)):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, mode)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
            if fd == 2:
                sys.stderr = open(fd, "w", closefd=False)


def run() -> None:
    """The ``mitsuba-phong`` command: the command, then the process ends
    without Python's finalization, which drjit's threads may still be in the
    middle of (``Fatal Python error: PyThreadState_Get … finalizing``), and
    without a temporary left by a cleanup that a signal cut short. Its
    first statement installs the signal handlers: before it a signal has
    Python's default effect, as in any program."""
    _install_signals()
    _standard_streams()
    try:
        status = _main(None, restore=False)
    except KeyboardInterrupt:  # a signal in the last statements of the command
        status = _interrupted()
    except BrokenPipeError:  # a diagnostic, after the command, to a reader gone
        status = BROKEN_PIPE
    except BaseException:  # an unforeseen error: its traceback, as Python prints one
        import traceback

        traceback.print_exc()
        status = 1
    from mitsuba_phong import atomic

    with atomic.CRITICAL:
        for tmp in atomic.live_temporaries():
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(status)


if __name__ == "__main__":
    run()
