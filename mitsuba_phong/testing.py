"""The lab's checks as functions, for tests of the plugins and of users' models."""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np


def directional_albedo(bsdf: mi.BSDF, theta_i, sample_count: int = 1 << 18, seed: int = 0,
                       ctx: mi.BSDFContext | None = None):
    """White-furnace albedo ∫ eval(wi, wo) dωo for incidence angles ``theta_i``
    (radians, measured from the normal, in the φ = 0 plane), estimated as the
    mean of ``sample`` weights: the radiance the BSDF reflects under a white
    environment of radiance 1 (``ctx`` selects components). Returns (albedo,
    standard error), each of shape (len(theta_i), 3)."""
    theta_i = np.atleast_1d(np.asarray(theta_i, dtype=np.float64))
    n = len(theta_i) * sample_count
    lane_theta = np.repeat(theta_i, sample_count)
    si = dr.zeros(mi.SurfaceInteraction3f, n)
    si.wi = mi.Vector3f(np.sin(lane_theta), 0.0, np.cos(lane_theta))
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, n)
    _, weight = bsdf.sample(ctx or mi.BSDFContext(), si, sampler.next_1d(), sampler.next_2d())
    weight = np.array(weight, dtype=np.float64).T.reshape(len(theta_i), sample_count, 3)
    return weight.mean(axis=1), weight.std(axis=1, ddof=1) / np.sqrt(sample_count)


def radiance_samples(scene: mi.Scene, integrator: mi.Integrator, origins, directions,
                     spp: int, seed: int = 0):
    """``spp`` independent estimates of the radiance ``integrator`` returns
    along each ray (origins, unit directions: arrays of shape (n, 3)), as an
    array of shape (n, spp, 3): per-ray means and standard errors follow."""
    origins, directions = np.asarray(origins, np.float64), np.asarray(directions, np.float64)
    n = len(origins)
    o = np.repeat(origins, spp, axis=0).T
    d = np.repeat(directions, spp, axis=0).T
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, n * spp)
    ray = mi.Ray3f(mi.Point3f(o), mi.Vector3f(d))
    radiance = integrator.sample(scene, sampler, ray)[0]
    return np.array(radiance, dtype=np.float64).T.reshape(n, spp, 3)
