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
from typing import TYPE_CHECKING

import numpy as np

from . import atomic
from .display import SRGB, Display

if TYPE_CHECKING:  # mitsuba loads where a file is written, not where a name is checked
    import mitsuba as mi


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
    (``ambient.R`` and so on: layers that standard tools read), via OpenEXR.
    The names must be distinct (a repeated one would overwrite a channel)."""
    channel_names = list(channel_names)
    if len(set(channel_names)) != len(channel_names):
        raise ValueError(f"EXR channel names must be distinct, got {list(channel_names)}")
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


def check_aov_names(aov_names: Sequence[str], pixel_format: str = "rgb") -> list[str]:
    """``aov_names`` as a list, each a non-empty string, none twice and none
    a colour channel of ``pixel_format`` (R, G, B; Y, A; …): a name taken
    twice would write one EXR channel over another. ValueError names it."""
    if isinstance(aov_names, (str, bytes)):
        raise ValueError(f"aov_names must be a list of channel names, got the string {aov_names!r}")
    names, colour = list(aov_names), list(pixel_format.upper())
    for name in names:
        if not (isinstance(name, str) and name.strip()):
            raise ValueError(f"every AOV name must be a non-empty string, got {name!r} in {names!r}")
        if name in colour:
            raise ValueError(f"the AOV name '{name}' is a colour channel of the pixel format "
                             f"{pixel_format} ({', '.join(colour)}); give the AOV another name")
        if names.count(name) > 1:
            raise ValueError(f"the AOV name '{name}' is given {names.count(name)} times; "
                             f"each channel needs its own name")
    return names


def _nested(aov_names: list[str]) -> list[str]:
    """The names of the integrators nested in Mitsuba's ``aov`` integrator,
    read from its aov_names(), which begin with NAME.R, NAME.G, NAME.B,
    NAME.A for each of them."""
    nested = []
    for k in range(0, len(aov_names) - 3, 4):
        prefix = aov_names[k][:-2]
        if not (aov_names[k].endswith(".R") and prefix) or \
                aov_names[k:k + 4] != [f"{prefix}.{c}" for c in "RGBA"]:
            break
        nested.append(prefix)
    return nested


def _unique(names: list[str]) -> list[str]:
    """``names`` with each repeat of a name suffixed .2, .3, …"""
    seen: dict[str, int] = {}
    out = []
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        out.append(name if seen[name] == 1 else f"{name}.{seen[name]}")
    return out


def _aov_layout(channels: int, names: list[str], letters: list[str]) -> tuple[list[str], int] | None:
    """:func:`layout` of Mitsuba's ``aov`` integrator, or None where
    ``names`` and ``channels`` are not its."""
    nested = _nested(names)
    rest = names[4 * len(nested):]
    budget = channels - len(nested) * len(letters) - len(rest)  # the nested integrators' AOVs
    if not (nested and budget >= 0 or not nested and budget == 0 and rest):
        return None
    out, start = [], 0
    for k, prefix in enumerate(nested):
        count = 0
        while count < budget and start + count < len(rest) and rest[start + count].startswith(prefix + "."):
            count += 1
        budget -= count
        out += letters if k == 0 else [f"{prefix}.{c}" for c in letters]
        out += [name[len(prefix) + 1:] if k == 0 else name for name in rest[start:start + count]]
        start += count
    return (_unique(out + rest), len(letters) if nested else 0) if budget == 0 else None


def layout(channels: int, aov_names: Sequence[str] = (), pixel_format: str = "rgb") -> tuple[list[str], int]:
    """(the names of a render's channels, how many of the first are its
    colour) for an image of ``channels`` channels rendered by an integrator
    whose aov_names() are ``aov_names``, on a film of ``pixel_format``.

    Most integrators (Mitsuba's, this lab's) render the pixel format's
    channels (R, G, B; Y, A; …) and then their AOVs; of an image with more
    channels than that, the first are named. Mitsuba's ``aov`` integrator
    lists NAME.R, NAME.G, NAME.B, NAME.A for each integrator NAME nested in
    it, then their AOVs (NAME.x), then its own, but renders each nested
    integrator's image (the pixel format's channels and that integrator's
    AOVs) followed by its aov_names() without the RGBA groups: that layout
    is taken where the names begin so and the channel count is its count.
    There the first nested integrator's colour is the image's colour (named
    R, G, B, …) and its AOVs keep their own names, the others' are NAME.R, …,
    NAME.x; with none nested the image has no colour (0). A name that comes
    twice gets .2. ValueError when neither layout fits the image."""
    letters, names = list(pixel_format.upper()), list(aov_names)
    standard = len(letters) + len(names)
    found = None if channels == standard else _aov_layout(channels, names, letters)
    if found:
        return found
    if channels >= standard:
        return letters + names, len(letters)
    raise ValueError(f"the image must be (height, width, channels) with at least {standard} "
                     f"channels ({', '.join(letters + names)}), got {channels} channels")


def _preview(pixels: np.ndarray, colour: int, pixel_format: str) -> mi.Bitmap:
    """The bitmap a PNG preview shows: the colour, or for an image without
    one (AOVs only) its first channel as a grey from its least to its
    greatest finite value."""
    import mitsuba as mi

    if colour:
        return mi.Bitmap(np.ascontiguousarray(pixels[..., :colour]),
                         getattr(mi.Bitmap.PixelFormat, pixel_format.upper()))
    first = pixels[..., :1]
    finite = first[np.isfinite(first)]
    low, high = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
    grey = np.nan_to_num((first - low) / (high - low if high > low else 1.0), nan=0.0, posinf=1.0, neginf=0.0)
    return mi.Bitmap(np.ascontiguousarray(grey, dtype=np.float32), mi.Bitmap.PixelFormat.Y)


def exr_name(exr_path) -> str:
    """``exr_path`` (a str, bytes or os.PathLike) as a str, refused unless it
    names a file ending in .exr that is not a folder."""
    path = os.fsdecode(exr_path)
    if not path.endswith(".exr"):  # the command line's refusals, for every caller
        raise ValueError(f"output '{path}' must end in .exr (a PNG preview is written beside it)")
    if os.path.isdir(path):
        raise ValueError(f"output '{path}' is a folder; give a file name ending in .exr")
    return path


def write_images(image: mi.TensorXf | np.ndarray, exr_path: str, aov_names: Sequence[str] = (),
                 pixel_format: str = "rgb", display: Display = SRGB) -> tuple[str, str]:
    """Write a rendered tensor as a float EXR — the channels :func:`layout`
    names: the ``pixel_format``'s (R, G, B; Y, A; …, see PIXEL_FORMATS) and,
    after them, the integrator's AOV channels named ``aov_names`` (its
    aov_names(); Mitsuba's ``aov`` integrator's own layout too) as layers,
    linear whatever the ``display`` — and an 8-bit PNG preview of the colour
    by ``display`` beside it (same name, .png), atomically and
    as a pair (:func:`mitsuba_phong.atomic.replacing`): an error, a signal,
    a kill or a second writer leaves the earlier pair (or no file) or one
    writer's new pair. ``exr_path`` may be a str, bytes or os.PathLike; the
    paths returned are str. AOV names that are empty, repeated or a colour
    channel's, and an image without pixels, are refused (ValueError).
    OSErrors (a full disk, a folder in the way) name the file they concern."""
    import mitsuba as mi

    exr_path = exr_name(exr_path)
    if pixel_format not in PIXEL_FORMATS:
        raise ValueError(f"pixel_format must be one of {', '.join(PIXEL_FORMATS)}, got {pixel_format!r}")
    aov_names = check_aov_names(aov_names, pixel_format)
    pixels = np.array(image, dtype=np.float32)
    if pixels.ndim != 3:
        raise ValueError(f"the image must be (height, width, channels), got the shape {pixels.shape}")
    if pixels.size == 0:
        raise ValueError(f"the image has no pixels (the shape {pixels.shape}); a render has at least "
                         f"1x1 pixels and one channel")
    names, colour = layout(pixels.shape[-1], aov_names, pixel_format)
    png_path = preview_path(exr_path)
    preview = mi.MemoryStream()  # encoded here, written by Python: see write_exr
    display.encode(_preview(pixels, colour, pixel_format)).write(preview, mi.Bitmap.FileFormat.PNG)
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
    is left as it was, and BadPixels says what and where (the colour: the
    channels :func:`layout` says are colour)."""
    exr_path, pixels = exr_name(exr_path), np.asarray(image, dtype=np.float32)
    try:
        colour = layout(pixels.shape[-1], aov_names, pixel_format)[1]
    except (IndexError, TypeError, ValueError):  # write_images says what is wrong
        colour = len(pixel_format)
    problem = pixel_problems(pixels, colour)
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
    import mitsuba as mi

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
