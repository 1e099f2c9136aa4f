"""The command line's output policy: folders checked before anything renders
and created after, inputs never overwritten, renders with non-finite pixels
set aside, and the line that says what was written when a signal ends the
command (:data:`RUN`)."""

from __future__ import annotations

import errno
import os
import sys
import tempfile
import threading

from .errors import CLIError, StdoutLost


def show(text: str) -> None:
    """A line of the command's output (a file written, a listing, a URL) on
    stdout, at once: one that stdout cannot take is :class:`StdoutLost`."""
    if sys.stdout is None:  # started with stdout closed
        raise StdoutLost(errno.EBADF, os.strerror(errno.EBADF))
    try:
        sys.stdout.write(text + "\n")
        sys.stdout.flush()
    except OSError as error:
        raise StdoutLost(error.errno, error.strerror or str(error)) from None


def note(text: str) -> None:
    """A diagnostic line (what runs, what was rounded or repaired) on stderr."""
    print(text, file=sys.stderr, flush=True)


class Run:
    """The running command: whether one runs (signals are then this
    package's to handle: :mod:`mitsuba_phong.interrupts` records them), its
    outputs once known (what :meth:`summary` reports), and the one closing
    line (:meth:`end`)."""

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        """A new command: no signal yet, no outputs known."""
        from mitsuba_phong import interrupts

        interrupts.clear()
        self.outputs = None
        self.active = False
        self._ended = threading.Lock()

    def end(self) -> bool:
        """Claim the one closing line (the main thread, or a face that ends
        the process at once); False once it is claimed."""
        return self._ended.acquire(blocking=False)

    def summary(self) -> str:
        return self.outputs.summary() if self.outputs else "no output written"


#: The command that runs in this process.
RUN = Run()


def check_folder(folder: str) -> None:
    """A folder the command may write into: one that exists and is writable,
    or one that :func:`make_folder` can create (its nearest existing parent a
    writable folder)."""
    existing = os.path.abspath(folder)
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise CLIError(f"output folder '{folder}': '{existing}' is a file, not a folder")
    not_writable = f"output folder '{folder}' is not writable" + (
        f" ('{existing}' is not)" if existing != os.path.abspath(folder) else "")
    if not os.access(existing, os.W_OK):
        raise CLIError(not_writable)
    try:  # a file made there: permissions alone miss /proc, read-only mounts. Unnamed
        # (O_TMPFILE where the system has it), so that a signal cannot leave it behind
        tempfile.TemporaryFile(dir=existing).close()
    except OSError as error:
        raise CLIError(f"{not_writable}: {error.strerror or error}") from None


def make_folder(folder: str) -> None:
    """Create the output folder (and its parents) once the inputs are checked."""
    try:
        os.makedirs(folder or ".", exist_ok=True)
    except OSError as error:
        raise CLIError(f"cannot create the output folder '{folder}': "
                       f"{error.strerror or error}") from None


def check_output(output: str) -> None:
    """An EXR name to render to, in a folder the command may write into."""
    if os.path.isdir(output):
        raise CLIError(f"output '{output}' is a folder; give a file name ending in .exr")
    if not output.endswith(".exr"):
        raise CLIError(f"output '{output}' must end in .exr (a PNG preview is written beside it)")
    check_names(outputs_of(output))
    check_folder(os.path.dirname(output) or ".")


def check_names(paths) -> None:
    """Refuse, before anything renders, a file name too long to be written."""
    from mitsuba_phong import atomic

    paths = list(paths)
    for path in paths:
        try:
            atomic.check_name(path)
        except OSError as error:
            beside = f" (written with '{paths[0]}')" if path != paths[0] else ""
            raise CLIError(f"cannot write '{path}'{beside}: {error.strerror}") from None


def default_output(scene: str) -> str:
    """SCENE.exr beside the scene file, as Mitsuba's ``mitsuba`` writes it; a
    bundled scene's in the working folder (not inside the installed package)."""
    from mitsuba_phong import bundled

    output = os.path.splitext(scene)[0] + ".exr"
    if os.path.realpath(os.path.dirname(scene)) == os.path.realpath(bundled.SCENES):
        return os.path.basename(output)
    return output


def check_room(folder: str, exrs, film) -> None:
    """Refuse, before the first frame, a sweep whose files cannot fit on the
    output folder's disk: each frame's EXR (4 bytes a channel, before its
    compression) and PNG (3 bytes a pixel) at most."""
    import shutil

    existing = os.path.abspath(folder)
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    width, height = (int(v) for v in film.crop_size())
    needed = len(exrs) * width * height * (4 * max(film.base_channels_count(), 3) + 3)
    free = shutil.disk_usage(existing).free
    if needed > free:
        raise CLIError(f"{len(exrs):,} frames of {width}×{height} need up to {needed / 2 ** 30:.1f} GiB; "
                       f"the disk of '{folder}' has {free / 2 ** 30:.1f} GiB free: sweep fewer values, or "
                       f"render smaller frames")


def check_not_inputs(outputs, inputs) -> None:
    """Refuse, before rendering, an output that is (the same file as) an input."""
    for output in outputs:
        for source in inputs:
            if os.path.exists(output) and os.path.samefile(output, source):
                raise CLIError(f"output '{output}' would overwrite '{source}', an input of the "
                               f"render; choose another output name")


def _identity(path: str):
    """What tells a file at ``path`` from the one a rename puts there."""
    try:
        status = os.stat(path)
    except OSError:
        return None
    return status.st_dev, status.st_ino, status.st_mtime_ns


class Outputs:
    """A command's output files, to say which were written when a signal
    ends it: those that are new files since the command started (a signal
    can land right after a rename, before the writer returns)."""

    def __init__(self, exrs, unit: str, sheet: str | None = None):
        self.exrs, self.unit, self.sheet = list(exrs), unit, sheet
        self.before = {path: _identity(path) for path in [*self.exrs, sheet] if path}

    def _written(self, path) -> bool:
        return _identity(path) != self.before[path]

    def summary(self) -> str:
        written = [path for path in self.exrs if self._written(path)]
        if not written:
            return "no output written"
        listed = ", ".join(written) if len(written) <= 2 else f"{written[0]} … {written[-1]}"
        text = (f"wrote {len(written)} of {len(self.exrs)} {self.unit} ({listed}, "
                f"{'each ' if len(written) > 1 else ''}with its .png preview)")
        if self.sheet:
            text += (f"; and the contact sheet {self.sheet}" if self._written(self.sheet)
                     else f"; the contact sheet {self.sheet} was not written")
        return text


class Saves:
    """The viewer's saves, for the line a signal ends it with (bounded:
    :meth:`mitsuba_phong.viewer.session.Session.summary`)."""

    def __init__(self, session):
        self.session = session

    def summary(self) -> str:
        return self.session.summary()


def outputs_of(output: str) -> list[str]:
    """Every file a render to ``output`` may write: the EXR and its preview,
    or the pair for inspection of a render with bad pixels."""
    from mitsuba_phong import io

    return [path for exr in (output, io.inspection_path(output)) for path in (exr, io.preview_path(exr))]


def write_render(image, output: str, aovs=(), pixel_format: str = "rgb", *, display) -> None:
    """Write the EXR/PNG pair of a render at ``output`` (the PNG by the
    display transform ``display``), unless a pixel is bad (NaN, infinite, a
    negative colour): then the pair for inspection, and a CLIError saying
    what and where (:func:`mitsuba_phong.io.write_checked`)."""
    from mitsuba_phong import io

    try:
        write(io.write_checked, image, output, aovs, pixel_format, display)
    except io.BadPixels as error:
        for path in error.written:
            show(path)
        raise CLIError(str(error)) from None


def write(writer, *args) -> None:
    """``writer(*args)`` (``args[1]``: the path), unless a signal came (a
    safe point); shows the paths written; OSErrors as one line."""
    from mitsuba_phong import interrupts

    interrupts.check()
    try:
        paths = writer(*args)
    except OSError as error:
        raise CLIError(f"cannot write '{error.filename or args[1]}': "
                       f"{error.strerror or error}") from None
    for path in paths or []:
        show(path)
