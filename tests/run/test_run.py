"""Pieces of the time loop that need no mesh: accumulated and relative probes."""

from types import SimpleNamespace

import pytest

from poroframe.run import Accumulate, Relative


def spec(accumulate=False, relative_to_time=-1.0, name="p"):
    return SimpleNamespace(accumulate=accumulate, relative_to_time=relative_to_time, name=name)


def test_accumulated_probes_are_time_integrals_and_resume():
    acc = Accumulate([spec(True), spec(False)])
    assert acc(0.0, [5.0, 7.0]) == [0.0, 7.0]          # the start: nothing accumulated yet
    assert acc(0.5, [2.0, 1.0]) == [1.0, 1.0]
    assert acc(0.25, [4.0, 3.0]) == [2.0, 3.0]
    again = Accumulate([spec(True), spec(False)])
    again.restore(acc.state())
    assert again(1.0, [1.0, 0.0]) == acc(1.0, [1.0, 0.0]) == [3.0, 0.0]


def test_relative_probes_are_blank_before_their_reference_time():
    rel = Relative([spec(relative_to_time=5.0)])
    assert rel(1.0, [3.0]) == [None]
    assert rel(5.0, [4.0]) == [100.0]
    assert rel(6.0, [2.0]) == [pytest.approx(50.0)]
    with pytest.raises(Exception, match=r"\[probes.p\]: value 0"):
        Relative([spec(relative_to_time=0.0)])(0.0, [0.0])
