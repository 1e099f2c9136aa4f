"""Rendering helpers shared by the command line and by users' scripts:
reproducible renders in passes, pixel-centre renders for rasterizer parity,
the memory a render needs checked before it starts. Writing the results:
:mod:`mitsuba_phong.io`."""

from __future__ import annotations

import hashlib
import os
import threading
import time

import drjit as dr
import mitsuba as mi
from tqdm import tqdm

from . import interrupts, validate


def render_pixel_centers(scene: mi.Scene, seed: int = 0, integrator: mi.Integrator | None = None):
    """The scene's image with exactly one sample at each pixel centre, as an
    OpenGL rasterizer shades one fragment per pixel centre: camera rays
    through the centres, radiance from the scene's integrator (its own random
    numbers, e.g. ambient-occlusion rays, from an independent sampler), no
    reconstruction filter. Returns an RGB tensor (height, width, 3) of the
    film's crop window (no alpha channel, no AOVs)."""
    sensor = scene.sensors()[0]
    width, height = (int(v) for v in sensor.film().crop_size())
    check_memory(width, height, block_channels=0, image_channels=3, images=1, lanes=width * height)
    index = dr.arange(mi.UInt32, width * height)
    pixel = mi.Point2f(mi.Float(index % width), mi.Float(index // width)) + 0.5
    # the sensor maps [0, 1]² onto the crop window, as in Mitsuba's own render loop
    position = pixel / mi.Point2f(width, height)
    ray, weight = sensor.sample_ray(0.0, 0.5, position, mi.Point2f(0.5))
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, width * height)
    radiance, _, _ = (integrator or scene.integrator()).sample(scene, sampler, ray)
    rgb = mi.Color3f(radiance * weight)
    image = mi.TensorXf(dr.ravel(rgb), shape=(height, width, 3))
    dr.eval(image)  # now, while the scene it was traced from is alive
    return image


#: Renders of one scene take turns (mi.render(spp=n) sets its sampler to n).
#: Keyed by id(): Mitsuba scenes take no weak references; a reused id only
#: means an unneeded wait.
_SCENE_LOCKS: dict[int, threading.Lock] = {}
_LOCKS_LOCK = threading.Lock()


def _scene_lock(scene) -> threading.Lock:
    with _LOCKS_LOCK:
        return _SCENE_LOCKS.setdefault(id(scene), threading.Lock())


def power_of_two_parts(n: int) -> list[int]:
    """``n`` as a sum of distinct powers of two, largest first (10 -> [8, 2])."""
    return [1 << bit for bit in reversed(range(n.bit_length())) if n >> bit & 1]


def pass_seed(seed: int, k: int) -> int:
    """Seed of pass k: the caller's for the first pass, then a hash of (seed,
    k), so that passes of different seeds do not share random numbers."""
    if k == 0:
        return seed
    digest = hashlib.blake2b(f"{seed}/{k}".encode(), digest_size=4).digest()
    return int.from_bytes(digest, "little")


#: Largest wavefront (pixels × samples) one pass renders. A single pass of
#: 33.5M lanes peaked at 0.33 GB of RSS (about 10 bytes a lane,
#: benchmarks/memory.py), so 2^23 lanes leave room for the film and the
#: image being summed.
MAX_LANES = 1 << 23
#: Longest a pass should take, in seconds: Python (and so Ctrl-C) gets
#: control back only between passes.
PASS_SECONDS = 0.5
#: Largest first pass of a render split by time: it measures the speed
#: (2^20 lanes: ~0.1 s of path tracing on 2 cores).
FIRST_PASS_LANES = 1 << 20
#: Memory a lane of the wavefront takes while a pass renders (same measurement).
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
        raise ValueError(f"rendering a {size} needs about {needed / 2 ** 30:.1f} GiB of memory; "
                         f"this machine has {available / 2 ** 30:.1f} GiB available: render a "
                         f"smaller film, a crop window (crop_width, crop_height), fewer AOVs "
                         f"or fewer samples per pixel")


def check_render(sensor: mi.Sensor, integrator: mi.Integrator, lanes: int, images: int) -> None:
    """check_memory for mi.render with this sensor and integrator, whose
    largest pass has ``lanes`` pixel samples and whose caller keeps
    ``images`` images of it alive at once."""
    film = sensor.film()
    width, height = (int(v) for v in film.crop_size())
    aovs = len(integrator.aov_names())
    # the image block holds colour (3 or more channels), alpha and the filter weight
    check_memory(width, height, block_channels=max(film.base_channels_count(), 3) + 2 + aovs,
                 image_channels=film.base_channels_count() + aovs, images=images, lanes=lanes)


#: Lanes in each block of work drjit's CPU backend hands to a thread (drjit 1.5).
BLOCK_LANES = 1 << 14


def reproducible(scene: mi.Scene, spp: int | None = None) -> bool:
    """Whether ``mi.render(scene, spp=spp)`` gives the same bits on every run
    and under any thread scheduling. It does on the CPU (an ``llvm_``
    variant) where the film has a box filter (each sample lands in one
    pixel) and the count (default: the sampler's) is a power of two up to
    BLOCK_LANES: drjit hands blocks of BLOCK_LANES lanes to its threads as
    they come free, and a pixel's samples are consecutive lanes, so they then
    lie in one block and one thread adds them in lane order. A wider filter
    adds samples of neighbouring pixels, which other threads may hold, in an
    order that varies between runs (about 1 ulp: 200 of 200 renders at 256²
    with a Gaussian filter differed from the first on 2 busy cores, 0 of 200
    with a box filter). :func:`render` splits any count of the
    ``independent`` sampler into power-of-two passes."""
    sensor = scene.sensors()[0]
    count = spp or sensor.sampler().sample_count()
    return (mi.variant().startswith("llvm_") and sensor.film().rfilter().class_name() == "BoxFilter"
            and count & (count - 1) == 0 and count <= BLOCK_LANES)


def render(scene: mi.Scene, spp: int | None = None, pixel_centers: bool = False, seed: int = 0,
           progress: bool = False, max_lanes: int = MAX_LANES,
           integrator: mi.Integrator | None = None,
           pass_seconds: float | None = PASS_SECONDS) -> mi.TensorXf:
    """Render the scene's first sensor (``spp`` overrides its sampler's count;
    ``pixel_centers`` takes one sample at each pixel centre instead).

    Reproducible: with a box filter and the ``independent`` sampler the result
    is bitwise the same on every run and from any thread (on the CPU): each
    pass is a power-of-two count of at most BLOCK_LANES, which
    :func:`reproducible` explains (10 = 8 + 2), and the passes are combined in
    a fixed order. Samplers that round the count (stratified, orthogonal,
    ldsampler) render in one pass: reproducible when that count is a power of
    two. Wider filters spread samples over neighbouring pixels and stay ~1
    ulp apart between runs.

    Large renders are split into passes of at most ``max_lanes`` pixel
    samples (down to one sample per pixel), so memory stays bounded.

    Long renders are also split by time, so that Ctrl-C is honoured within
    about ``pass_seconds``: when a power-of-two part exceeds
    ``FIRST_PASS_LANES`` pixel samples, the first pass is cut down to that
    size to measure the speed, and every later pass that would take longer
    than ``pass_seconds`` at the speed of the pass before it is halved (its
    other half follows it: passes stay powers of two, combined in a fixed
    order). Such a split depends on the machine's speed, so the bitwise
    guarantee above then holds between runs that split alike (same sizes in
    the same order); runs split differently give two samples of the same
    image, equal up to noise. Renders whose parts are at most
    ``FIRST_PASS_LANES`` pixel samples and take under ``pass_seconds`` each
    are split by size only, as are all renders with ``pass_seconds=None``
    (bitwise reproducible at any size; Ctrl-C then waits for the pass).

    ``progress`` shows a progress bar over the samples. ``integrator``
    replaces the scene's."""
    if not scene.sensors():
        raise ValueError("the scene has no sensor; add a <sensor> (e.g. type=\"perspective\")")
    sensor = scene.sensors()[0]
    validate.check_film(sensor.film())
    if spp is None:
        validate.check_sample_count(sensor.sampler().sample_count(), "the sampler's sample_count")
    else:
        validate.check_sample_count(spp)
    if pixel_centers:
        return render_pixel_centers(scene, seed, integrator)
    with _scene_lock(scene):
        sampler = sensor.sampler()
        scene_spp = sampler.sample_count()
        total = spp or scene_spp
        splits = sampler.class_name() == "IndependentSampler"
        parts = power_of_two_parts(total) if splits else [total]
        pixels = max(int(dr.prod(sensor.film().crop_size())), 1)
        if splits:
            cap = min(1 << max(0, (max_lanes // pixels).bit_length() - 1), BLOCK_LANES)
            parts = [min(part, cap) for part in parts for _ in range(max(1, part // cap))]
        # several passes: the sum so far, the pass's image and the new sum
        check_render(sensor, integrator or scene.integrator(), pixels * max(parts),
                     images=3 if len(parts) > 1 else 1)
        pending = parts[::-1]  # the next pass last
        seconds_per_lane = None  # of the pass before, once one ran
        image = None
        bar = tqdm(total=total, desc="render", unit="spp", disable=not progress or len(parts) == 1)
        try:
            k = 0
            while pending:
                interrupts.check()  # a safe point: between passes
                part = pending.pop()
                if splits and pass_seconds is not None:
                    lanes = (FIRST_PASS_LANES if seconds_per_lane is None
                             else pass_seconds / max(seconds_per_lane, 1e-12))
                    while part > 1 and part * pixels > lanes:
                        part //= 2
                        pending.append(part)  # the other half, right after
                start = time.perf_counter()
                pass_image = mi.render(scene, sensor=sensor, integrator=integrator, spp=part,
                                       seed=pass_seed(seed, k))
                weighted = pass_image * (part / total) if part != total else pass_image
                image = weighted if image is None else image + weighted
                # evaluate now: a lazy sum would keep every pass's image alive
                # (3840×2160 in 32 passes: 6.5 GB peak instead of ~2)
                dr.eval(image)
                seconds_per_lane = (time.perf_counter() - start) / (part * pixels)
                bar.update(part)
                k += 1
        finally:
            bar.close()
            sampler.set_sample_count(scene_spp)
    return image


# ---------------------------------------------------------------- frozen renders

def shading_bsdfs(scene: mi.Scene) -> list:
    """The scene's shading-model BSDFs, also those inside another BSDF
    (``twosided``, ``blendbsdf``), each once: the plugins that decide in
    Python which components their kernel code has."""
    return [node for node in mi.traverse(scene).hierarchy
            if callable(getattr(node, "has_highlight", None))]


def structure(bsdfs: list) -> tuple:
    """What these shading-model BSDFs decide in Python from parameter values,
    which a frozen render cannot see: which have a highlight (a constant
    black specular colour leaves it out of the kernel)."""
    return tuple(bsdf.has_highlight() for bsdf in bsdfs)


class FrozenRenderer:
    """``mi.render`` frozen by ``dr.freeze``: ``renderer(scene, spp, seed=0,
    integrator=None)`` is recorded on its first calls and replayed afterwards.
    The scene (its parameters opaque: update them before the call, outside
    the recording, as Mitsuba's point light and perspective sensor read
    theirs back while updating), the seed and the integrator are inputs;
    ``spp`` and :func:`structure` key the recordings, so a new sample count
    or a black specular colour records once and then replays. A scene that
    cannot be recorded renders plainly from then on (:attr:`recordable`).
    The sampler keeps its sample count."""

    def __init__(self):
        self._frozen = dr.freeze(lambda scene, key, spp, seed, integrator: mi.render(
            scene, integrator=integrator, spp=spp, seed=seed))
        self._last = (None, [])  # the last scene and its shading_bsdfs (a loaded scene graph is fixed)
        self.recordable = True

    def __call__(self, scene: mi.Scene, spp: int, seed: int = 0,
                 integrator: mi.Integrator | None = None) -> mi.TensorXf:
        sampler = scene.sensors()[0].sampler()
        count = sampler.sample_count()
        try:
            if self.recordable:
                if self._last[0] is not scene:
                    self._last = (scene, shading_bsdfs(scene))
                try:
                    return self._frozen(scene, structure(self._last[1]), spp, mi.UInt32(seed), integrator)
                except RuntimeError:  # drjit cannot record this scene's render
                    self.recordable = False
            return mi.render(scene, integrator=integrator, spp=spp, seed=seed)
        finally:
            sampler.set_sample_count(count)
