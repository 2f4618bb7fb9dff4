"""Time-step control (poroframe.run.stepping): fixed steps, must-points, growth, cut-back, error."""

import pytest

from poroframe.run.stepping import StepControl, TimeStepper


def drive(stepper, newton=2, error=None, fail_at=()):
    """Step to the end; fail (reject) the proposals whose time is in ``fail_at`` once each."""
    times, failed = [], set()
    while not stepper.done:
        t, dt = stepper.propose()
        key = round(t, 9)
        if key in fail_at and key not in failed:
            failed.add(key)
            assert stepper.reject()
            continue
        if stepper.accept(newton, error(t, dt) if error else None):
            times.append((t, dt))
    return times


def test_fixed_steps_are_the_reference_grid():
    s = TimeStepper(StepControl(0.0, 10.0, 3.0), must_points=[4.0])
    times = drive(s)
    assert [t for t, _ in times] == [3.0, 6.0, 9.0, 10.0]     # must-points ignored, end clipped
    assert s.expected_steps == 4


def test_fixed_steps_cannot_be_cut_back():
    s = TimeStepper(StepControl(0.0, 1.0, 0.5))
    s.propose()
    assert s.reject() is False


def test_adaptive_lands_on_every_must_point_without_slivers():
    c = StepControl(0.0, 100.0, 1.0, adaptive=True, dt_max=7.0, growth=2.0)
    must = [5.0, 27.0, 27.5, 85.0]
    times = drive(TimeStepper(c, must))
    ts = [t for t, _ in times]
    for m in must + [100.0]:
        assert m in ts, m
    dts = [dt for _, dt in times]
    assert max(dts) <= 7.0 + 1e-12
    # no step shorter than a fifth of its predecessor unless a must-point is that close
    for (t0, d0), (t1, d1) in zip(times, times[1:]):
        if d1 < 0.2 * d0:
            assert any(abs(t1 - m) < 1e-12 for m in must), (t1, d1, d0)
    assert abs(sum(dts) - 100.0) < 1e-9


def test_adaptive_grows_only_after_easy_steps():
    c = StepControl(0.0, 50.0, 1.0, adaptive=True, growth=1.5, easy_newton=3)
    hard = drive(TimeStepper(c), newton=5)
    assert all(abs(dt - 1.0) < 1e-12 for _, dt in hard[:-2])
    easy = drive(TimeStepper(c), newton=2)
    assert len(easy) < len(hard) / 3


def test_cut_back_after_failure_and_stop_at_dt_min():
    c = StepControl(0.0, 10.0, 1.0, adaptive=True, dt_min=0.25, cutback=0.5, easy_newton=1)
    s = TimeStepper(c)
    times = drive(s, fail_at={1.0})
    assert times[0] == (0.5, 0.5) and s.rejected == 1
    s = TimeStepper(c)
    t, dt = s.propose()
    assert s.reject() and s.propose()[1] == 0.5
    assert s.reject() and s.propose()[1] == 0.25
    assert s.reject() is False                     # at dt_min: the run must stop


def test_error_control_rejects_and_shrinks_then_grows():
    c = StepControl(0.0, 20.0, 1.0, adaptive=True, error_tolerance=1e-2, growth=2.0, cutback=0.2,
                    dt_max=20.0)

    def error(t, dt):        # a local error ~ dt², large while t < 5
        return (0.1 if t < 5 else 1e-4) * dt ** 2

    s = TimeStepper(c)
    times = drive(s, error=error)
    assert s.rejected >= 1
    early = [dt for t, dt in times if t < 5]
    late = [dt for t, dt in times if t > 8]
    assert max(early) <= 0.5
    assert max(late) > 2.0
    for t, dt in times:
        assert error(t, dt) <= 2 * 1e-2 + 1e-15


@pytest.mark.parametrize("key, value, message", [
    ("dt_min", 2.0, "dt_min (2 s) is larger than dt_max (1 s)"),
    ("growth", 0.5, "growth"),
    ("predictor", "quadratic", "one of 'previous', 'linear'"),
])
def test_bad_time_keys_are_named(key, value, message):
    from poroframe.core import scenario as sc
    from poroframe.errors import ScenarioError
    from poroframe.core.plugin import load_registry
    from tests.helpers import SCENARIOS

    registry = load_registry()
    sets = ["time.adaptive=true", "time.dt_max=1.0", f"time.{key}={value!r}".replace("'", '"')]
    with pytest.raises(ScenarioError) as e:
        sc.load(SCENARIOS / "terzaghi_column.toml", registry, sets)
    assert message in str(e.value) and f"time.{key}" in str(e.value)
