"""Render many variations of one loaded scene without re-tracing: the render
is a ``dr.freeze`` function of the scene, recorded on its first call and
replayed afterwards with new parameter values (they enter as kernel inputs,
so the compiled kernels are reused as well)."""

from __future__ import annotations

from collections.abc import Generator, Iterable, Sequence

import drjit as dr
import mitsuba as mi
from tqdm import tqdm

from . import interrupts, validate
from .frozen import FrozenRenderer, shading_bsdfs, structure
from .memory import check_render
from .rendering import sample_count


def parameter_keys(scene: mi.Scene, name: str) -> list[str]:
    """The traverse keys a sweep parameter means: the key itself, or every key
    ending in ``.name`` or ``.name.value`` (``shininess`` → all
    ``*.bsdf.shininess``, ``tint`` → ``*.bsdf.tint.value``)."""
    params = mi.traverse(scene)
    if name in params.keys():
        return [name]
    # a colour or texture parameter's value is traversed as NAME.value
    keys = [k for k in params.keys() if k.endswith("." + name) or k.endswith(f".{name}.value")]
    if not keys:
        raise ValueError(f"sweep: the scene has no parameter '{name}'; its parameters: "
                         f"{', '.join(params.keys())}")
    return keys


def sweep(scene: mi.Scene, name: str, values: Iterable[float | Sequence[float]],
          spp: int | None = None, seed: int = 0,
          progress: bool = False) -> Generator[tuple[float | Sequence[float], mi.TensorXf], None, None]:
    """(value, image) for each of ``values`` given to the scene
    parameter(s) ``name`` (see :func:`parameter_keys`): numbers, or anything
    the parameter's type takes (a colour, a point, a transform); a number goes
    to every channel of a colour or vector. ``spp`` defaults to the scene's
    sampler's count (a count is rounded up as its sampler rounds it). The
    scene is left with its original values. ``progress`` shows a progress
    bar. Every kind of parameter is frozen: the update runs before
    the frozen render (:class:`mitsuba_phong.frozen.FrozenRenderer`:
    Mitsuba's point light and perspective sensor read their position and
    transform back while updating, which a recording cannot), and the render
    is keyed on which BSDFs have a highlight. A specular colour that
    passes through black keeps its highlight in the kernel for the whole
    sweep (``keep_highlight``): one recording, and the black frames' pixels
    are those of a plain render, whose kernel has no highlight. Every value
    is checked here, before this returns the frames (a generator: close it
    to end the sweep early, the scene's values back)."""
    params = mi.traverse(scene)
    keys = parameter_keys(scene, name)
    values = list(values)
    originals = {k: type(params[k])(params[k]) for k in keys}
    kind = type(params[keys[0]])
    bsdfs = shading_bsdfs(scene)
    structures = set()
    try:  # every value through the validation gate before the first frame
        checks = validate.KeyChecks(scene, keys)  # refuses a key nothing checks
        validate.check_scene(scene)  # all of it once (sample counts, film), then what changes
        for value in values:
            for k in keys:
                params[k] = kind(value)
            params.update()
            checks.check()
            structures.add(structure(bsdfs))
    except ValueError as error:
        raise ValueError(f"sweep: {error}") from None
    except TypeError as error:  # a vector of another length than the parameter's
        raise ValueError(f"sweep: a value for '{name}' does not fit its type {kind.__name__}: "
                         f"{str(error).splitlines()[0]}") from None
    finally:
        for k, v in originals.items():
            params[k] = v
        params.update()
    sensor = scene.sensors()[0]
    spp = sample_count(sensor, spp)  # the scene's count and film passed check_scene above
    # one pass of all samples; the caller may keep each frame
    pixels = int(dr.prod(sensor.film().crop_size()))
    check_render(sensor, scene.integrator(), pixels * spp, images=1)

    return _frames(scene, name, params, keys, values, originals, kind, bsdfs, structures, spp, seed, progress)


def _frames(scene, name, params, keys, values, originals, kind, bsdfs, structures, spp, seed, progress):
    """The frames of a sweep whose values have passed the gate."""
    sampler = scene.sensors()[0].sampler()
    scene_spp = sampler.sample_count()

    def update(value):
        for k in keys:
            params[k] = value
        with validate.prevalidated():  # every value passed the gate above
            params.update()
        # a literal value would be baked into the first recording and force a
        # second one at the next value
        dr.make_opaque(*(params[k] for k in keys))

    # A highlight that leaves and returns (a specular colour through black)
    # stays in the kernel for the whole sweep: one recording, not two, and
    # its black frames add exactly 0 to the pixels
    kept = [bsdf for bsdf, *states in zip(bsdfs, *structures) if len(set(states)) > 1]
    for bsdf in kept:
        bsdf.keep_highlight(True)
    render = FrozenRenderer()
    bar = tqdm(values, desc=f"sweep {name}", disable=not progress, unit="frame")
    try:
        for value in bar:
            interrupts.check()  # a safe point: between frames
            update(kind(value))
            image = render(scene, spp, seed)
            yield value, image
    finally:
        bar.close()  # now: an error or a signal ends the bar's line before the message
        for bsdf in kept:
            bsdf.keep_highlight(False)
        for k, v in originals.items():
            params[k] = v
        params.update()
        sampler.set_sample_count(scene_spp)
