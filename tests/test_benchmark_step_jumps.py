"""benchmarks.step_jumps: the jump statistic of a probe after a long step."""

import numpy as np

from benchmarks.step_jumps import curve_points, jumps, summary


def series(jump: float):
    """y = 2 t sampled with steps 1, 1, 1, 0.1, 1, 1, 0.1 (from t = 200 s), plus ``jump`` at each short step."""
    t = np.cumsum([200.0, 1, 1, 1, 0.1, 1, 1, 0.1])
    y = 2.0 * t
    for i in (4, 7):
        y[i:] += jump
    return t, y


def test_a_smooth_probe_follows_its_trend_and_a_jump_does_not():
    smooth = summary(jumps(*series(0.0)))
    assert smooth["pairs"] == 2 and abs(smooth["of_trend"] - 1.0) < 1e-9 and abs(smooth["dt_ratio"] - 0.1) < 1e-12
    jumped = summary(jumps(*series(0.8)))
    assert abs(jumped["of_trend"] - (0.2 + 0.8) / 0.2) < 1e-9       # (trend + jump) / trend = 5


def test_steps_ending_on_a_curve_point_and_early_steps_are_left_out(tmp_path):
    t, y = series(0.8)
    (tmp_path / "scenario.toml").write_text('[curves.load]\npoints = [[0.0, 0.0], [%r, 1.0]]\n' % float(t[3]))
    kinks = curve_points(tmp_path / "scenario.toml")
    assert list(kinks) == [0.0, t[3]]
    assert summary(jumps(t, y, kinks=kinks))["pairs"] == 1
    assert summary(jumps(t, y, after=t[-2]))["pairs"] == 0
    assert curve_points(tmp_path / "missing.toml").size == 0
