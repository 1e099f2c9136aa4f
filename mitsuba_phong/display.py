"""Display transforms: how the 8-bit values of a preview (the PNG beside an
EXR, contact sheets, the gallery, the viewer) are formed from a render's
linear values. EXRs stay linear whatever the display.

- ``SRGB`` (``srgb``, the default): the sRGB OETF — 12.92·x up to 0.0031308,
  1.055·x^(1/2.4) − 0.055 above, of x clamped to [0, 1] — which is what a
  colour-managed viewer expects: the correct encoding. Quantized by Mitsuba's
  ``Bitmap.convert``, which dithers: 255·OETF(x) is rounded down or up, up
  with a probability equal to its fraction (a fixed pattern), so that a flat
  area averages to 255·OETF(x) and gradients do not band.
- ``SHADER`` (``shader``, the lecture's look): the value itself, with no
  encoding, round(255·clamp(x, 0, 1)) to the nearest integer (NaN as 0) —
  what a GL fragment shader's ``gl_FragColor`` becomes in an RGBA8
  framebuffer without ``GL_FRAMEBUFFER_SRGB``. Mid-tones come out darker and
  more saturated: the gold (1, 0.71, 0.29) of the metal-vs-plastic figure is
  (255, 181, 74) here and about (255, 219, 147), a pale cream, in sRGB.

Both PNGs are tagged sRGB: a viewer shows their values as a monitor shows a
framebuffer's.

This module imports neither mitsuba nor numpy until a transform runs: the
command line reads its names while it parses its arguments."""

from __future__ import annotations


class Display:
    """A display transform, named ``name``: :meth:`encode` turns a linear
    bitmap into the 8-bit one a preview shows."""

    def __init__(self, name: str, encode):
        self.name, self._encode = name, encode

    def encode(self, bitmap):
        """``bitmap`` (a ``mi.Bitmap`` of any pixel format Mitsuba converts to
        RGB: RGB, RGBA, Y, XYZ, …) as an 8-bit RGB ``mi.Bitmap`` tagged sRGB."""
        return self._encode(bitmap)

    def __repr__(self) -> str:
        return f"Display({self.name!r})"


def _srgb(bitmap):
    import mitsuba as mi

    return bitmap.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, srgb_gamma=True)


def _shader(bitmap):
    import mitsuba as mi
    import numpy as np

    linear = np.array(bitmap.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32,
                                     srgb_gamma=False), dtype=np.float64)
    # 255·x is exact in float64 for a float32 x; its only tie in [0, 1] is
    # x = 0.5, which rint takes to 128 as rounding half up would
    values = np.rint(255.0 * np.clip(np.nan_to_num(linear, nan=0.0), 0.0, 1.0))
    return mi.Bitmap(values.astype(np.uint8))  # a uint8 Bitmap is tagged sRGB


SRGB = Display("srgb", _srgb)
SHADER = Display("shader", _shader)
#: The display transforms by name, the default first.
DISPLAYS = {d.name: d for d in (SRGB, SHADER)}


def named(name: str) -> Display:
    """The display transform called ``name``; a ValueError names the choices."""
    try:
        return DISPLAYS[name]
    except KeyError:
        raise ValueError(f"unknown display '{name}'; choose from {', '.join(DISPLAYS)}") from None
