"""The command line's errors: one line each, exit status 1."""

from __future__ import annotations

import contextlib


class CLIError(Exception):
    """A user error, printed as one line."""


class StdoutLost(Exception):
    """Standard output took no more (closed, a reader gone, a full disk):
    ``errno`` says which. The command ends there, its work so far kept."""

    def __init__(self, errno: int, reason: str):
        super().__init__(reason)
        self.errno = errno


@contextlib.contextmanager
def plugin_errors():
    """Mitsuba's, the plugins' and the library's errors as one-line CLIErrors."""
    try:
        yield
    except (RuntimeError, ValueError) as error:
        from mitsuba_phong.rendering import raised_in_render
        from mitsuba_phong.validate import one_line

        cause = raised_in_render(error)  # errors raised inside a plugin during the render
        if isinstance(cause, KeyboardInterrupt):  # Ctrl-C while Mitsuba ran a Python plugin
            raise cause from None
        # Mitsuba's and the gate's errors say what they are; others (a model's own
        # code raising KeyError) are named by their type
        text = str(cause) if isinstance(cause, (RuntimeError, ValueError)) else f"{type(cause).__name__}: {cause}"
        raise CLIError(one_line(text)) from None
