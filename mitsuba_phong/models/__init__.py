"""Shading models: the unit of the lab. A model declares its parameters and
writes its diffuse and/or specular component; the ``shading_model`` BSDF
plugin makes it a Mitsuba BSDF (properties, textures, traverse, components,
sampling)::

    import drjit as dr
    from mitsuba_phong.models import ShadingModel, register_model

    class Wrap(ShadingModel):
        parameters = {"wrap": 0.5, "tint": (1.0, 1.0, 1.0)}
        bounds = {"wrap": (0.0, 1.0)}
        def diffuse(self, wi, wo, p):                 # BSDF × cos θo, local frame
            return p.diffuse_reflectance * dr.inv_pi * dr.maximum((wo.z + p.wrap) / (1 + p.wrap), 0)
        def specular(self, wi, wo, p):
            return p.tint * p.specular_reflectance * dr.inv_pi * dr.square(dr.maximum(wo.z, 0))

    register_model("wrap", Wrap)
    bsdf = {"type": "shading_model", "model": "wrap", "wrap": 0.3}

Shipped: ``course_phong`` (the lecture's model, also the ``course_phong``
plugin), ``toon``, ``oren_nayar``, ``ward`` (anisotropic) and ``cool_warm``
(Gooch tone shading). Installed packages add models through the entry-point
group ``mitsuba_phong.models``. Check a model with
:func:`mitsuba_phong.testing.check_model`.
"""

from .base import MODELS, ShadingModel, ShadingPoint, import_models, load_entry_points, register_model
from .cool_warm import CoolWarm
from .course_phong import CoursePhong
from .oren_nayar import OrenNayar
from .parameters import RGB, Float, Parameter
from .toon import Toon
from .ward import Ward

__all__ = ["MODELS", "RGB", "Float", "Parameter", "ShadingModel", "ShadingPoint", "import_models",
           "load_entry_points", "register_model"]

register_model("course_phong", CoursePhong)
register_model("toon", Toon)
register_model("oren_nayar", OrenNayar)
register_model("ward", Ward)
register_model("cool_warm", CoolWarm)
