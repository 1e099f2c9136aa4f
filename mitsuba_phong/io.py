"""Writing files, in one place: the atomic writers (an error, a signal or a
kill leaves the earlier file, never a partial one: :func:`atomic_write`, on
:mod:`mitsuba_phong.atomic`; missing folders are created) and the lab's
output formats — renders as a float EXR +
PNG preview pair, renamed together (:func:`write_images`), contact sheets of
previews (both 8-bit by a display transform: :mod:`mitsuba_phong.display`),
and the reports of the benchmark and docs scripts (markdown, JSON, a
matplotlib figure: :func:`write_report`).

This module is ``mitsuba_phong.io``: ``import io``, here as anywhere, is
still the standard library's (imports are absolute)."""

from __future__ import annotations

import io
import json
import os
import pathlib
import re
from collections.abc import Sequence

import mitsuba as mi
import numpy as np

from . import atomic
from .display import SRGB, Display


def atomic_write(path: str, write) -> None:
    """Call ``write(temporary_path)`` and rename the result onto ``path``: an
    error or a signal leaves any earlier file intact and no partial file
    (:mod:`mitsuba_phong.atomic`). OSErrors name ``path``."""
    atomic.write(path, write)


def write_bytes(path: str, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    atomic_write(path, lambda tmp: pathlib.Path(tmp).write_bytes(data))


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
    as a pair (:func:`mitsuba_phong.atomic.replacing`): an error, a signal,
    a kill or a second writer leaves the earlier pair (or no file) or one
    writer's new pair. OSErrors (a full disk, a folder in the way) name the
    file they concern."""
    if not str(exr_path).endswith(".exr"):  # the command line's refusals, for every caller
        raise ValueError(f"output '{exr_path}' must end in .exr (a PNG preview is written beside it)")
    if os.path.isdir(exr_path):
        raise ValueError(f"output '{exr_path}' is a folder; give a file name ending in .exr")
    if pixel_format not in PIXEL_FORMATS:
        raise ValueError(f"pixel_format must be one of {', '.join(PIXEL_FORMATS)}, got {pixel_format!r}")
    pixels = np.array(image, dtype=np.float32)
    base = list(pixel_format.upper())
    names = [*base, *aov_names]
    if pixels.ndim != 3 or pixels.shape[-1] < len(names):
        raise ValueError(f"the image must be (height, width, channels) with at least {len(names)} channels "
                         f"({', '.join(names)}), got the shape {pixels.shape}")
    png_path = preview_path(exr_path)
    preview = mi.MemoryStream()  # encoded here, written by Python: see write_exr
    display.encode(mi.Bitmap(np.ascontiguousarray(pixels[..., :len(base)]),
                             getattr(mi.Bitmap.PixelFormat, pixel_format.upper()))).write(
        preview, mi.Bitmap.FileFormat.PNG)
    with atomic.replacing([exr_path, png_path]) as (exr_tmp, png_tmp):
        with atomic.naming(png_path), open(png_tmp, "wb") as file:
            file.write(preview.raw_buffer())
        with atomic.naming(exr_path):  # the large file last: a full disk stops it before any rename
            write_exr(exr_tmp, pixels[..., :len(names)], names)
    return exr_path, png_path


class BadPixels(ValueError):
    """A render with pixels no image should have: :func:`write_checked`
    wrote it for inspection instead (``written``: those files)."""

    def __init__(self, message: str, written: Sequence[str]):
        super().__init__(message)
        self.written = list(written)


def inspection_path(exr_path: str) -> str:
    """Where :func:`write_checked` puts a render with bad pixels."""
    return os.path.splitext(exr_path)[0] + ".nonfinite.exr"


def pixel_problems(image, colour_channels: int = 3) -> str | None:
    """What is wrong with a render's pixels, one line, or None: NaN or
    infinite values in any channel, negative ones in the colour (the first
    ``colour_channels``; AOVs such as normals may be negative). The light of
    the course model adds: a negative pixel is a model, a texture or a light
    below 0 that no check caught."""
    pixels = np.asarray(image)
    nonfinite = ~np.all(np.isfinite(pixels), axis=-1)
    negative = np.any(pixels[..., :colour_channels] < 0, axis=-1) & ~nonfinite
    if not (nonfinite.any() or negative.any()):
        return None
    parts = [f"{int(bad.sum())} of {bad.size} pixels are {what}" for bad, what in
             ((nonfinite, "not finite (NaN or infinite)"), (negative, "negative")) if bad.any()]
    y, x = np.argwhere(nonfinite | negative)[0]
    return f"{'; '.join(parts)}, the first at x={x}, y={y}"


def write_checked(image, exr_path: str, aov_names: Sequence[str] = (), pixel_format: str = "rgb",
                  display: Display = SRGB) -> tuple[str, str]:
    """:func:`write_images`, unless a pixel is bad (:func:`pixel_problems`):
    then the pair goes to ``STEM.nonfinite.exr`` for inspection, ``exr_path``
    is left as it was, and BadPixels says what and where."""
    problem = pixel_problems(image, len(pixel_format))
    if problem is None:
        return write_images(image, exr_path, aov_names, pixel_format, display)
    inspect = inspection_path(exr_path)
    written = write_images(image, inspect, aov_names, pixel_format, display)
    raise BadPixels(f"{problem}; written to {inspect} for inspection, {exr_path} left as it was", written)


def figure_png(fig, dpi: int = 80) -> bytes:
    """A matplotlib figure as PNG bytes: rendered before anything is written,
    so that a plotting error leaves every file as it was."""
    png = io.BytesIO()
    fig.savefig(png, dpi=dpi)
    return png.getvalue()


#: Most pixels along the longer side of an image on a contact sheet (its cell
#: is 2.6 inches at 100 dpi).
SHEET_PIXELS = 256
#: Most images on one contact sheet: a sweep of more shows an evenly spaced choice.
SHEET_IMAGES = 64


def sheet_choice(count: int) -> list[int]:
    """Which of ``count`` images a contact sheet shows: all, or SHEET_IMAGES
    evenly spaced (the first and the last among them)."""
    if count <= SHEET_IMAGES:
        return list(range(count))
    return sorted({round(k * (count - 1) / (SHEET_IMAGES - 1)) for k in range(SHEET_IMAGES)})


def for_sheet(image) -> np.ndarray:
    """``image``'s colour as a contact sheet shows it: averaged down (in
    linear values) to at most SHEET_PIXELS along its longer side, so that a
    long sweep keeps little of each frame."""
    pixels = np.asarray(image, dtype=np.float32)[..., :3]
    factor = -(-max(pixels.shape[:2]) // SHEET_PIXELS)
    if factor <= 1:
        return np.array(pixels)
    height, width = (pixels.shape[0] // factor) * factor, (pixels.shape[1] // factor) * factor
    blocks = pixels[:height, :width].reshape(height // factor, factor, width // factor, factor, 3)
    return blocks.mean(axis=(1, 3))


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
