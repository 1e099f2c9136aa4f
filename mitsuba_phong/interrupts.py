"""Interruptions at safe points. A signal handler that raises wherever the
main thread happens to be can land inside C++ that called back into
Python (Mitsuba's loader: ``terminate called after throwing an instance of
'nanobind::python_error'``), inside a cleanup Python runs for a collected
object (the exception printed and lost), or between two steps that belong
together. So the command line's handlers only record a signal here
(:func:`request`), and the lab's long loops ask at safe points — before a
render pass, a sweep's frame, a gallery figure, a file written — where
:func:`check` raises KeyboardInterrupt. (Code that never reaches a safe
point, a kernel that runs for minutes, is the command line's watchdog's.)

Standard library only."""

from __future__ import annotations

_requested: list[int] = []


def request(signum: int) -> None:
    """Record that signal ``signum`` asks the work to stop."""
    _requested.append(signum)


def requested() -> int | None:
    """The first signal that asked the work to stop, or None."""
    return _requested[0] if _requested else None


def check() -> None:
    """A safe point: raise KeyboardInterrupt if a signal asked the work to stop."""
    if _requested:
        raise KeyboardInterrupt


def clear() -> None:
    """Forget the requests (a new command starts)."""
    _requested.clear()
