"""Renders recorded once by ``dr.freeze`` and replayed afterwards with new
parameter values (sweeps, the viewer), keyed on what the shading-model BSDFs
decide in Python."""

from __future__ import annotations

import drjit as dr
import mitsuba as mi


def shading_bsdfs(scene: mi.Scene) -> list:
    """The scene's shading-model BSDFs, also those inside another BSDF
    (``twosided``, ``blendbsdf``), each once: the plugins that decide in
    Python which components their kernel code has."""
    from .plugins.protocol import LabBSDF, provides

    return [node for node in mi.traverse(scene).hierarchy if provides(node, LabBSDF)]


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
