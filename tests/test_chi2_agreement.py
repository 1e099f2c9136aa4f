"""check_model's χ² (mitsuba_phong.testing.sampling: cells adapted to the
lobe) gives the verdict of Mitsuba's own ``mitsuba.chi2`` run to
convergence, wherever both can run: on every shipped model over a grid of
incidences (to 89°) and parameters. Mitsuba's quadrature is converged
first: its pdf table at ires and 2·ires must agree (the expected counts move
by Σ Δ²/E <= 4, the integral by <= 1e-4), from ires = 8 up to 32; where it
does not, Mitsuba's test cannot run there and that point is left out (and
counted: most of the grid must be compared)."""

import drjit as dr
import numpy as np
import pytest

#: (model, parameters) × incidences; the default run's grid, and the slow one's.
GRID = [("course_phong", {"shininess": 16.0}), ("course_phong", {"shininess": 200.0, "normalization": "energy"}),
        ("toon", {}), ("oren_nayar", {"roughness": 1.2}), ("ward", {"alpha_x": 0.1, "alpha_y": 0.3}),
        ("cool_warm", {})]
SLOW_GRID = GRID + [("course_phong", {"shininess": 0.0}), ("course_phong", {"lobe": "blinn_phong", "shininess": 64.0}),
                    ("ward", {"alpha_x": 0.3, "alpha_y": 0.05}), ("toon", {"bands": 7.0, "threshold": 0.5})]
INCIDENCES, SLOW_INCIDENCES = (45.0, 89.0), (0.0, 30.0, 60.0, 80.0, 89.0)
RES, SAMPLES = 41, 1 << 18


def mitsuba_verdict(mi, bsdf_dict, theta, tests):
    """Mitsuba's ChiSquareTest at incidence ``theta`` with its pdf table
    converged: True/False, or None where no ires up to 32 converges."""
    import mitsuba.chi2 as chi2

    bsdf = mi.load_dict(bsdf_dict)
    t = np.radians(theta)
    wi = [float(np.sin(t)), 0.0, float(np.cos(t))]
    _, pdf = chi2.BSDFAdapter(bsdf_dict["type"], bsdf_dict, wi=wi)

    def sample(u, *_):
        si = dr.zeros(mi.SurfaceInteraction3f, dr.width(u))
        si.wi, si.uv = wi, [0.5, 0.5]
        bs, _ = bsdf.sample(mi.BSDFContext(), si, u[0], mi.Vector2f(u[1], u[2]))
        return bs.wo, dr.select(bs.pdf > 0.0, 1.0, 0.0)

    test = chi2.ChiSquareTest(domain=chi2.SphericalDomain(), sample_func=sample, pdf_func=pdf, sample_dim=3,
                              sample_count=SAMPLES, res=RES, ires=8)
    test.tabulate_pdf()
    previous = np.array(test.pdf, dtype=np.float64)
    for ires in (16, 32):
        test.ires = ires
        test.tabulate_pdf()
        table = np.array(test.pdf, dtype=np.float64)
        drift = np.sum(np.square(table - previous) / np.maximum(table, 1.0))
        if drift <= 4.0 and abs(table.sum() - previous.sum()) / SAMPLES <= 1e-4:
            return bool(test.run(test_count=tests, quiet=True))
        previous = table
    return None


def lab_verdict(mi, bsdf_dict, theta, tests):
    from mitsuba_phong.models.parameters import parameters_of
    from mitsuba_phong.testing import budget, sampling, space

    bsdf = mi.load_dict(bsdf_dict)
    declared = parameters_of(type(bsdf.m_model))
    values = {k: float(bsdf_dict.get(k, p.default)) for k, p in declared.items()}
    test = sampling.Test(values, (0.5, 0.5), space.direction(theta), f"{theta}")
    alpha = budget.sidak(tests)
    [outcome] = sampling.run(bsdf, [test], SAMPLES, 1024, alpha, budget.normal_bound(alpha),
                             past_terminator=bool(bsdf.m_model.shades_past_terminator))
    return None if outcome.verdict == "unchecked" else outcome.verdict == "pass"


def agree(mi, grid, incidences, wrong=()):
    points = [(model, params, theta) for model, params in grid for theta in incidences]
    compared, differ = 0, []
    for model, params, theta in points + list(wrong):
        bsdf_dict = {"type": "shading_model", "model": model, **params,
                     "diffuse_reflectance": {"type": "rgb", "value": [0.5] * 3},
                     "specular_reflectance": {"type": "rgb", "value": [0.5] * 3}}
        theirs = mitsuba_verdict(mi, bsdf_dict, theta, len(points))
        ours = lab_verdict(mi, bsdf_dict, theta, len(points))
        if theirs is None or ours is None:
            continue
        compared += 1
        if theirs != ours:
            differ.append((model, params, theta, theirs, ours))
    return compared, differ


@pytest.fixture
def wrong_pdf(lab):
    """A model whose pdf claims uniform directions while it samples the default mixture."""
    from mitsuba_phong.models import MODELS, ShadingModel, register_model

    class Uniform(ShadingModel):
        def diffuse(self, wi, wo, p):
            return p.diffuse_reflectance * dr.inv_pi * wo.z

        def pdf(self, wi, wo, p, diffuse, specular):
            return dr.select(wo.z > 0, 0.5 * dr.inv_pi, 0.0)

    register_model("chi2_wrong_pdf", Uniform)
    yield "chi2_wrong_pdf"
    MODELS.pop("chi2_wrong_pdf")


def test01_verdicts_agree_with_mitsuba(lab, tmp_path, monkeypatch, wrong_pdf):
    monkeypatch.chdir(tmp_path)  # a failing Mitsuba run would write chi2_data.py (quiet: it does not)
    compared, differ = agree(lab, GRID, INCIDENCES, wrong=[(wrong_pdf, {}, 30.0)])
    assert not differ, differ
    assert compared >= len(GRID) * len(INCIDENCES) * 3 // 4, compared


@pytest.mark.slow
def test02_verdicts_agree_over_the_slow_grid(lab, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    compared, differ = agree(lab, SLOW_GRID, SLOW_INCIDENCES)
    assert not differ, differ
    assert compared >= len(SLOW_GRID) * len(SLOW_INCIDENCES) * 3 // 4, compared
