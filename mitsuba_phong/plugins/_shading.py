"""Where the ``course`` integrator evaluates the model (its ``shading``
property): at every pixel's hit (Phong shading), at the hit triangle's
vertices with the results interpolated (Gouraud), or with the face's normal
(flat); and a BSDF's evaluation in world space where its model offers one."""

from __future__ import annotations

import drjit as dr
import mitsuba as mi

from ..models.base import WorldDirections
from ._plugin import in_lecture_view, require_variant
from .shading_model import ShadingModelBSDF

require_variant(__name__)


def world_evaluation(bsdf):
    """``evaluate(ctx, si, V, L, active)``: ``bsdf.eval(ctx, si, si.to_local(L))``
    from the world-space directions V and L and the shading normal
    ``si.sh_frame.n`` (no shading frame, no ``to_local``), not masked by
    ``active`` (the caller masks); or None where the BSDF is not a shading
    model whose model :meth:`~mitsuba_phong.models.base.ShadingModel.offers_world`."""
    if not isinstance(bsdf, ShadingModelBSDF) or not bsdf.m_model.offers_world():
        return None

    def evaluate(ctx, si, V, L, active):
        with bsdf.model_code():
            return bsdf.m_model.value_world(WorldDirections(si.sh_frame.n, V, L), bsdf.point(si, active),
                                            *bsdf.enabled(ctx), turned_away=in_lecture_view(ctx))
    return evaluate


class PixelShading:
    """Phong shading: the model at every pixel's hit, with the interpolated
    (shading) normal — what the lecture's fragment shader does."""

    name = "pixel"

    def points(self, scene, si, ray, hit):
        """(weight, shading point, V) triples whose weighted sum is the
        pixel's light: a weight of None is 1, V the world direction to the
        eye."""
        return [(None, si, -ray.d)]

    def check(self, scene):
        """Refuse a scene this shading cannot handle (any scene, here)."""


class FlatShading(PixelShading):
    """Flat shading: the model at the hit with the face's (geometric) normal."""

    name = "flat"

    def points(self, scene, si, ray, hit):
        flat = mi.SurfaceInteraction3f(si)
        flat.sh_frame = mi.Frame3f(si.n)
        flat.wi = flat.to_local(-ray.d)
        return [(None, flat, -ray.d)]


class VertexShading(PixelShading):
    """Gouraud shading: the model at the hit triangle's three vertices (their
    positions and normals, the same lights and eye), its results interpolated
    barycentrically across the triangle, as OpenGL's fixed function did.
    Triangle meshes with vertex normals only. Textures are read at the
    pixel's uv, as OpenGL applied them per fragment to Gouraud colours."""

    name = "vertex"

    def points(self, scene, si, ray, hit):
        # The hit triangle's vertices, from each of the scene's meshes in
        # turn: not by a virtual call through si.shape, which drjit traces
        # for every live mesh of the process, one without vertex normals (of
        # another scene) included, whose empty normals it cannot gather
        P, N = [dr.zeros(mi.Point3f) for _ in range(3)], [dr.zeros(mi.Vector3f) for _ in range(3)]
        for mesh in scene.shapes():
            mine = hit & (si.shape == mi.ShapePtr(mesh))
            face = mesh.face_indices(si.prim_index, mine)
            for k in range(3):
                P[k] = dr.select(mine, mesh.vertex_position(face[k], mine), P[k])
                N[k] = dr.select(mine, mesh.vertex_normal(face[k], mine), N[k])
        # barycentric coordinates of the hit in its triangle
        e1, e2, d = P[1] - P[0], P[2] - P[0], si.p - P[0]
        d11, d12, d22 = dr.dot(e1, e1), dr.dot(e1, e2), dr.dot(e2, e2)
        d1, d2 = dr.dot(d, e1), dr.dot(d, e2)
        # never 0 where a triangle is hit (degenerate ones never are); 0 at misses
        inv = dr.select(hit, dr.rcp(d11 * d22 - d12 * d12), 0.0)
        b1, b2 = (d22 * d1 - d12 * d2) * inv, (d11 * d2 - d12 * d1) * inv
        weights = [1.0 - b1 - b2, b1, b2]
        points = []
        for k in range(3):
            vertex = mi.SurfaceInteraction3f(si)  # textures are still read at the pixel's uv
            vertex.p = P[k]
            vertex.sh_frame = mi.Frame3f(dr.normalize(N[k]))
            V = dr.normalize(ray.o - P[k])  # the eye, seen from the vertex
            vertex.wi = vertex.to_local(V)
            points.append((weights[k], vertex, V))
        return points

    def check(self, scene):
        """Vertex shading needs vertices: every shape a triangle mesh with
        vertex normals."""
        for shape in scene.shapes():
            if not shape.is_mesh():
                raise ValueError(f"course: shading \"vertex\" needs triangle meshes; shape "
                                 f"'{shape.id()}' is a {shape.class_name()} (use \"pixel\" or "
                                 f"\"flat\", or a mesh of it)")
            if not shape.has_vertex_normals():
                raise ValueError(f"course: shading \"vertex\" needs vertex normals; mesh "
                                 f"'{shape.id()}' has none (use \"flat\" for its faces)")


#: Where the model is evaluated, by the ``shading`` property.
SHADINGS = {shading.name: shading for shading in (PixelShading(), VertexShading(), FlatShading())}
