"""An independent float64 numpy reference of the course model, for the tests only.

Nothing here imports mitsuba_phong: camera rays, ray casts, texture lookups and
shading are written from the formulas, so a test comparing a render with this
reference checks the plugins, not the plugins against themselves.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def normalize(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def dot(a, b):
    return np.sum(a * b, axis=-1)


# ---------------------------------------------------------------- camera

def look_at(origin, target, up):
    """Camera basis of Mitsuba's look_at: columns (left, up', forward)."""
    origin, target, up = (np.asarray(x, float) for x in (origin, target, up))
    forward = normalize(target - origin)
    left = normalize(np.cross(up, forward))
    return origin, np.stack([left, np.cross(forward, left), forward], axis=1)


def pixel_centre_rays(origin, target, up, fov_x_deg, width, height):
    """Origins and unit directions (H, W, 3) of Mitsuba's perspective camera
    through the pixel centres (fov along x, film x growing to the right)."""
    eye, basis = look_at(origin, target, up)
    tan_x = np.tan(np.radians(fov_x_deg) / 2)
    aspect = width / height
    sx = (np.arange(width) + 0.5) / width
    sy = (np.arange(height) + 0.5) / height
    x = (1 - 2 * sx)[None, :] * tan_x
    y = (1 - 2 * sy)[:, None] * tan_x / aspect
    local = np.stack(np.broadcast_arrays(x, y, np.ones_like(x * y)), axis=-1)
    d = normalize(local @ basis.T)
    return np.broadcast_to(eye, d.shape), d


# ---------------------------------------------------------------- ray casts

def intersect_sphere(o, d, centre, radius):
    """(t, hit, p, N, uv) of rays against a sphere; uv as Mitsuba's sphere
    (u = φ/2π from the local x axis about z, v = θ/π from +z)."""
    oc = o - np.asarray(centre, float)
    b = dot(oc, d)
    c = dot(oc, oc) - radius ** 2
    disc = b * b - c
    hit = disc > 0
    t = -b - np.sqrt(np.where(hit, disc, 0))
    hit &= t > 0
    p = o + t[..., None] * d
    N = normalize(p - np.asarray(centre, float))
    theta = np.arccos(np.clip(N[..., 2], -1, 1))
    phi = np.mod(np.arctan2(N[..., 1], N[..., 0]), 2 * np.pi)
    uv = np.stack([phi / (2 * np.pi), theta / np.pi], axis=-1)
    return t, hit, p, N, uv


def intersect_rectangle(o, d, to_world):
    """Rays against Mitsuba's rectangle ([-1, 1]² in local z = 0, normal +z)
    under the affine 4×4 ``to_world``; uv = (x + 1)/2, (y + 1)/2 locally."""
    M = np.asarray(to_world, float)
    inv = np.linalg.inv(M)
    ol = o @ inv[:3, :3].T + inv[:3, 3]
    dl = d @ inv[:3, :3].T
    t = -ol[..., 2] / dl[..., 2]
    pl = ol + t[..., None] * dl
    hit = (t > 0) & (np.abs(pl[..., 0]) <= 1) & (np.abs(pl[..., 1]) <= 1)
    p = o + t[..., None] * d
    N = normalize(np.broadcast_to(inv[:3, :3].T @ np.array([0, 0, 1.0]), p.shape))
    uv = np.stack([(pl[..., 0] + 1) / 2, (pl[..., 1] + 1) / 2], axis=-1)
    return t, hit, p, N, uv


def intersect_mesh(o, d, vertices, faces, vertex_normals, barycentrics=False):
    """Closest hit of rays against triangles (Möller-Trumbore); N is the
    renormalized barycentric mix of the vertex normals. ``barycentrics``:
    also (the face hit, its vertices' weights (…, 3)) as a sixth value."""
    shape = o.shape[:-1]
    o, d = o.reshape(-1, 3), d.reshape(-1, 3)
    v0, v1, v2 = (vertices[faces[:, k]] for k in range(3))
    e1, e2 = v1 - v0, v2 - v0
    best_t = np.full(len(o), np.inf)
    best = np.full((len(o), 3), np.nan)  # (face, b1, b2)
    for start in range(0, len(o), 512):
        oo, dd = o[start:start + 512, None], d[start:start + 512, None]
        pv = np.cross(dd, e2)
        det = dot(e1, pv)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_det = 1 / det
            tv = oo - v0
            b1 = dot(tv, pv) * inv_det
            qv = np.cross(tv, e1)
            b2 = dot(dd, qv) * inv_det
            t = dot(e2, qv) * inv_det
        ok = (np.abs(det) > 1e-14) & (b1 >= 0) & (b2 >= 0) & (b1 + b2 <= 1) & (t > 1e-9)
        t = np.where(ok, t, np.inf)
        k = np.argmin(t, axis=1)
        rows = np.arange(len(k))
        best_t[start:start + 512] = t[rows, k]
        best[start:start + 512] = np.stack([k, b1[rows, k], b2[rows, k]], axis=1)
    hit = np.isfinite(best_t)
    face = np.where(hit, best[:, 0], 0).astype(int)
    b1, b2 = best[:, 1:2], best[:, 2:3]
    n0, n1, n2 = (vertex_normals[faces[face, k]] for k in range(3))
    N = (1 - b1 - b2) * n0 + b1 * n1 + b2 * n2
    N = normalize(np.where(hit[:, None], N, [0, 0, 1.0]))  # misses: any unit vector
    t = np.where(hit, best_t, 1.0)  # misses: any point off the eye (shade() divides by |e − p|)
    p = o + t[:, None] * d
    found = (t.reshape(shape), hit.reshape(shape), p.reshape(shape + (3,)), N.reshape(shape + (3,)), None)
    if barycentrics:
        weights = np.where(hit[:, None], np.hstack([1 - b1 - b2, b1, b2]), 0.0)
        found += ((face.reshape(shape), weights.reshape(shape + (3,))),)
    return found


def checkerboard(uv, color0, color1, scale=1.0):
    """Mitsuba's checkerboard: color0 where both or neither of frac(uv·scale) > ½."""
    f = np.mod(uv * scale, 1.0) > 0.5
    same = (f[..., 0] == f[..., 1])[..., None]
    return np.where(same, np.asarray(color0, float), np.asarray(color1, float))


def checker_edge_distance(uv, scale=1.0):
    """Distance in uv·scale units to the nearest checker edge."""
    g = np.mod(uv * scale, 0.5)
    return np.min(np.minimum(g, 0.5 - g), axis=-1)


# ---------------------------------------------------------------- shading

@dataclass
class Material:
    tex: np.ndarray = field(default_factory=lambda: np.full(3, 0.5))
    spec: np.ndarray = field(default_factory=lambda: np.ones(3))
    shininess: float = 16.0
    specular_mode: str = "plastic"
    lobe: str = "phong"
    normalization: str = "course"


def lobe_cosine(N, V, L, lobe="phong"):
    """V·R with R = 2(N·L)N − L, or N·H with H = normalize(V + L)."""
    if lobe == "phong":
        return dot(V, 2 * dot(N, L)[..., None] * N - L)
    return dot(N, normalize(V + L))


def spec_pct(N, V, L, s, lobe="phong"):
    """max(V·R, 0)^s (or max(N·H, 0)^s), zero where N·L <= 0, with x^0 = 1."""
    x = np.clip(lobe_cosine(N, V, L, lobe), 0, 1)
    power = np.ones_like(x) if s == 0 else x ** s
    return np.where(dot(N, L) > 0, power, 0.0)


def shade(p, N, eye, material, lights, sky=None, ground=None, up=(0, 1, 0), tex=None,
          falloff="none", one_sided=False):
    """The course colour at points ``p`` with unit normals ``N`` (…, 3).

    ``lights``: list of (position, colour). ``tex`` overrides the material's
    diffuse colour per point (a texture lookup). As the lecture's shader,
    also where the eye is behind N (a covered pixel whose interpolated
    normal turns away from the eye); ``one_sided`` makes it zero there, as
    Mitsuba's BSDFs are.
    """
    tex = np.broadcast_to(material.tex if tex is None else tex, p.shape)
    spec = np.asarray(material.spec, float)
    V = normalize(eye - p)
    colour = np.zeros(p.shape)
    if sky is not None:
        t = 0.5 * (dot(N, normalize(np.asarray(up, float))) + 1)[..., None]
        colour += tex * ((1 - t) * np.asarray(ground, float) + t * np.asarray(sky, float))
    for position, c in lights:
        to_light = np.asarray(position, float) - p
        dist2 = dot(to_light, to_light)[..., None]
        L = to_light / np.sqrt(dist2)
        n_dot_l = dot(N, L)
        diffuse_pct = np.maximum(n_dot_l, 0)[..., None]
        specular = spec_pct(N, V, L, material.shininess, material.lobe)[..., None]
        if material.normalization == "energy":
            specular = specular * diffuse_pct * (material.shininess + 2) / 2
        tint = spec * tex if material.specular_mode == "metal" else spec
        term = np.asarray(c, float) * (tex * diffuse_pct + tint * specular)
        if falloff == "inverse_square":
            term = term / (np.pi * dist2)
        colour += term
    return np.where((dot(N, V) > 0)[..., None], colour, 0.0) if one_sided else colour


def silhouette_band(hit, width=2):
    """Pixels within ``width`` pixels of a hit/miss boundary (or the image edge)."""
    band = np.zeros_like(hit)
    for dy in range(-width, width + 1):
        for dx in range(-width, width + 1):
            shifted = np.roll(np.roll(hit, dy, axis=0), dx, axis=1)
            band |= shifted != hit
    band[:width], band[-width:], band[:, :width], band[:, -width:] = True, True, True, True
    return band
