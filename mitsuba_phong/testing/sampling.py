"""χ² of a BSDF's sampler against its pdf, and its white-furnace albedo,
on cells adapted to the lobe: many tests (settings × incidences) in one
batch, one value per lane (:meth:`ShadingModelBSDF.lanes`).

Per test, in the equal-area coordinates (φ, v) of the sphere (v = 1 − cos θ,
dω = dφ dv, v formed as (x² + y²)/(1 + z) above the horizon: sharp lobes at
the normal keep their angles in float32):

1. cells: a k-d tree splitting at the median of ``PILOT``·cells pilot
   samples of the sampler (another seed than the test's), and of probes on
   circles about the mirror direction and the normal at every scale (1e-6
   to 1 rad), so cells are fine wherever the sampler puts mass and about
   the directions where lobes sit, however sharp;
2. the histogram of ``count`` samples (those of positive pdf) in the cells;
3. the pdf's and eval's integrals over each cell by Gauss–Legendre
   quadrature at n and 2n points a side, from n = 4 until the two agree
   (:func:`converged`) or n = 16 gives up: that test is then not checked;
4. Mitsuba's pooled χ² (``mi.math.chi2``, cells of expected count < 5
   pooled, p-value by ``rlgamma``), the pdf's integral against the share of
   valid samples, and the sampled albedo (the mean weight) against the
   quadrature's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import drjit as dr
import mitsuba as mi
import numpy as np

from .checks import _interaction

#: Pilot samples per cell that the k-d tree splits at their medians, and the
#: least share of a side either child keeps.
PILOT, SHRINK = 8, 0.1
#: Gauss–Legendre points a side per piece of a cell (n, compared with 2n),
#: and how often a piece may split in four (:func:`quadrature`).
POINTS, LEVELS = 4, 6
#: A piece splits where n and 2n points differ by more than PIECE_COUNTS
#: expected samples and PIECE_RELATIVE of its own integral.
PIECE_COUNTS, PIECE_RELATIVE = 0.02, 1e-3
#: Converged: the expected counts move by Σ Δ²/E <= CHI2_DRIFT between n and
#: 2n points (the χ² statistic, of standard deviation √(2·dof) ~ 45 for 1024
#: cells, moves by about Σ Δ²/E ± 2√(Σ Δ²/E): a tenth of that deviation), the
#: pdf's integral by <= INTEGRAL_DRIFT and the albedo by <=
#: ALBEDO_DRIFT·max(1, albedo).
CHI2_DRIFT, INTEGRAL_DRIFT, ALBEDO_DRIFT = 4.0, 1e-4, 1e-4
#: float32 rounding of a pdf or eval summed over a test's cells.
ROUNDING = 1e-5
#: The least effective samples count²·A²/∫eval²/pdf (for the normal bound
#: on the sampled albedo) before the sampled albedo is compared.
MIN_EFFECTIVE = 100


@dataclass
class Test:
    """One χ²/albedo test: the parameters ``values`` (name -> number or
    RGB triple), the reflectances (diffuse, specular), the incidence ``wi``
    and what to call it."""

    values: dict
    reflectance: tuple
    wi: np.ndarray
    label: str
    setting: object = None

    @property
    def turn(self) -> float:
        """The azimuth of the mirror direction: cells are laid out about it (the lobe away from φ = ±π)."""
        return float(np.arctan2(-self.wi[1], -self.wi[0])) if np.hypot(self.wi[0], self.wi[1]) > 1e-9 else 0.0


@dataclass
class Outcome:
    """What one test found: ``verdict`` "pass", "fail" or "unchecked"
    (quadrature not converged), the reasons, and the numbers."""

    test: Test
    verdict: str = "pass"
    reasons: list = field(default_factory=list)
    p_value: float = 1.0
    pdf_integral: float = 0.0
    valid_share: float = 0.0
    albedo: np.ndarray | None = None
    sampled_albedo: np.ndarray | None = None
    points: int = 0
    #: Why the sampled albedo was not compared (the energy check's own "unchecked"), or "".
    unchecked_albedo: str = ""


def coordinates(w: np.ndarray, turn=0.0) -> tuple[np.ndarray, np.ndarray]:
    """(φ − ``turn`` in [−π, π), v = 1 − cos θ) of unit directions (n, 3), float64."""
    w = np.asarray(w, dtype=np.float64)
    up = w[:, 2] > 0
    v = np.where(up, (w[:, 0] ** 2 + w[:, 1] ** 2) / (1.0 + np.abs(w[:, 2])), 1.0 - w[:, 2])
    phi = np.mod(np.arctan2(w[:, 1], w[:, 0]) - turn + np.pi, 2.0 * np.pi) - np.pi
    return phi, v


def directions(phi: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The unit directions at (φ, v), (n, 3)."""
    r = np.sqrt(np.maximum(v * (2.0 - v), 0.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), 1.0 - v], axis=1)


def probes(wi: np.ndarray, count: int = 1024) -> np.ndarray:
    """Directions on circles about the mirror direction of ``wi`` and about
    the normal at angles from 1e-6 to 1 rad (log-spaced), (count, 3)."""
    k = np.arange(count // 2)
    angle = np.exp(np.linspace(np.log(1e-6), 0.0, len(k)))
    azimuth = k * 2.399963229728653  # the golden angle
    points = []
    for axis in (np.array([-wi[0], -wi[1], wi[2]]), np.array([0.0, 0.0, 1.0])):
        s = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
        s /= np.linalg.norm(s)
        t = np.cross(axis, s)
        local = np.sin(angle)[:, None] * (np.cos(azimuth)[:, None] * s + np.sin(azimuth)[:, None] * t)
        points.append(local + np.cos(angle)[:, None] * axis)
    return np.concatenate(points)


def _arcs(box):
    """The arc lengths of boxes' sides at their middle: (Δφ·sin θ, Δθ = Δv/sin θ)."""
    mid_v = 0.5 * (box[..., 2] + box[..., 3])
    sin = np.sqrt(np.maximum(mid_v * (2.0 - mid_v), 1e-12))
    return (box[..., 1] - box[..., 0]) * sin, (box[..., 3] - box[..., 2]) / sin


def build_cells(phi, v, test, tests: int, depth: int, v_max: float, horizon_split: bool):
    """A k-d tree per test over its points (φ, v, test index): ``depth``
    levels of median splits (kept SHRINK of the side from its ends), each
    cell split across its longer side (:func:`_arcs`); with ``horizon_split`` the
    first split is at v = 1. Returns (splits, axes) per level, (tests, 2^l)
    each, and the leaves' boxes (tests, 2^depth, 4): φ0, φ1, v0, v1."""
    box = np.tile(np.array([-np.pi, np.pi, 0.0, v_max]), (tests, 1, 1))
    node = np.zeros(len(phi), dtype=np.int64)
    splits, axes = [], []
    coords = (phi, v)
    for level in range(depth):
        nodes = 1 << level
        arc_phi, arc_theta = _arcs(box)
        axis = np.where(arc_phi >= arc_theta, 0, 1)
        if level == 0 and horizon_split:
            axis[:] = 1
        lo = np.where(axis == 0, box[..., 0], box[..., 2])
        hi = np.where(axis == 0, box[..., 1], box[..., 3])
        flat = test * nodes + node
        point_axis = axis.ravel()[flat]
        c = np.where(point_axis == 0, coords[0], coords[1])
        span = (hi - lo).ravel()[flat]
        key = flat + np.clip((c - lo.ravel()[flat]) / np.where(span > 0, span, 1.0), 0.0, 1.0 - 1e-9)
        order = np.argsort(key, kind="stable")
        counts = np.bincount(flat, minlength=tests * nodes)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        median = c[order][np.minimum(starts + counts // 2, len(c) - 1)] if len(c) else np.zeros(tests * nodes)
        split = np.where(counts >= 2, median, 0.5 * (lo + hi).ravel())
        # no child thinner than a tenth of its parent: cells stay within 10:1 (a
        # sliver's far end can hold a lobe's tail that its quadrature misses)
        margin = SHRINK * (hi - lo).ravel()
        split = np.clip(split, lo.ravel() + margin, hi.ravel() - margin)
        if level == 0 and horizon_split:
            split[:] = 1.0
        split = split.reshape(tests, nodes)
        splits.append(split)
        axes.append(axis)
        node = 2 * node + (c >= split.ravel()[flat])
        below, above = box.copy(), box.copy()
        for a in (0, 1):
            chosen = axis == a
            below[..., 2 * a + 1] = np.where(chosen, split, box[..., 2 * a + 1])
            above[..., 2 * a] = np.where(chosen, split, box[..., 2 * a])
        box = np.stack([below, above], axis=2).reshape(tests, 2 * nodes, 4)
    return splits, axes, box


def locate(phi, v, test, splits, axes) -> np.ndarray:
    """The leaf index of each point (φ, v) in its test's tree."""
    node = np.zeros(len(phi), dtype=np.int64)
    for split, axis in zip(splits, axes):
        nodes = split.shape[1]
        flat = test * nodes + node
        c = np.where(axis.ravel()[flat] == 0, phi, v)
        node = 2 * node + (c >= split.ravel()[flat])
    return node


def _lanes(tests: list[Test], repeat) -> dict:
    """The per-lane values (:meth:`ShadingModelBSDF.lanes`) of the tests,
    each repeated ``repeat`` times (a number or one count per test)."""
    def colour(numbers):
        numbers = np.asarray(numbers, dtype=np.float32)
        numbers = np.broadcast_to(numbers[:, None], (len(numbers), 3)) if numbers.ndim == 1 else numbers
        return mi.Color3f(mi.Float(numbers[:, 0]), mi.Float(numbers[:, 1]), mi.Float(numbers[:, 2]))

    lanes = {"diffuse_reflectance": colour(np.repeat([t.reflectance[0] for t in tests], repeat)),
             "specular_reflectance": colour(np.repeat([t.reflectance[1] for t in tests], repeat))}
    for key in tests[0].values:
        numbers = np.repeat(np.array([t.values[key] for t in tests], dtype=np.float64), repeat, axis=0)
        lanes[key] = mi.Float(numbers.astype(np.float32)) if numbers.ndim == 1 else colour(numbers)
    return lanes


def draw(bsdf, tests: list[Test], count: int, seed: int):
    """``count`` samples per test: (wo (n, 3), pdf (n,), weight (n, 3)), float64."""
    rng = np.random.default_rng(seed)
    n = len(tests) * count
    u = rng.random((3, n), dtype=np.float32)
    si = _interaction(np.repeat(np.array([t.wi for t in tests]), count, axis=0))
    with bsdf.lanes(_lanes(tests, count)):
        bs, weight = bsdf.sample(mi.BSDFContext(), si, mi.Float(u[0]), mi.Point2f(mi.Float(u[1]), mi.Float(u[2])))
        dr.eval(bs.wo, bs.pdf, weight)
        return (np.array(bs.wo, dtype=np.float64).T, np.array(bs.pdf, dtype=np.float64),
                np.array(weight, dtype=np.float64).T)


def integrate(bsdf, tests: list[Test], test_of: np.ndarray, boxes: np.ndarray, points: tuple[int, ...]):
    """Gauss–Legendre integrals over boxes (φ0, φ1, v0, v1) of the tests
    ``test_of`` (ascending), at each number of ``points`` a side: for each,
    pdf (boxes,) and eval, eval²/pdf and eval where pdf = 0 (boxes, 9)."""
    rules = [np.polynomial.legendre.leggauss(n) for n in points]
    x = np.concatenate([np.repeat(r[0], len(r[0])) for r in rules])  # φ node
    y = np.concatenate([np.tile(r[0], len(r[0])) for r in rules])  # v node
    w = np.concatenate([np.outer(r[1], r[1]).ravel() for r in rules])
    b = boxes
    half_phi, half_v = 0.5 * (b[:, 1] - b[:, 0]), 0.5 * (b[:, 3] - b[:, 2])
    phi = (0.5 * (b[:, 0] + b[:, 1]))[:, None] + half_phi[:, None] * x
    v = (0.5 * (b[:, 2] + b[:, 3]))[:, None] + half_v[:, None] * y
    weight = ((half_phi * half_v)[:, None] * w).ravel()
    per_box = len(w)
    lane_test = np.repeat(test_of, per_box)
    wo = directions(phi.ravel() + np.array([t.turn for t in tests])[lane_test], v.ravel())
    si = _interaction(np.array([t.wi for t in tests])[lane_test])
    with bsdf.lanes(_lanes(tests, np.bincount(test_of, minlength=len(tests)) * per_box)):
        value, pdf = bsdf.eval_pdf(mi.BSDFContext(), si, mi.Vector3f(wo.T.astype(np.float32)))
        dr.eval(value, pdf)
        value, pdf = np.array(value, dtype=np.float64).T, np.array(pdf, dtype=np.float64)
    # eval, eval²/pdf (the sampled albedo's second moment) and eval where the pdf is 0
    reached = pdf[:, None] > 0
    value = np.concatenate([value, np.where(reached, np.square(value) / np.where(reached, pdf[:, None], 1.0), 0.0),
                            np.where(reached, 0.0, value)], axis=1)
    pdf, value = (pdf * weight).reshape(len(b), per_box), (value * weight[:, None]).reshape(len(b), per_box, 9)
    results, start = [], 0
    for n in points:
        results.append((pdf[:, start:start + n * n].sum(axis=1), value[:, start:start + n * n].sum(axis=1)))
        start += n * n
    return results


def _squares(boxes):
    """Each test's cells cut along their longer side into pieces of about
    square arcs (up to 1/SHRINK of them): (test, cell, piece box) arrays."""
    T, cells = boxes.shape[:2]
    b = boxes.reshape(-1, 4)
    arc_phi, arc_theta = _arcs(b)
    along_phi = arc_phi >= arc_theta
    k = np.clip(np.round(np.maximum(arc_phi, arc_theta) / np.maximum(np.minimum(arc_phi, arc_theta), 1e-300)),
                1, round(1 / SHRINK)).astype(np.int64)
    index = np.repeat(np.arange(len(b)), k)
    j = np.arange(len(index)) - np.repeat(np.cumsum(k) - k, k)
    kk = k[index]
    piece = b[index].copy()
    for axis, chosen in ((0, along_phi[index]), (2, ~along_phi[index])):
        lo, hi = b[index, axis], b[index, axis + 1]
        piece[:, axis] = np.where(chosen, lo + (hi - lo) * j / kk, lo)
        piece[:, axis + 1] = np.where(chosen, lo + (hi - lo) * (j + 1) / kk, hi)
    return index // cells, index % cells, piece


def quadrature(bsdf, tests: list[Test], boxes: np.ndarray, count: int):
    """Each cell's pdf integral (tests, cells) and each test's albedo, the
    second moment of the sampled albedo's weight and the albedo where the pdf
    is 0 (tests, 9), by adaptive Gauss–Legendre: every piece (at first the cell itself)
    at n = POINTS and 2n points a side; a piece whose two results differ by
    more than PIECE_COUNTS expected samples (or PIECE_RELATIVE of its own)
    splits into four, up to LEVELS times. Returns them with, per test, the
    drifts between n and 2n summed over the final pieces (see
    :func:`converged`) and the number of pieces."""
    T, cells = boxes.shape[:2]
    test_of, cell_of, pieces = _squares(boxes)
    done = []  # (test, cell, Δpdf, pdf, Δalbedo, albedo) of accepted pieces
    for level in range(LEVELS + 1):
        order = np.argsort(test_of, kind="stable")
        test_of, cell_of, pieces = test_of[order], cell_of[order], pieces[order]
        (coarse, coarse_all), (fine, fine_all) = integrate(bsdf, tests, test_of, pieces, (POINTS, 2 * POINTS))
        coarse_albedo, fine_albedo = coarse_all[:, :3], fine_all[:, :3]
        d_pdf, d_albedo = fine - coarse, np.abs(fine_albedo - coarse_albedo).max(axis=1)
        split = (count * np.abs(d_pdf) > np.maximum(PIECE_COUNTS, PIECE_RELATIVE * count * np.abs(fine))) | \
            (d_albedo > np.maximum(1e-9, PIECE_RELATIVE * np.abs(fine_albedo).max(axis=1)))
        if level == LEVELS:
            split[:] = False
        keep = ~split
        done.append((test_of[keep], cell_of[keep], d_pdf[keep], fine[keep], fine_albedo[keep] - coarse_albedo[keep],
                     fine_all[keep]))
        if not split.any():
            break
        b = pieces[split]
        mid_phi, mid_v = 0.5 * (b[:, 0] + b[:, 1]), 0.5 * (b[:, 2] + b[:, 3])
        pieces = np.concatenate([np.stack([b[:, 0], mid_phi, b[:, 2], mid_v], 1),
                                 np.stack([mid_phi, b[:, 1], b[:, 2], mid_v], 1),
                                 np.stack([b[:, 0], mid_phi, mid_v, b[:, 3]], 1),
                                 np.stack([mid_phi, b[:, 1], mid_v, b[:, 3]], 1)])
        test_of, cell_of = np.tile(test_of[split], 4), np.tile(cell_of[split], 4)
    t, c, d_pdf, pdf, d_albedo, albedo = (np.concatenate(parts) for parts in zip(*done))
    flat = t * cells + c
    pdf_cells = np.bincount(flat, pdf, T * cells).reshape(T, cells)
    drift_cells = np.bincount(flat, d_pdf, T * cells).reshape(T, cells)
    albedo_tests = np.stack([np.bincount(t, albedo[:, k], T) for k in range(9)], axis=1)
    drift_albedo = np.stack([np.bincount(t, d_albedo[:, k], T) for k in range(3)], axis=1)
    return pdf_cells, albedo_tests, drift_cells, drift_albedo, np.bincount(t, minlength=T)


def converged(pdf_cells, albedo, drift_cells, drift_albedo, count: int) -> tuple[bool, str]:
    """Whether a test's integrals have converged (see CHI2_DRIFT), and what moved if not."""
    expected = count * pdf_cells
    drift = float(np.sum(np.square(count * drift_cells) / np.maximum(expected, 1.0)))
    integral = abs(float(drift_cells.sum()))
    moved = float(np.max(np.abs(drift_albedo)))
    ok = drift <= CHI2_DRIFT and integral <= INTEGRAL_DRIFT and moved <= ALBEDO_DRIFT * max(1.0, float(albedo.max()))
    return ok, (f"the quadrature did not converge within {LEVELS} subdivisions: between {POINTS} and "
                f"{2 * POINTS} points a side the expected counts move by Σ Δ²/E = {drift:.3g}, the pdf's "
                f"integral by {integral:.2g}, the albedo by {moved:.2g}")


def run(bsdf, tests: list[Test], count: int, cells: int, alpha: float, z: float, seed: int = 0,
        past_terminator: bool = False, conserving: bool = False) -> list[Outcome]:
    """Each test (see the module's description): ``alpha`` the significance
    of each χ² (already corrected for the tests run), ``z`` the bound of
    the normal deviates (pdf integral, albedo) per test; ``conserving``:
    hold the quadrature albedo to <= 1 where the reflectances sum to <= 1."""
    from .budget import p_value

    depth = int(np.log2(cells))
    T = len(tests)
    v_max = 2.0 if past_terminator else 1.0
    pilot_wo, pilot_pdf, _ = draw(bsdf, tests, PILOT * cells, seed + 1)
    probe = [probes(t.wi) for t in tests]
    wo = np.concatenate([pilot_wo[pilot_pdf > 0]] + probe)
    test_of = np.concatenate([np.repeat(np.arange(T), PILOT * cells)[pilot_pdf > 0]] +
                             [np.full(len(p), k) for k, p in enumerate(probe)])
    if not past_terminator:
        keep = wo[:, 2] > 0
        wo, test_of = wo[keep], test_of[keep]
    phi, v = coordinates(wo, np.array([t.turn for t in tests])[test_of])
    splits, axes, boxes = build_cells(phi, v, test_of, T, depth, v_max, past_terminator)

    wo, pdf, weight = draw(bsdf, tests, count, seed)
    test_of = np.repeat(np.arange(T), count)
    valid = pdf > 0
    phi, v = coordinates(wo[valid], np.array([t.turn for t in tests])[test_of[valid]])
    leaf = locate(phi, v, test_of[valid], splits, axes)
    histogram = np.bincount(test_of[valid] * cells + leaf, minlength=T * cells).reshape(T, cells).astype(np.float64)
    weights = weight.reshape(T, count, 3)
    sampled = weights.mean(axis=1)

    integrals = [None] * T
    pdf_all, albedo_all, drift_all, drift_albedo_all, pieces = quadrature(bsdf, tests, boxes, count)
    outcomes = [Outcome(t) for t in tests]
    for k, outcome in enumerate(outcomes):
        outcome.points = int(pieces[k])
        ok, why = converged(pdf_all[k], albedo_all[k], drift_all[k], drift_albedo_all[k], count)
        if not ok:
            outcome.verdict, outcome.reasons = "unchecked", [why]
        integrals[k] = pdf_all[k], albedo_all[k]

    for k, outcome in enumerate(outcomes):
        if outcome.verdict == "unchecked":
            continue
        pdf_cells, moments = integrals[k]
        albedo, moment, missed = moments[:3], moments[3:6], moments[6:]
        outcome.albedo, outcome.sampled_albedo = albedo, sampled[k]
        expected = count * pdf_cells
        outcome.pdf_integral = float(pdf_cells.sum())
        share = float(histogram[k].sum() / count)
        outcome.valid_share = share
        order = np.argsort(expected, kind="stable")
        if np.any(pdf_cells < 0):
            outcome.reasons.append(f"the pdf is negative (cell integral {pdf_cells.min():.3g})")
        if np.any((expected <= 0) & (histogram[k] > 0)):
            outcome.reasons.append(f"{int(histogram[k][expected <= 0].sum())} samples fell where the pdf is 0")
        else:
            stat, dof, _, _ = mi.math.chi2(mi.Float64(histogram[k][order]), mi.Float64(expected[order]), 5)
            outcome.p_value = p_value(float(dof), float(stat))
            if not outcome.p_value >= alpha:
                outcome.reasons.append(f"χ² rejects the sampler against the pdf (p = {outcome.p_value:.3g} < "
                                       f"{alpha:.3g}, χ² = {float(stat):.1f}, {int(dof)} dof)")
        tolerance = z * np.sqrt(share * (1.0 - share) / count) + INTEGRAL_DRIFT + ROUNDING
        if abs(outcome.pdf_integral - share) > tolerance:
            outcome.reasons.append(f"the pdf integrates to {outcome.pdf_integral:.5f} where {share:.5f} of the "
                                   f"samples are valid (tolerance {tolerance:.2g})")
        # the sampled albedo's standard error as the pdf has it (the samples'
        # own misses what they never reach); too few effective samples: unchecked
        error = np.sqrt(np.maximum(moment - np.square(albedo), 0.0) / count)
        effective = count * np.square(albedo) / np.maximum(moment, 1e-300)
        slack = ALBEDO_DRIFT * max(1.0, albedo.max()) + ROUNDING
        gap = np.abs(sampled[k] - albedo) - (z * error + slack)
        if np.any(missed > slack):
            outcome.reasons.append(f"the sampler never reaches albedo {missed.max():.3g} of eval's "
                                   f"(where its pdf is 0)")
        elif np.any((albedo > slack) & (effective < MIN_EFFECTIVE)):
            outcome.unchecked_albedo = (f"the sampler reaches where eval is too rarely to estimate the albedo "
                                        f"({effective.min():.3g} effective samples of {count})")
        elif not np.all(np.isfinite(sampled[k])) or np.any(gap > 0):
            outcome.reasons.append(f"the sampled albedo {sampled[k].max():.5f} disagrees with the quadrature's "
                                   f"{albedo.max():.5f} (± {error.max():.2g})")
        if conserving and sum(outcome.test.reflectance) <= 1.0 and \
                albedo.max() > 1.0 + ALBEDO_DRIFT * max(1.0, albedo.max()) + ROUNDING:
            outcome.reasons.append(f"albedo {albedo.max():.5f} > 1 for a model that claims to conserve energy")
        if outcome.reasons:
            outcome.verdict = "fail"
    return outcomes
