"""The lab's checks as functions, for tests of the plugins and of users'
models: single checks (:mod:`.checks`, :mod:`.gradients`) and the whole
harness on a shading model over its declared space (:func:`check_model`,
:mod:`.space`, :mod:`.sampling`, :mod:`.sweeps`, :mod:`.budget`). A pytest fixture ``lab``
comes with ``pytest_plugins = ["mitsuba_phong.testing"]``."""

from .checks import (
    PAIR_COUNT,
    RECIPROCITY_RTOL,
    Z,
    check_closed_form,
    check_energy,
    check_reciprocity,
    check_sampling,
    check_stability,
    check_terminator,
    check_turned_away,
    directional_albedo,
    radiance_samples,
)
from .gradients import GRADIENT_ATOL, GRADIENT_RTOL, GRADIENT_STEP, check_gradients
from .harness import Report, check_file, check_model

__all__ = ["GRADIENT_ATOL", "GRADIENT_RTOL", "GRADIENT_STEP", "PAIR_COUNT", "RECIPROCITY_RTOL", "Z", "Report",
           "check_closed_form", "check_file", "check_energy", "check_gradients", "check_model", "check_reciprocity",
           "check_sampling", "check_stability", "check_terminator", "check_turned_away", "directional_albedo",
           "radiance_samples"]

try:  # a pytest fixture for users' tests: `pytest_plugins = ["mitsuba_phong.testing"]`
    import pytest

    @pytest.fixture(scope="session")
    def lab():
        """The mitsuba module, with the variant set and the plugins registered."""
        import mitsuba_phong

        return mitsuba_phong.init()
except ImportError:  # pytest is only needed to test
    pass
