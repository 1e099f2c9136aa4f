"""The error of a render, estimated from its own samples, and renders to a
target error.

The error of an image is its **RMS error**: the root mean square, over
every pixel and colour channel (not alpha, not AOVs), of the difference
between the image and its expected value (the image with infinitely many
samples), in the image's linear units. For the bundled scenes, whose colours
lie in [0, 1], 1e-2 is about 2.5 steps of an 8-bit preview.

A render's error is estimated from two independent half images A and B (each
with half the samples, other seeds): the image is (A + B)/2 and, as A and B
are independent with equal variance, ((A − B)/2)² has the expectation of the
squared error of (A + B)/2 at every pixel; its mean over the pixels
estimates the MSE without bias (:func:`estimated_error`). Renders to a
target error: :func:`mitsuba_phong.rendering.render_to_error`."""

from __future__ import annotations

import numpy as np

__all__ = ["MIN_TARGET", "check_target", "colour_channels", "estimated_error", "rms_error"]

#: Smallest target RMS error: a float32 image of values about 1 resolves
#: nothing below ~6e-8, and MAX_SPP samples stop a render long before; a
#: target below this (1e-156 overflowed the predicted counts) is refused.
MIN_TARGET = 1e-12


def colour_channels(image, film) -> np.ndarray:
    """The colour channels of an image of ``film`` (RGB, or Y of a
    luminance film) as a float64 array: what the error is taken over."""
    colours = 3 if film.base_channels_count() >= 3 else 1
    return np.asarray(image, dtype=np.float64)[..., :colours]


def rms_error(image, reference) -> float:
    """The RMS difference of two colour arrays."""
    return float(np.sqrt(np.mean((np.asarray(image, np.float64) - np.asarray(reference, np.float64)) ** 2)))


def estimated_error(a, b) -> float:
    """The RMS error of (a + b)/2 estimated from two independent renders a
    and b of the same scene and count: RMS((a − b)/2)."""
    return rms_error(np.asarray(a, np.float64) / 2, np.asarray(b, np.float64) / 2)


def check_target(target_error, what: str = "target_error") -> float:
    """A target RMS error: a finite number (Python's or numpy's, not a bool)
    of at least MIN_TARGET; a ValueError naming it ``what`` otherwise."""
    from .arguments import real

    return real(target_error, what, f"a positive finite number (an RMS error in the image's units, "
                f"e.g. 0.01) of at least {MIN_TARGET:g}", MIN_TARGET)
