"""mitsuba_phong: the classic course lighting model as Mitsuba 3 plugins.

    import mitsuba_phong
    mi = mitsuba_phong.init()                      # variant llvm_ad_rgb, plugins registered
    scene = mitsuba_phong.load("sphere", spp=4)    # a bundled scene (or a path), as the lab loads it

Plugins (``mitsuba_phong.plugins``): BSDFs ``shading_model`` (any registered
shading model, see ``mitsuba_phong.models``) and ``course_phong`` (its short
name for the lecture's model), emitter ``hemisphere``, integrator ``course``.
"""

from __future__ import annotations

import importlib
import os
import types

from . import llvm
from .bundled import scene_path

__all__ = ["DEFAULT_VARIANT", "PLUGINS", "init", "load", "register", "scene_path"]
__version__ = "0.1.0"

DEFAULT_VARIANT = "llvm_ad_rgb"

#: The plugin modules (``mitsuba_phong.plugins``), each registering its plugin
#: next to its class; shading_model before course_phong, whose class derives
#: from it.
PLUGINS = ("shading_model", "course_phong", "hemisphere", "course")

_registered_variants: set[str] = set()

# drjit loads libLLVM when an llvm variant is first set, possibly by the user
# right after this import: choose the library now. Errors wait for init().
try:
    llvm.configure()
except llvm.LLVMError:
    pass


def init(variant: str | None = None) -> types.ModuleType:
    """Select a variant and register the plugins for it; returns the ``mitsuba``
    module. ``variant`` defaults to $MITSUBA_PHONG_VARIANT, then llvm_ad_rgb."""
    variant = variant or os.environ.get("MITSUBA_PHONG_VARIANT") or DEFAULT_VARIANT
    # $MITSUBA_PHONG_LLVM_TARGET=avx2 makes drjit generate AVX2 code on an
    # AVX-512 machine (see llvm.TARGETS): how the tests cover both.
    if variant.startswith("llvm_"):
        llvm.configure()  # raises LLVMError for a DRJIT_LIBLLVM_PATH known to fail
    import mitsuba as mi

    if variant not in mi.variants():
        raise ValueError(f"mitsuba_phong: unknown variant '{variant}'; available: "
                         f"{', '.join(mi.variants())}")
    _check_supported(variant)  # before switching: a refusal leaves the variant as it was
    previous = mi.variant()
    try:
        mi.set_variant(variant)
    except ImportError as error:  # e.g. a CUDA variant on a machine without a GPU
        if variant.startswith("llvm_"):  # drjit found no libLLVM it could load
            path = os.environ.get("DRJIT_LIBLLVM_PATH")
            where = f"DRJIT_LIBLLVM_PATH={path}" if path else "none found by its own search"
            raise llvm.LLVMError(f"mitsuba_phong: variant '{variant}' needs a libLLVM, and drjit "
                                 f"could not use one ({where}); {llvm.install_hint()}") from None
        raise RuntimeError(f"mitsuba_phong: cannot use variant '{variant}': {error}") from None
    try:
        if variant.startswith("llvm_") and os.environ.get("MITSUBA_PHONG_LLVM_TARGET"):
            llvm.set_target(os.environ["MITSUBA_PHONG_LLVM_TARGET"])
        register()
        from . import models

        models.load_entry_points()  # third-party models, installed with pip
    except BaseException:
        if previous is not None and previous != variant:  # the process as it was found
            mi.set_variant(previous)
        raise
    return mi


def _check_supported(variant: str) -> None:
    if variant.startswith("scalar_") or not variant.endswith("_rgb"):
        raise ValueError(f"mitsuba_phong: variant '{variant}' is not supported; use a "
                         f"JIT RGB variant (llvm_ad_rgb, cuda_ad_rgb)")


def load(source: str, model: str | None = None, sampler: str | None = None, **defines):
    """The Mitsuba scene of ``source`` (a path, or a bundled scene's name) as
    the lab loads it (:class:`mitsuba_phong.scene.SceneFile`: parsed once,
    checked, repaired): ``defines`` substitute each ``$name`` of the
    file (``spp=4, res=256``), ``model`` puts a shading model on every BSDF,
    ``sampler`` a sampler (``"multijitter"``) in every sensor. Sets
    the default variant and registers the plugins where no variant is set yet."""
    import mitsuba as mi

    from .scene import SceneFile

    if mi.variant() is None:
        init()
    else:
        register()
    return SceneFile(source, defines, model, sampler).load()


def register() -> None:
    """Register the plugins for the variant already set (again: harmless)."""
    import mitsuba as mi

    variant = mi.variant()
    if variant is None:
        raise RuntimeError("mitsuba_phong.register(): no Mitsuba variant is set; call "
                           "mitsuba_phong.init() or mi.set_variant(...) first")
    _check_supported(variant)
    if variant.startswith("llvm_"):
        llvm.check_loaded()
    if variant in _registered_variants:
        return
    for name in PLUGINS:
        # The classes derive from variant types: build them anew for each variant
        module = importlib.import_module(f".plugins.{name}", __name__)
        if getattr(module, "VARIANT", variant) != variant:
            module = importlib.reload(module)
        module.VARIANT = variant
        module.register()
    _registered_variants.add(variant)
