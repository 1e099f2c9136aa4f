"""Command line: ``mitsuba-phong render SCENE [-o OUT.exr] [options]``,
``mitsuba-phong sweep SCENE --param P --values A,B,... -o DIR``,
``mitsuba-phong gallery DIR``, ``mitsuba-phong view SCENE``,
``mitsuba-phong scenes`` (the bundled scenes), ``mitsuba-phong models`` (the
registered shading models, with what they declare), ``mitsuba-phong llvm``
(the libLLVM drjit will use). SCENE is a scene file or, where no such file
exists, a bundled scene's name; it loads through
:class:`mitsuba_phong.scene.SceneFile` (``-D name=value`` substitutes
``$name`` in the XML, ``--model`` puts a shading model on every BSDF,
``--models FILE.py`` registers a script's models first).

Follows the ``mitsuba`` command's conventions (the image is written beside
the scene file). Output folders that do not exist are created. Every error
is one line on stderr and exit status 1; a usage error (an unknown option)
is exit status 2. Ctrl-C, SIGTERM and SIGHUP, at any moment from the start of
``main`` (so while mitsuba and drjit load too), remove temporary files and
end with one line saying what was written, exit status 128 + the signal's
number (130 for Ctrl-C).

The package: this module (entry, signals, errors), :mod:`.commands` (one
class a command, :data:`~.commands.COMMANDS`), :mod:`.outputs` (the output
policy), :mod:`.errors`.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from .commands import COMMANDS
from .errors import CLIError
from .outputs import RUN

__all__ = ["CLIError", "main", "parser"]

#: The signals that end a command as Ctrl-C does.
INTERRUPTS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def parser() -> argparse.ArgumentParser:
    """The argument parser, assembled from :data:`COMMANDS`."""
    from mitsuba_phong import __version__

    p = argparse.ArgumentParser(
        prog="mitsuba-phong",
        description="The classic course lighting model (two-tone ambient, Lambert, Phong) as "
                    "Mitsuba 3 plugins: render scenes, sweep a parameter, draw the lecture's "
                    "figures, view a scene live, list the bundled scenes and the shading models.",
        epilog="exit status: 0 success, 1 error, 2 usage, 130 interrupted (128 + the signal)")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = p.add_subparsers(dest="command", required=True)
    for command in COMMANDS.values():
        sub = commands.add_parser(command.name, help=command.help,
                                  parents=[options() for options in command.parents])
        command.arguments(sub)
    return p


def _on_signal(signum, frame):
    RUN.signals.append(signum)
    raise KeyboardInterrupt


def _interrupted() -> int:
    signum = RUN.signals[0] if RUN.signals else signal.SIGINT
    by = "" if signum == signal.SIGINT else f" by {signal.Signals(signum).name}"
    print(f"mitsuba-phong: interrupted{by}; {RUN.summary()}", file=sys.stderr)
    return 128 + signum


def main(argv=None) -> int:
    """Run one command; returns the exit status."""
    RUN.reset()
    if threading.current_thread() is threading.main_thread():
        # first: a signal while mitsuba and drjit load must not print a traceback
        for signum in INTERRUPTS:
            signal.signal(signum, _on_signal)
    try:
        args = parser().parse_args(argv)
        COMMANDS[args.command].run(args)
    except KeyboardInterrupt:
        return _interrupted()
    except CLIError as error:
        if RUN.signals:
            return _interrupted()
        print(f"mitsuba-phong: error: {error}", file=sys.stderr)
        return 1
    except Exception:
        if RUN.signals:  # a signal surfaced as another error
            return _interrupted()
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
