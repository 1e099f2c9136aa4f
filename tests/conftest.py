import os

import pytest

# the `lab` fixture of the reusable harness (as a user's tests would take it)
pytest_plugins = ["mitsuba_phong.testing"]


@pytest.fixture(scope="session")
def variant():
    """The variant under test ($MITSUBA_PHONG_VARIANT, default llvm_ad_rgb),
    set and with the plugins registered."""
    import mitsuba_phong

    mi = mitsuba_phong.init()
    return mi.variant()


@pytest.fixture(scope="session")
def mi(variant):
    import mitsuba

    mitsuba.set_variant(variant)
    return mitsuba


def pytest_report_header(config):
    """Which code drjit generates: the host's, or $MITSUBA_PHONG_LLVM_TARGET's."""
    return f"LLVM target: {os.environ.get('MITSUBA_PHONG_LLVM_TARGET') or 'this CPU'}"
