"""A lean film for box filters: a sampling integrator's render with its
samples added straight into an (H, W, 3) image inside the render kernel,
instead of Mitsuba's image block (R, G, B and a weight per sample, then a
develop kernel dividing by the weights).

Where Mitsuba's own film is reproducible bit for bit (:func:`reproducible`,
also ``mitsuba_phong.rendering.reproducible``: CPU, a box filter, a
power-of-two count up to drjit's block), the lean film applies with an ``hdrfilm``
of pixel format ``rgb`` in an RGB variant, no AOVs, no film border, a
sensor without an aperture sample or a shutter time, and a sampling
integrator: only there is its image checked to be Mitsuba's bit for bit
(with alpha or AOVs Mitsuba's block adds a packet's lanes in another
order, found by measurement: Mitsuba's film there). A pixel's
samples are then consecutive lanes of one block, added by one thread in
lane order, as Mitsuba's film adds them. :func:`render` makes the rays as
``SamplingIntegrator::render`` does (the same sample positions, the same
random numbers), adds each channel with the same ``scatter_reduce`` and
scales the sums by 1/count, which is exact for a power of two: the image is
Mitsuba's, bit for bit (tests/test_film.py, also under threads). Anywhere
else :func:`applies` is False and callers use ``mi.render``.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np

#: Lanes in each block of work drjit's CPU backend hands to a thread (drjit 1.5).
BLOCK_LANES = 1 << 14


def reproducible(scene: mi.Scene, spp: int | None = None, sensor: mi.Sensor | None = None) -> bool:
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
    with a box filter). :func:`mitsuba_phong.rendering.render` splits any count of the
    ``independent`` sampler into power-of-two passes."""
    sensor = sensor or scene.sensors()[0]
    count = spp or sensor.sampler().sample_count()
    return (mi.variant().startswith("llvm_") and sensor.film().rfilter().class_name() == "BoxFilter"
            and count & (count - 1) == 0 and count <= BLOCK_LANES)


def applies(scene: mi.Scene, sensor: mi.Sensor | None = None, integrator: mi.Integrator | None = None,
            spp: int | None = None) -> bool:
    """Whether :func:`render` gives ``mi.render``'s image, bit for bit: the
    reproducibility condition (:func:`reproducible`:
    an ``llvm_`` variant, a box filter, a power-of-two count up to drjit's
    block) and a film, sensor and integrator whose render it makes as
    Mitsuba does."""
    sensor = sensor or scene.sensors()[0]
    integrator = integrator or scene.integrator()
    film = sensor.film()
    return (reproducible(scene, spp, sensor) and mi.is_rgb and film.class_name() == "HDRFilm"
            and not film.sample_border()
            and film.base_channels_count() == 3 and not mi.has_flag(film.flags(), mi.FilmFlags.Alpha)
            and not mi.has_flag(film.flags(), mi.FilmFlags.Special) and not integrator.aov_names()
            and not sensor.needs_aperture_sample() and sensor.shutter_open_time() == 0.0
            and isinstance(integrator, mi.SamplingIntegrator)
            and type(integrator).render is mi.SamplingIntegrator.render)  # not an ADIntegrator's own


def render(scene: mi.Scene, spp: int | None = None, seed: int = 0, sensor: mi.Sensor | None = None,
           integrator: mi.Integrator | None = None) -> mi.TensorXf:
    """``mi.render(scene, sensor=sensor, integrator=integrator, spp=spp,
    seed=seed)`` through the lean film; only where :func:`applies` (else
    ValueError). The sampler keeps the count, as after ``mi.render``."""
    sensor = sensor or scene.sensors()[0]
    integrator = integrator or scene.integrator()
    if not applies(scene, sensor, integrator, spp):
        raise ValueError("film.render: the lean film applies to box filters with a power-of-two count "
                         "(see film.applies); use mi.render")
    film, sampler = sensor.film(), sensor.sampler()
    if spp:
        sampler.set_sample_count(spp)
    spp = sampler.sample_count()
    width, height = (int(v) for v in film.crop_size())
    lanes = width * height * spp
    sampler.set_samples_per_wavefront(spp)
    sampler.seed(seed, lanes)

    # the sample positions of SamplingIntegrator::render and render_sample
    idx = dr.arange(mi.UInt32, lanes) >> dr.opaque(mi.UInt32, spp.bit_length() - 1)
    y = idx // width
    x = dr.fma(mi.UInt32(-width & 0xFFFFFFFF), y, idx)  # idx − width·y, as dr::fnmadd
    offset = film.crop_offset()
    pos = mi.Vector2f(mi.Vector2u(x, y) + mi.Vector2u(offset[0], offset[1]))
    # 1/size and −offset/size in float32, as the C++ computes them
    scale = np.float32(1.0) / np.array([width, height], dtype=np.float32)
    shift = -np.array([offset[0], offset[1]], dtype=np.float32) * scale
    sample = pos + sampler.next_2d()
    adjusted = mi.Vector2f(dr.fma(sample.x, float(scale[0]), float(shift[0])),
                           dr.fma(sample.y, float(scale[1]), float(shift[1])))
    ray, weight = sensor.sample_ray_differential(mi.Float(sensor.shutter_open()), mi.Float(0.0), adjusted,
                                                 mi.Point2f(0.5))
    colour, _, _ = integrator.sample(scene, sampler, ray, None)
    rgb = mi.Color3f(weight * colour)

    # each sample into its pixel (box filter: the pixel's integer position)
    # by atomic adds in lane order, which is how Mitsuba's block of R, G, B
    # and weight adds them (measured: drjit's pre-reducing modes, Local
    # and Expand, add a packet's lanes in another order, ~1 ulp apart)
    index = (y * width + x) * 3
    sums = dr.zeros(mi.Float, width * height * 3)
    for k, value in enumerate((rgb.x, rgb.y, rgb.z)):
        dr.scatter_reduce(dr.ReduceOp.Add, sums, value, index + k, mode=dr.ReduceMode.Direct)
    # the sums scaled by 1/count: exact, a power of two
    image = mi.TensorXf(sums * (1.0 / spp), shape=(height, width, 3))
    dr.eval(image)
    return image
