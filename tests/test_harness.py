"""check_model over a model's declared space (issue 26): deliberately wrong
models, one per class of defect, each fail with the check and the place
named; the shipped models pass at every setting drawn (test_models test07;
the exhaustive sweep below, under -m slow)."""

import os
import subprocess
import sys

import drjit as dr
import pytest

from mitsuba_phong.models import MODELS


def wrong_models():
    """(class, pinned options, the failure's pattern): each survives the
    harness of today's main (defaults, one parameter at a time)."""
    from mitsuba_phong.models import ShadingModel
    from mitsuba_phong.models.course_phong import CoursePhong
    from mitsuba_phong.models.ward import Ward, WardLobe

    class HighAwayFromDefault(CoursePhong):  # pdf 0.5% above the sampler's density where s != 16
        def pdf(self, wi, wo, p, diffuse, specular):
            return super().pdf(wi, wo, p, diffuse, specular) * dr.select(p.shininess == 16.0, 1.0, 1.005)

    class HighCosine(CoursePhong):  # cosine-only sampling, pdf 0.5% high
        def pdf(self, wi, wo, p, diffuse, specular):
            return 1.005 * super().pdf(wi, wo, p, diffuse, specular)

    class HighWard(Ward):
        def pdf(self, wi, wo, p, diffuse, specular):
            return 1.005 * super().pdf(wi, wo, p, diffuse, specular)

    class NegativeBand(ShadingModel):  # below 0 only for eyes at 72.5°–73°
        def diffuse(self, wi, wo, p):
            band = (wi.z > 0.2924) & (wi.z < 0.3007)
            return p.diffuse_reflectance * dr.inv_pi * wo.z * dr.select(band, -0.1, 1.0)

    class NegativeInside(ShadingModel):  # below 0 only for k in (0.61, 0.64)
        parameters = {"k": 0.5}
        bounds = {"k": (0.0, 1.0)}

        def diffuse(self, wi, wo, p):
            return p.diffuse_reflectance * dr.inv_pi * wo.z * dr.select((p.k > 0.61) & (p.k < 0.64), -1.0, p.k)

    class FalselyConserving(CoursePhong):  # unnormalized Blinn-Phong: 1.5–2.07 at s = 0
        def __init__(self, **options):
            super().__init__(**options)
            self.energy_conserving = True

    class UnboundedWard(Ward):  # the shipped ward before issue 26: 1/(4π α² cos θ) at grazing
        class Lobe(WardLobe):
            def value(self, wi, wo, ax, ay):
                h, hz2, ratio = self.half(wi, wo)
                return (ratio * dr.exp(-self.exponent(h, hz2, ax, ay))) * (wo.z / hz2) * dr.inv_pi / (ax * ay)

        lobe = Lobe()

    class UndeclaredJump(CoursePhong):  # the jump at s = 0 not declared
        discontinuities = {}

    class WorldApart(CoursePhong):  # its world-space highlight (what course runs) 0.1% off its local one
        def specular_world(self, d, p):
            return 1.001 * super().specular_world(d, p)

    high_message = "sampling: the pdf integrates to 1.00[2-9]"
    return [
        (HighAwayFromDefault, {"normalization": "course", "sampling": "mixture", "lobe": "phong"},
         "sampling: the pdf integrates to 1.00[1-9].* at shininess = (?!16,)"),
        (HighCosine, {"sampling": "cosine", "lobe": "phong", "normalization": "course"}, high_message),
        (HighAwayFromDefault, {"normalization": "energy", "lobe": "phong", "sampling": "mixture"},
         "sampling: the pdf integrates to 1.00[1-9]"),
        (HighWard, {}, "sampling: the pdf integrates to 1.00[1-9]"),
        (NegativeBand, {}, "stability: eval is negative .* wi = \\(.*, 0.29\\d*\\)"),
        (NegativeInside, {}, "stability: eval is negative .* k = 0.6[1-4]"),
        (FalselyConserving, {"lobe": "blinn_phong", "normalization": "course", "sampling": "mixture"},
         "energy: albedo (1.[5-9]|2.0)\\d* > 1 for a model that claims to conserve energy"),
        (UnboundedWard, {}, "stability: eval exceeds 1e\\+06"),
        (UndeclaredJump, {"normalization": "course", "lobe": "phong", "sampling": "mixture"},
         "gradient: d/d shininess .* at shininess = 0"),
        (WorldApart, {"normalization": "course", "lobe": "phong", "sampling": "mixture"},
         "world space: value_world is .* where eval in the local frame is"),
    ]


@pytest.mark.parametrize("index", range(10), ids=["pdf high at s != 16", "pdf high, cosine sampling",
                                                "pdf high, energy normalization", "ward's pdf high",
                                                "negative in a band of eyes", "negative inside k's bounds",
                                                "false conservation claim at s = 0", "ward unbounded at grazing",
                                                "undeclared jump at s = 0", "world space apart"])
def test01_wrong_models_fail_naming_where(lab, index, tmp_path, monkeypatch):
    from mitsuba_phong import testing

    monkeypatch.chdir(tmp_path)
    cls, options, message = wrong_models()[index]
    with pytest.raises(AssertionError, match=f"^check_model\\({cls.__name__}\\): {message}"):
        testing.check_model(cls, **options)
    assert list(tmp_path.iterdir()) == []


def test02_report_states_budget_and_verdicts(lab):
    """Each check's line gives its budget (counts, significance, the survival
    chance) and its verdict; course_phong's jump is not compared at its jump, and says so."""
    from mitsuba_phong import testing

    report = testing.check_model("course_phong", "quick", None, normalization="energy", lobe="phong")
    checks = dict((check, (plan, verdict)) for check, plan, verdict in report.lines)
    assert list(checks) == list(report) == ["sampling", "energy", "reciprocity", "stability", "world space",
                                            "terminator", "turned away", "gradient"]
    assert "significance 0.01 over all" in checks["sampling"][0] and "survives" in checks["sampling"][0]
    assert "e^(−65536·f)" in checks["stability"][0]
    assert "not compared at the declared discontinuities shininess = 0" in checks["gradient"][1]
    text = report.text()
    assert text.startswith("check_model('course_phong'):\n  sampling: pass")
    assert any("shininess = 0: the model declares a discontinuity" in u for u in report.unchecked)


def test03_check_model_without_init(tmp_path):
    """check_model from a fresh interpreter, no init() first."""
    code = ("from mitsuba_phong import testing\n"
            "print(testing.check_model('oren_nayar').text().splitlines()[1].split(':')[1])\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().startswith("pass")


MODEL_FILE = '''
import drjit as dr
from mitsuba_phong.models import ShadingModel, register_model


class Half(ShadingModel):
    energy_conserving = True

    def diffuse(self, wi, wo, p):
        return {factor} * p.diffuse_reflectance * dr.inv_pi * wo.z


register_model("half_lambert", Half)
'''


@pytest.mark.parametrize("factor, code", [(0.5, 0), (1.5, 1)], ids=["right", "brightens"])
def test04_the_check_command(tmp_path, factor, code):
    """mitsuba-phong check FILE.py [MODEL]: each check, its budget and its
    verdict; exit status 0 when all pass, 1 when one fails."""
    path = tmp_path / "half.py"
    path.write_text(MODEL_FILE.format(factor=factor))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [os.getcwd(), os.environ.get("PYTHONPATH")])))
    result = subprocess.run([sys.executable, "-m", "mitsuba_phong", "check", str(path), "half_lambert"],
                            capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert result.returncode == code, (result.stdout, result.stderr)
    if code == 0:
        assert "sampling: pass" in result.stdout and "significance 0.01" in result.stdout
        assert "gradient: pass" in result.stdout
    else:
        assert "energy" in result.stdout + result.stderr and "claims to conserve energy" in result.stderr


SHIPPED = ["course_phong", "toon", "oren_nayar", "ward", "cool_warm"]


@pytest.mark.slow
@pytest.mark.parametrize("model", SHIPPED)
def test05_exhaustive_sweep(lab, model):
    """Every option combination, more settings, incidences and samples."""
    from mitsuba_phong import testing

    report = testing.check_model(model, "full")
    assert not [u for u in report.unchecked if u.startswith("sampling")], report.unchecked
    assert set(SHIPPED) <= set(MODELS)
