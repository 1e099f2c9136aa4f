"""The two-tone hemisphere environment as pure functions: the course's ambient
term and the sampling of the environment's directions, for the ``hemisphere``
emitter and the ``course`` integrator (and closed-form tests)."""

from __future__ import annotations

import drjit as dr
import mitsuba as mi


def hemisphere_ambient(N, up, sky, ground):
    """Two-tone hemisphere ambient mix(ground, sky, 0.5·(N·up + 1)) for a world
    normal ``N`` and a unit ``up``. It is also the exact irradiance / π that an
    environment of radiance ``sky`` above and ``ground`` below gives a surface
    of normal N (unoccluded), so tex·ambient is the Lambertian radiance."""
    t = 0.5 * (dr.dot(N, up) + 1.0)
    return dr.lerp(ground, sky, t)


def sky_sampling_weight(sky, ground):
    """Share of environment samples drawn from the sky hemisphere: its part of
    the luminance (½ when both are black), so the density follows the radiance."""
    total = mi.luminance(sky) + mi.luminance(ground)
    return dr.select(total > 0.0, mi.luminance(sky) / dr.select(total > 0.0, total, 1.0), 0.5)


def hemisphere_environment_sample(sample, up, p_sky):
    """A world direction drawn uniformly from the sky hemisphere (d·up > 0)
    with probability ``p_sky``, else from the ground one."""
    sky = sample.x < p_sky
    # Reuse the part of sample.x that picked the hemisphere
    u = dr.select(sky, sample.x / p_sky, (sample.x - p_sky) / (1.0 - p_sky))
    local = mi.warp.square_to_uniform_hemisphere(mi.Point2f(dr.clip(u, 0.0, 1.0), sample.y))
    local.z = dr.select(sky, local.z, -local.z)
    return mi.Frame3f(up).to_world(local)


def hemisphere_environment_pdf(d, up, p_sky):
    """Density of :func:`hemisphere_environment_sample`: p_sky/2π above, (1 − p_sky)/2π below."""
    return dr.select(dr.dot(d, up) > 0.0, p_sky, 1.0 - p_sky) * (0.5 * dr.inv_pi)
