"""Time curves (poroframe.core.load)."""

import math

import pytest

from poroframe.core.load import Curve, Value


def test_linear_ramp_and_hold():
    c = Curve((0.0, 10.0, 15.0), (0.0, 0.0, 200.0))
    assert c(-1) == 0 and c(10) == 0 and c(12.5) == pytest.approx(100) and c(15) == 200 and c(1e6) == 200


def test_half_cosine_ramp_matches_the_formula():
    c = Curve((10.0, 15.0), (0.0, 200.0), "half_cosine")
    for t in (10.0, 11.3, 12.5, 14.9, 15.0):
        assert c(t) == pytest.approx(200 * 0.5 * (1 - math.cos(math.pi * (t - 10) / 5)))


def test_half_cosine_between_two_nonzero_levels():
    c = Curve((0.0, 2.0), (100.0, 40.0), "half_cosine")
    assert c(1.0) == pytest.approx(70.0)


def test_step_and_jump():
    s = Curve((0.0, 10.0), (0.0, 200.0), "step")
    assert s(9.999) == 0 and s(10.0) == 200
    jump = Curve((0.0, 10.0, 10.0, 20.0), (0.0, 0.0, 5.0, 5.0))
    assert jump(9.99) == 0 and jump(10.0) == 5.0


def test_value_scales_and_breakpoints():
    v = Value(Curve((0.0, 1.0), (0.0, 2.0)), scale=-3.0)
    assert v(0.5) == pytest.approx(-3.0)
    assert Curve((0.0, 5.0, 5.0, 7.0), (0, 1, 2, 2)).breakpoints == (0.0, 5.0, 7.0)


def test_onsets_are_where_a_curve_leaves_a_constant_stretch():
    """The LDF protocol's shape: rest, ramp up, hold, ramp down, rest, ramp up."""
    protocol = Curve((0.0, 5.0, 27.0, 85.0, 109.0, 172.0, 192.0), (0, 0, 15800, 15800, 0, 0, 15800),
                     "half_cosine")
    assert protocol.onsets == (5.0, 85.0, 172.0)
    assert Curve((0.0, 5.0), (0.0, 4000.0)).onsets == (0.0,)     # held before its first point
    assert Curve((0.0, 1.0, 2.0), (0.0, 1.0, 2.0)).onsets == (0.0,)   # a ramp that keeps ramping
    assert Curve.constant(3.0).onsets == ()
    assert Curve((0.0, 5.0, 5.0), (1.0, 1.0, 2.0), "step").onsets == ()   # a jump is no ramp
