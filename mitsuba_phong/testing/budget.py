"""The harness's sampling budget, derived: the significance of each test
after correcting for how many it runs, the normal bound that goes with it,
and the chance that a defect of a given size survives a check.

- χ²: Mitsuba's significance, 0.01 for the whole run, Šidák-corrected over
  the m tests run (``mi.chi2.ChiSquareTest.run``'s ``test_count``):
  α = 1 − 0.99^(1/m) each. A sampler whose density differs from its pdf by
  δ in probability over a region of mass m₀ gives the statistic a
  noncentrality λ >= N·δ²/m₀ (Cauchy–Schwarz over the region's cells); it
  survives a test with probability P(χ²_dof(λ) < critical value), normal
  approximation of the noncentral χ² (mean dof + λ, variance 2(dof + 2λ)).
- Normal deviates (the pdf's integral against the share of valid samples,
  the sampled albedo against the quadrature's): |z| <= Φ⁻¹(1 − α/2), the
  same α. A deviation of (z + k)·σ survives with probability Φ(−k).
- Random draws (stability, reciprocity, the terminator): a defect present
  at a fraction f of the (setting, direction) pairs drawn survives n
  independent draws with probability (1 − f)^n <= e^(−n·f)."""

from __future__ import annotations

import math

#: Mitsuba's significance level for a χ² run (mitsuba.chi2.ChiSquareTest.run).
SIGNIFICANCE = 0.01
#: The survival chance the budget lines quote sizes for.
SURVIVAL = 1e-3


def sidak(tests: int, significance: float = SIGNIFICANCE) -> float:
    """The significance of each of ``tests`` tests for ``significance`` over all."""
    return 1.0 - (1.0 - significance) ** (1.0 / max(tests, 1))


def normal_tail(z: float) -> float:
    """P(Z > z) of a standard normal."""
    return 0.5 * math.erfc(z / math.sqrt(2.0))


def normal_bound(alpha: float) -> float:
    """z with P(|Z| > z) = alpha (bisection on erfc)."""
    lo, hi = 0.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if 2.0 * normal_tail(mid) > alpha else (lo, mid)
    return hi


def p_value(dof: float, statistic: float) -> float:
    """P(χ²_dof >= statistic), by Mitsuba's regularized incomplete gamma (as ChiSquareTest.run)."""
    import mitsuba as mi

    if dof < 1 or not math.isfinite(statistic):
        return 0.0
    return float(1.0 - mi.math_py.rlgamma(dof / 2.0, statistic / 2.0))


def chi2_critical(dof: float, alpha: float) -> float:
    """The χ²_dof value exceeded with probability ``alpha`` (Wilson–Hilferty)."""
    z = normal_bound(2.0 * alpha)
    return dof * (1.0 - 2.0 / (9.0 * dof) + z * math.sqrt(2.0 / (9.0 * dof))) ** 3


def chi2_survival(dof: float, alpha: float, noncentrality: float) -> float:
    """The chance that a defect of noncentrality λ passes one χ² test."""
    critical = chi2_critical(dof, alpha)
    return 1.0 - normal_tail((critical - dof - noncentrality) / math.sqrt(2.0 * (dof + 2.0 * noncentrality)))


def chi2_detectable(dof: float, alpha: float, survival: float = SURVIVAL) -> float:
    """The noncentrality λ (= N·δ²/m₀) that survives one test with probability ``survival``."""
    lo, hi = 0.0, 1e9
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if chi2_survival(dof, alpha, mid) > survival else (lo, mid)
    return hi


def draws_detectable(draws: int, survival: float = SURVIVAL) -> float:
    """The fraction f of pairs that ``draws`` random draws miss with probability ``survival``: −log(survival)/n."""
    return -math.log(survival) / max(draws, 1)


def sampling_line(tests: int, count: int, cells: int) -> str:
    """What the sampling check's budget is, in words."""
    alpha = sidak(tests)
    dof = cells - 1
    lam = chi2_detectable(dof, alpha)
    z = normal_bound(alpha)
    return (f"{tests} tests, {count} samples each in {cells} cells adapted to the lobe; significance "
            f"{SIGNIFICANCE:g} over all ({alpha:.2g} each); a sampler off by δ in probability on a region of mass "
            f"m survives a test with chance <= {SURVIVAL:g} once δ²/m >= {lam / count:.2g} (a lobe of mass 0.5 "
            f"mis-sampled by {math.sqrt(lam / count * 0.5) / 0.5:.1%}); a pdf integral off by (z + 3.1)·σ, "
            f"z = {z:.2f}, survives with chance 1e-3 (σ = 0 where every sample is valid: the quadrature's "
            f"tolerance, about 1e-4)")


def draws_line(draws: int, what: str) -> str:
    """A random-draw check's budget, in words."""
    return (f"{draws} random {what}; a defect at a fraction f of them survives with chance e^(−{draws}·f): "
            f"<= {SURVIVAL:g} for f >= {draws_detectable(draws):.2g}")
