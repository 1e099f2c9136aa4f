"""The memory a render needs, checked before it starts: drjit's 32-bit array
sizes and the machine's available memory (a render that needs more fails
after eating it all, or segfaults)."""

from __future__ import annotations

import os

#: Memory a lane of the wavefront takes while a pass renders (a pass of
#: 33.5M lanes peaked at 0.33 GB of RSS: benchmarks/memory.py).
BYTES_PER_LANE = 10
#: drjit's array sizes are 32-bit: no array may hold more elements.
MAX_ELEMENTS = 2 ** 32 - 1


def available_memory() -> int:
    """Bytes of memory the machine can still give a process (MemAvailable)."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def check_memory(width: int, height: int, block_channels: int, image_channels: int, images: int,
                 lanes: int) -> None:
    """Refuse a render before it allocates anything when one of its arrays
    would overflow drjit's 32-bit sizes (a segfault or "Tensor(): invalid
    size specified" otherwise) or when it needs more memory than the machine
    has available (it would fail after eating it all): the film's image block
    (``block_channels`` floats a pixel), ``images`` developed images of
    ``image_channels`` and the largest pass's wavefront of ``lanes``."""
    pixels = width * height
    size = f"{width}×{height} film with {image_channels} channels"
    largest = pixels * max(block_channels, image_channels)
    if largest > MAX_ELEMENTS:
        raise ValueError(f"a {size} needs arrays of {largest:,} values "
                         f"({max(block_channels, image_channels)} a pixel), more than drjit's "
                         f"32-bit sizes allow ({MAX_ELEMENTS:,}); render a smaller film, a crop "
                         f"window (crop_width, crop_height) or fewer AOVs")
    # Mitsuba itself splits wavefronts above 2^32 lanes into passes
    needed = 4 * pixels * (block_channels + images * image_channels) \
        + BYTES_PER_LANE * min(lanes, MAX_ELEMENTS)
    available = available_memory()
    if needed > available:
        # a pass past 2^32 lanes: Mitsuba renders it in wavefronts of 2^32, each needing the figure
        about, waves = ("at least", ", rendered in wavefronts of 2^32") if lanes > MAX_ELEMENTS else ("about", "")
        raise ValueError(f"rendering a {size} needs {about} {needed / 2 ** 30:.1f} GiB of memory; this "
                         f"machine has {available / 2 ** 30:.1f} GiB available: render a smaller film, a "
                         f"crop window (crop_width, crop_height), fewer AOVs or fewer samples per pixel "
                         f"(its largest pass: {lanes:,} pixel samples{waves})")


def check_render(sensor, integrator, lanes: int, images: int) -> None:
    """check_memory for ``mi.render`` with this sensor and integrator, whose
    largest pass has ``lanes`` pixel samples and whose caller keeps
    ``images`` images of it alive at once."""
    film = sensor.film()
    width, height = (int(v) for v in film.crop_size())
    aovs = len(integrator.aov_names())
    # the image block holds colour (3 or more channels), alpha and the filter weight
    check_memory(width, height, block_channels=max(film.base_channels_count(), 3) + 2 + aovs,
                 image_channels=film.base_channels_count() + aovs, images=images, lanes=lanes)
