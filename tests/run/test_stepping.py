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


@pytest.mark.parametrize("order", [1, 2])
def test_probe_control_exponent_follows_the_schemes_order(order):
    """Δt_new = Δt·0.9·(tol/e)^(1/(p+1)): an error of tol·(0.9/1.2)^(p+1) grows Δt by 1.2."""
    c = StepControl(0.0, 100.0, 1.0, adaptive=True, probe_tolerance=0.5, growth=2.0, dt_max=100.0)
    s = TimeStepper(c)
    s.propose()
    assert s.accept(10, 0.5 * (0.9 / 1.2) ** (order + 1), order)    # Newton's count does not matter
    assert s.propose()[1] == pytest.approx(1.2, rel=1e-12)
    assert not s.accept(2, 2.01 * 0.5, order)                        # e > 2·tol: redone, shorter
    assert s.propose()[1] == pytest.approx(1.2 * 0.9 * (1 / 2.01) ** (1 / (order + 1)), rel=1e-12)


def test_a_step_far_too_long_is_redone_once_with_the_estimates_factor():
    """e = 30·tol (BDF2): redone with 0.9·(1/30)^(1/3) ≈ 0.29 of Δt, not the failed-solve cutback
    0.5 (which would need a second redo); e = 1e6·tol: at most 5x shorter."""
    c = StepControl(0.0, 100.0, 10.0, adaptive=True, probe_tolerance=0.5, cutback=0.5, dt_max=100.0)
    s = TimeStepper(c)
    s.propose()
    assert not s.accept(2, 30 * 0.5, 2)
    assert s.propose()[1] == pytest.approx(10.0 * 0.9 * (1 / 30) ** (1 / 3), rel=1e-12)
    assert not s.accept(2, 1e6 * 0.5, 2)
    assert s.propose()[1] == pytest.approx(10.0 * 0.9 * (1 / 30) ** (1 / 3) * 0.2, rel=1e-12)


def test_with_both_estimates_the_stricter_sets_the_step_and_either_redoes_it():
    """error_probe with error_tolerance: the probe's factor (BDF2: cube root) and the fields' (square
    root) are both computed, the smaller is taken, and either over twice its tolerance redoes the step."""
    from dataclasses import replace
    c = StepControl(0.0, 100.0, 1.0, adaptive=True, probe_tolerance=0.5, error_tolerance=1e-3,
                    growth=2.0, dt_max=100.0)
    s = TimeStepper(c)
    s.propose()
    probe_12 = 0.5 * (0.9 / 1.2) ** 3                # alone, it would grow Δt by 1.2
    assert s.accept(2, probe_12, 2, 1e-3 * (0.9 / 1.1) ** 2)      # the fields allow 1.1
    assert s.propose()[1] == pytest.approx(1.1, rel=1e-12)
    assert not s.accept(2, 1e-9, 2, 2.01e-3)         # a quiet probe does not save a field over 2·tol
    assert s.propose()[1] == pytest.approx(1.1 * 0.9 * (1 / 2.01) ** 0.5, rel=1e-12)
    assert not s.accept(2, 2.01 * 0.5, 2, 1e-9)      # nor quiet fields a probe over 2·tol
    s = TimeStepper(c)
    s.propose()
    assert s.accept(2, probe_12, 2, 1e-9)            # quiet fields: the probe sets Δt
    assert s.propose()[1] == pytest.approx(1.2, rel=1e-12)
    s = TimeStepper(replace(c, error_tolerance=0.0))
    s.propose()
    assert s.accept(2, probe_12, 2, 1.0)             # without error_tolerance no field estimate counts
    assert s.propose()[1] == pytest.approx(1.2, rel=1e-12)


# Terzaghi's column, 40 s on 10 cells, probe control on p_bottom [Pa]
TERZAGHI = ["time.end=40", "geometry.cells_y=10", "output.every=0", "output.plot=false", "output.fields=[]"]
PROBE_CONTROL = ["time.adaptive=true", 'time.error_probe="p_bottom"']


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A time-converged reference: BDF2 with Δt = 1/16 s (its error ~0.003 Pa)."""
    from tests.helpers import SCENARIOS, run_inprocess
    _, probes = run_inprocess(SCENARIOS / "terzaghi_column.toml", tmp_path_factory.mktemp("ref") / "r",
                              [*TERZAGHI, "time.dt=0.0625", 'time.scheme="bdf2"'])
    return probes


@pytest.mark.parametrize("scheme, bound, most_steps", [("bdf2", 8, 60), ("backward_euler", 15, 120)])
def test_probe_controlled_run_lands_on_must_points_within_a_few_tolerances(tmp_path, reference, scheme,
                                                                          bound, most_steps):
    """The probe's error against the reference, at every accepted step, within bound x tol: the
    local errors add up (measured: BDF2 5x, backward Euler 12x); BDF2 with fewer steps."""
    import numpy as np
    from tests.helpers import SCENARIOS, run_inprocess
    tol = 0.1
    info, probes = run_inprocess(SCENARIOS / "terzaghi_column.toml", tmp_path / scheme,
                                 [*TERZAGHI, *PROBE_CONTROL, f"time.probe_tolerance={tol}", f'time.scheme="{scheme}"'])
    t = probes["time"]
    for m in (10.0, 15.0, 40.0):                   # the ramp's start and end, the end of the run
        assert m in t, m
    error = np.abs(probes["p_bottom"] - np.interp(t, reference["time"], reference["p_bottom"]))
    steps = info["statistics"]["steps"]
    print(f"\n{scheme}: {steps} steps, largest error {error.max():.3g} Pa = {error.max() / tol:.1f} x tol")
    assert error.max() < bound * tol
    assert 10 < steps < most_steps


def test_the_field_estimate_next_to_the_probe_shortens_steps_the_probe_alone_takes(tmp_path, reference):
    """error_probe with error_tolerance on the column: both are held, so the run takes more steps
    than with the probe alone (measured: 39 and 248), and its probe is no further from the reference."""
    import numpy as np
    from tests.helpers import SCENARIOS, run_inprocess
    base = [*TERZAGHI, *PROBE_CONTROL, "time.probe_tolerance=0.1", 'time.scheme="bdf2"']
    runs = {k: run_inprocess(SCENARIOS / "terzaghi_column.toml", tmp_path / k, sets)
            for k, sets in (("alone", base), ("both", [*base, "time.error_tolerance=1e-3"]))}
    steps = {k: info["statistics"]["steps"] for k, (info, _) in runs.items()}
    error = {k: np.abs(p["p_bottom"] - np.interp(p["time"], reference["time"], reference["p_bottom"])).max()
             for k, (_, p) in runs.items()}
    print(f"\nsteps {steps}, largest p_bottom error [Pa] {error}")
    assert steps["both"] > 2 * steps["alone"]
    assert error["both"] <= error["alone"]
    assert "  fields " in (tmp_path / "both" / "run.log").read_text()      # each step's field estimate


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


def test_an_adaptive_run_restarts_from_dt_where_a_load_starts_to_move():
    """Grown to dt_max over a hold, the step after the onset of a ramp is dt again, then grows."""
    c = StepControl(0.0, 100.0, 1.0, adaptive=True, probe_tolerance=0.5, growth=2.0, dt_max=16.0)
    s = TimeStepper(c, must_points=[50.0], onsets=[50.0])
    while s.t < 50.0 - 1e-9:
        s.propose()
        assert s.accept(1, 1e-9, 2)          # a quiet hold: the step grows to dt_max
    assert s.t == 50.0
    assert s.propose()[1] == 1.0
    s.accept(1, 1e-9, 2)
    assert s.propose()[1] == 2.0
    fixed = TimeStepper(StepControl(0.0, 100.0, 1.0), onsets=[50.0])   # not adaptive: no effect
    assert fixed.propose() == (1.0, 1.0)
    fields = TimeStepper(StepControl(0.0, 100.0, 1.0, adaptive=True, error_tolerance=0.1, growth=2.0,
                                     dt_max=16.0), must_points=[50.0], onsets=[50.0])
    while fields.t < 50.0 - 1e-9:
        fields.propose()
        fields.accept(1, 1e-9)
    assert fields.propose()[1] == 16.0       # the field estimate: no restart (it shortens by itself)
