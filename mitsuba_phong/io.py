"""Writing files, in one place: the atomic writers (an error or Ctrl-C
leaves the earlier file, never a partial one: :func:`atomic_write`; missing
folders are created) and the lab's output formats — renders as a float EXR +
PNG preview pair, renamed together (:func:`write_images`), contact sheets of
previews (both 8-bit by a display transform: :mod:`mitsuba_phong.display`),
and the reports of the benchmark and docs scripts (markdown, JSON, a
matplotlib figure: :func:`write_report`).

This module is ``mitsuba_phong.io``: ``import io``, here as anywhere, is
still the standard library's (imports are absolute)."""

from __future__ import annotations

import contextlib
import io
import json
import os
import pathlib
import re
import signal
import tempfile
import threading
from collections.abc import Sequence

import mitsuba as mi
import numpy as np

from .display import SRGB, Display


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def _temporary(path: str):
    """A temporary file name beside ``path`` (so that a rename is atomic), with
    the mode a new file gets; removed unless it was renamed away. The folder
    is created where it is missing."""
    folder = os.path.dirname(os.path.abspath(path))
    with _naming(path):  # a folder that refuses files: the error names the file asked for
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.",
                                   suffix=os.path.splitext(path)[1], dir=folder)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 is not what a render should get
    try:
        yield tmp
    finally:
        if os.path.lexists(tmp):
            os.unlink(tmp)


@contextlib.contextmanager
def _signals_held():
    """Hold back (main thread, POSIX) every signal that has a Python handler
    while a few renames run: Ctrl-C's, and SIGTERM's and SIGHUP's from the
    command line. Their handlers raise, which must not happen between them."""
    main = threading.current_thread() is threading.main_thread()
    if main and hasattr(signal, "pthread_sigmask"):
        held = {s for s in signal.valid_signals() if callable(signal.getsignal(s))}
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
        try:
            yield
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)
    else:
        yield


@contextlib.contextmanager
def _naming(path: str):
    """OSErrors inside name ``path``, the file asked for, rather than a
    temporary (``cannot write 'x.exr': No space left on device``)."""
    try:
        yield
    except OSError as error:
        raise OSError(error.errno, error.strerror, path) from None


def atomic_write(path: str, write) -> None:
    """Call ``write(temporary_path)`` and rename the result onto ``path``: an
    error or Ctrl-C leaves any earlier file intact and no partial file.
    OSErrors name ``path``."""
    with _naming(path), _temporary(path) as tmp:
        write(tmp)
        os.replace(tmp, path)


def write_bytes(path: str, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    atomic_write(path, lambda tmp: pathlib.Path(tmp).write_bytes(data))


def _replace_together(renames) -> None:
    """``os.replace(tmp, path)`` for each (tmp, path, backup) in turn, all or
    none: each earlier file is first moved to its ``backup`` name, and if a
    rename fails the ones done are undone (the earlier files put back, new
    ones without an earlier file removed). OSErrors name the path."""
    done = []  # (path, its earlier file's backup or None), to undo
    try:
        for tmp, path, backup in renames:
            with _naming(path):
                # a folder stays, for the rename onto it to fail as "Is a directory"
                had = os.path.islink(path) or os.path.lexists(path) and not os.path.isdir(path)
                if had:
                    os.replace(path, backup)
                    done.append((path, backup))
                os.replace(tmp, path)
                if not had:
                    done.append((path, None))
    except BaseException:
        for path, backup in reversed(done):
            if backup is not None:
                os.replace(backup, path)
            else:
                os.unlink(path)
        raise


def write_exr(path: str, image, channel_names) -> None:
    """A float32 EXR with one named channel per last-axis entry of ``image``
    (``ambient.R`` and so on: layers that standard tools read), via OpenEXR."""
    import OpenEXR

    pixels = np.asarray(image, dtype=np.float32)
    channels = {name: np.ascontiguousarray(pixels[..., k]) for k, name in enumerate(channel_names)}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    # through a Python file: a full disk is then an OSError with its errno,
    # where OpenEXR's own file raises a RuntimeError
    with OpenEXR.File(header, channels) as exr, open(path, "wb") as file:
        exr.write(file)


def preview_path(exr_path: str) -> str:
    """The PNG preview :func:`write_images` writes beside an EXR."""
    return os.path.splitext(exr_path)[0] + ".png"


#: Film pixel formats as Mitsuba names them (hdrfilm's "luminance" is "y"):
#: their channels are the letters (YA: Y, A), then the AOVs'.
PIXEL_FORMATS = ("rgb", "rgba", "y", "ya", "xyz", "xyza")


def pixel_format(film: mi.Film) -> str:
    """The film's pixel format, one of PIXEL_FORMATS; Mitsuba shows it only in
    the film's description. Other films (e.g. spectral ones) are refused."""
    match = re.search(r"pixel_format = (\w+)", str(film))
    if not match or match[1] not in PIXEL_FORMATS:
        raise ValueError(f"a {film.class_name()} cannot be written as EXR; use an hdrfilm "
                         f"(pixel_format rgb, rgba, luminance, luminance_alpha, xyz or xyza)")
    return match[1]


def write_images(image: mi.TensorXf | np.ndarray, exr_path: str, aov_names: Sequence[str] = (),
                 pixel_format: str = "rgb", display: Display = SRGB) -> tuple[str, str]:
    """Write a rendered tensor as a float EXR — the ``pixel_format``'s
    channels (R, G, B; Y, A; …, see PIXEL_FORMATS) and, after them, the
    integrator's AOV channels named ``aov_names`` as layers, linear whatever
    the ``display`` — and an 8-bit PNG preview of the colour by ``display``
    beside it (same name, .png), atomically and
    as a pair: both are written to temporary files, then renamed with Ctrl-C
    held back, the second rename's failure undoing the first; an error or an
    interrupt leaves the earlier pair (or no file) or the new one. OSErrors
    (a full disk, a folder in the way) name the file they concern."""
    pixels = np.array(image, dtype=np.float32)
    base = list(pixel_format.upper())
    names = [*base, *aov_names]
    if pixels.shape[-1] < len(names):
        raise ValueError(f"the image has {pixels.shape[-1]} channels, {len(names)} names given")
    png_path = preview_path(exr_path)
    preview = mi.MemoryStream()  # encoded here, written by Python: see write_exr
    display.encode(mi.Bitmap(np.ascontiguousarray(pixels[..., :len(base)]),
                             getattr(mi.Bitmap.PixelFormat, pixel_format.upper()))).write(
        preview, mi.Bitmap.FileFormat.PNG)
    with _temporary(exr_path) as exr_tmp, _temporary(png_path) as png_tmp, \
            _temporary(exr_path) as exr_backup, _temporary(png_path) as png_backup:
        with _naming(png_path), open(png_tmp, "wb") as file:
            file.write(preview.raw_buffer())
        with _naming(exr_path):  # the large file last: a full disk stops it before any rename
            write_exr(exr_tmp, pixels[..., :len(names)], names)
        with _signals_held():
            _replace_together([(exr_tmp, exr_path, exr_backup), (png_tmp, png_path, png_backup)])
    return exr_path, png_path


def figure_png(fig, dpi: int = 80) -> bytes:
    """A matplotlib figure as PNG bytes: rendered before anything is written,
    so that a plotting error leaves every file as it was."""
    png = io.BytesIO()
    fig.savefig(png, dpi=dpi)
    return png.getvalue()


def contact_sheet(images: Sequence[mi.TensorXf | np.ndarray], path: str, labels: Sequence[str],
                  columns: int | None = None, display: Display = SRGB) -> None:
    """Labelled 8-bit previews of ``images`` by ``display`` in rows of
    ``columns`` (default: one row), written atomically as a PNG at ``path``
    (matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = columns or len(images)
    rows = -(-len(images) // columns)
    # a fixed grid of 2.6 x 2.9 inch cells (the title in the top 0.3 inch), laid
    # out by hand: tight_layout took most of the time of a 15-figure sheet
    width, height, title = 2.6, 2.9, 0.3
    fig = plt.figure(figsize=(width * columns, height * rows))
    for k, (image, label) in enumerate(zip(images, labels)):
        row, column = divmod(k, columns)
        ax = fig.add_axes(((column * width + 0.05) / (width * columns),
                           ((rows - 1 - row) * height + 0.05) / (height * rows),
                           (width - 0.1) / (width * columns), (height - title - 0.1) / (height * rows)))
        ax.axis("off")
        rgb = np.array(display.encode(
            mi.Bitmap(np.ascontiguousarray(np.array(image)[..., :3], dtype=np.float32))))
        ax.imshow(rgb, interpolation="antialiased")
        ax.set_title(label, fontsize=9)
    png = figure_png(fig, dpi=100)
    plt.close(fig)
    write_bytes(path, png)


def write_report(folder, name: str, markdown: str, data: dict | None = None, fig=None,
                 dpi: int = 80) -> list[str]:
    """A report in ``folder`` (created if missing): ``name.png`` from the
    matplotlib ``fig``, ``name.json`` from ``data`` (where given), then
    ``name.md`` from ``markdown`` (last: it may show the figure). Each file
    is written atomically. Returns the paths written."""
    folder = pathlib.Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files = []
    if fig is not None:
        files.append((folder / f"{name}.png", figure_png(fig, dpi)))
    if data is not None:
        files.append((folder / f"{name}.json", json.dumps(data, indent=1).encode()))
    files.append((folder / f"{name}.md", markdown.encode()))
    for path, content in files:
        write_bytes(str(path), content)
    return [str(path) for path, _ in files]
