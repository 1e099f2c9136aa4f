"""Inverse rendering through the course integrator (examples/inverse_rendering.py)."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).parent.parent / "examples"))


def test01_recovers_shininess_and_colour(mi):
    """From s = 2 and grey, 150 Adam steps at 32² get within 10% of s = 40 and
    0.02 of the colour; the loss falls 50× (to the noise of 4-spp renders
    against a 64-spp target)."""
    import inverse_rendering as example

    losses, shininess, colour = example.recover(res=32, iterations=150)
    assert abs(shininess - example.TRUTH["shininess"]) < 0.1 * example.TRUTH["shininess"], shininess
    assert all(abs(a - b) < 0.02 for a, b in zip(colour, example.TRUTH["colour"])), colour
    assert losses[-1] < losses[0] / 50
