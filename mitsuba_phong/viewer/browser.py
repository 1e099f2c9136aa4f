"""Opening the viewer's URL in a browser without putting its token on a
command line (which ``ps`` shows every user of the machine): the browser
opens a file that only this user can read, which sends it on.

That file and its folder go with the process, however it ends. The end of
:func:`~.server.serve` removes them (:func:`remove_opened`); for every other
end — the command line's watchdog (``os._exit``), SIGKILL, an OOM kill — a
small reaper process removes them: it waits for the end of a pipe whose
only writer is this process, which the kernel closes when the process ends,
however. It runs in a session of its own, so that Ctrl-C or a closed
terminal, which signal the viewer's process group, leave it to do its work.
No hook to call before ``os._exit``: nothing of the viewer needs to run
for the file to go."""

from __future__ import annotations

import contextlib
import html
import os
import pathlib
import subprocess
import sys
import tempfile

#: The reaper: once its stdin ends (the viewer's process ended, or removed
#: the file itself), remove the paths it was given, the file before its folder.
REAPER = ("import os, sys\n"
          "sys.stdin.buffer.read()\n"
          "for path in sys.argv[1:]:\n"
          "    try:\n"
          "        (os.rmdir if os.path.isdir(path) else os.unlink)(path)\n"
          "    except OSError:\n"
          "        pass\n")

#: The files opened by this process, each with its reaper (None where it did not start).
OPENED: dict[str, subprocess.Popen | None] = {}


def reaper(*paths: str) -> subprocess.Popen | None:
    """A process that removes ``paths`` once this one ends; None where none
    could start (then only :func:`remove_opened` removes them)."""
    if not sys.executable:
        return None
    try:
        return subprocess.Popen([sys.executable, "-I", "-S", "-c", REAPER, *paths], stdin=subprocess.PIPE,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=os.name == "posix")
    except OSError:
        return None


def open_browser(url: str) -> str:
    """Open ``url`` in the browser through a file only this user can read
    (0600, in a 0700 folder). Returns the file; it and its folder are
    removed when the viewer ends (:func:`remove_opened`), or by their reaper
    when the process ends otherwise."""
    import webbrowser

    folder = tempfile.mkdtemp(prefix="mitsuba-phong-view-")  # 0700
    path = os.path.join(folder, "open.html")
    OPENED[path] = reaper(path, folder)  # before the token is on disk
    with open(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600), "w") as file:
        file.write(f'<!doctype html><meta http-equiv="refresh" content="0;url={html.escape(url)}">'
                   f'<a href="{html.escape(url)}">the viewer</a>\n')
    webbrowser.open(pathlib.Path(path).as_uri())
    return path


def remove_opened() -> None:
    """Remove the files :func:`open_browser` made, and their folders, now;
    their reapers end."""
    while OPENED:
        path, process = OPENED.popitem()
        for remove, target in ((os.unlink, path), (os.rmdir, os.path.dirname(path))):
            with contextlib.suppress(OSError):
                remove(target)
        if process is not None:
            with contextlib.suppress(OSError, subprocess.TimeoutExpired):
                process.stdin.close()
                process.wait(5)
