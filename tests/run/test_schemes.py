"""Time schemes (poroframe.run.schemes): BDF2's weights, the combined previous level of the
state, Milne's error constants, the ``[time] scheme`` keys, and BDF2's exact resumption from a
checkpoint."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from poroframe.core.phase import StateQuantity
from poroframe.core.state import Provided, State
from poroframe.errors import PluginError, ScenarioError
from poroframe.run.schemes import BDF2, MAX_RATIO, BackwardEuler
from poroframe.run.stepping import ProbeError
from tests.helpers import SCENARIOS, read_probes, run_and_signal, run_cli


def method(scheme_class, dt, dt_prev):
    """(order, local-error constant, history) of one step, for a problem whose last step was dt_prev."""
    return scheme_class(SimpleNamespace(previous_dt=dt_prev), False, False)._method(dt)


def test_bdf2_weights_reduce_to_the_constant_step_formula_and_sum_to_one():
    order, constant, (dt_eff, a, b) = method(BDF2, 0.5, 0.5)
    assert order == 2
    assert (dt_eff, a, b) == pytest.approx((2 / 3 * 0.5, 4 / 3, -1 / 3), rel=1e-15)
    assert constant == pytest.approx(2 / 9 * 0.5**3, rel=1e-15)
    for w in (0.3, 1.0, 1.7, MAX_RATIO):
        _, _, (dt_eff, a, b) = method(BDF2, w * 2.0, 2.0)
        assert a + b == pytest.approx(1.0, abs=1e-14)
        # exact for a quadratic: (y(t+h) − a y(t) − b y(t−h1))/Δt_eff = y'(t+h), y = s², t = 0
        h, h1 = w * 2.0, 2.0
        assert (h**2 - b * h1**2) / dt_eff == pytest.approx(2 * h, rel=1e-12)


def test_bdf2_first_step_large_step_ratios_and_restarts_are_backward_euler():
    assert method(BDF2, 1.0, None) == (1, 0.5, (1.0, 1.0, 0.0))
    assert method(BDF2, 1.0, 1.0 / (MAX_RATIO * 1.01))[0] == 1
    assert method(BackwardEuler, 1.0, 0.5) == (1, 0.5, None)      # plain residual, as always
    scheme = BDF2(SimpleNamespace(previous_dt=1.0), False, False, restarts=[27.0, 5.0])
    assert scheme._method(1.0, restart=True)[0] == 1 and scheme._method(1.0)[0] == 2
    assert scheme._restarts_at(5.0) and scheme._restarts_at(27.0 + 1e-12)
    assert not scheme._restarts_at(6.0) and not scheme._restarts_at(28.0)


def test_restarts_are_where_a_curve_slope_jumps():
    from poroframe.core.load import Curve
    from poroframe.run.schemes import kinks
    curves = [Curve((0.0, 5.0), (0.0, 4000.0), "linear"), Curve((0.0, 5.0, 27.0, 27.0), (0, 0, 1, 2), "half_cosine"),
              Curve((3.0,), (1.0,), "step")]
    assert kinks(curves) == {0.0, 5.0, 27.0, 3.0}


def _quantities():
    square = StateQuantity("square", lambda s: s.field("x") ** 2, "-", "x²")
    return {"square": Provided(square, "p")}


def test_combined_previous_level_combines_quantities_not_fields():
    a, b = 1.5, -0.5
    internal = object()         # the same object at every level: returned as it is
    fields = {"x": 5.0, "eps": internal}
    state = State(fields=fields, previous_fields={"x": 2.0, "eps": internal}, quantities=_quantities(),
                  tests={}, measures=None, history=({"x": 1.0, "eps": internal}, (a, b)))
    assert state.previous.field("x") == a * 2.0 + b * 1.0
    assert state.previous.quantity("square") == a * 4.0 + b * 1.0      # not (a·2 + b·1)²
    assert state.previous.field("eps") is internal
    assert state.quantity("square") == 25.0
    with pytest.raises(PluginError, match="before the previous step"):
        state.previous.previous


def test_without_history_previous_is_the_previous_level():
    state = State(fields={"x": 5.0}, previous_fields={"x": 2.0}, quantities=_quantities(), tests={},
                  measures=None)
    assert state.previous.field("x") == 2.0 and state.previous.quantity("square") == 4.0


@pytest.mark.parametrize("scheme_class, power", [(BackwardEuler, 2), (BDF2, 3)])
def test_milne_estimate_is_the_exact_local_error_for_the_lowest_polynomial_it_cannot_integrate(
        scheme_class, power):
    """y' = f(t) with y = t^power (the scheme's leading error term only), variable steps: the
    estimate from exact past values equals the true local error of the step."""
    times = [0.3, 0.7, 1.6, 2.1, 3.0]      # step ratios ≤ MAX_RATIO from the third step on
    y = lambda t: t**power
    dy = lambda t: power * t ** (power - 1)
    for n in range(2, len(times) - 1):
        h, h1 = times[n + 1] - times[n], times[n] - times[n - 1]
        order, constant, history = method(scheme_class, h, h1)
        dt_eff, a, b = history if history is not None else (h, 1.0, 0.0)
        solved = a * y(times[n]) + b * y(times[n - 1]) + dt_eff * dy(times[n + 1])
        value = iter([y(t) for t in times[: n + 1]] + [solved])
        probe = ProbeError(lambda t: next(value))
        for t in times[: n + 1]:
            probe.start(t)
        estimate = probe.estimate(times[n + 1], order, constant)
        assert estimate == pytest.approx(abs(solved - y(times[n + 1])), rel=1e-9)


def test_probe_error_waits_for_history_and_reference_and_survives_a_checkpoint():
    values = iter([2.0, 2.0, 4.0, 4.0, 4.4])
    probe = ProbeError(lambda t: next(values), relative_to_time=1.0)
    probe.start(0.0)
    assert probe.estimate(1.0, 1, 0.5) is None         # no reference value yet (t_ref = 1 s)
    probe.accept()
    assert probe.estimate(2.0, 2, 0.1) is None         # BDF2 needs three accepted values
    probe.accept()
    copy = ProbeError(lambda t: 4.4, relative_to_time=1.0)
    copy.restore(json.loads(json.dumps(probe.state())))
    e = probe.estimate(3.0, 1, 0.5)
    # linear extrapolation 2 + 2·(4 − 2)/1 ... from (1, 2), (2, 4): 6; C/(C − C*) = 0.5/(0.5 + 1) = 1/3
    assert e == pytest.approx(100 * abs(4.0 - 6.0) / 3 / 2.0)    # in % of the reference value 2
    assert copy.estimate(3.0, 1, 0.5) == pytest.approx(100 * abs(4.4 - 6.0) / 3 / 2.0)


@pytest.mark.parametrize("sets, where, message", [
    (['time.scheme="bdf3"'], "time.scheme", "one of 'backward_euler', 'bdf2'"),
    (['time.error_probe="p_bottom"', "time.probe_tolerance=0.1"], "time.error_probe", "time.adaptive = true"),
    (["time.adaptive=true", 'time.error_probe="p_bottom"'], "time.probe_tolerance", "probe_tolerance > 0"),
    (["time.adaptive=true", "time.probe_tolerance=0.1"], "time.probe_tolerance", "needs time.error_probe"),
    (["time.adaptive=true", 'time.error_probe="p_botom"', "time.probe_tolerance=0.1"], "time.error_probe",
     "did you mean 'p_bottom'"),
])
def test_bad_scheme_keys_are_named(sets, where, message):
    from poroframe.core import scenario as sc
    from poroframe.core.plugin import load_registry

    with pytest.raises(ScenarioError) as e:
        sc.load(SCENARIOS / "terzaghi_column.toml", load_registry(), sets)
    assert message in str(e.value) and where in str(e.value)


def test_an_accumulated_probe_cannot_control_the_error():
    from poroframe.core import scenario as sc
    from poroframe.core.plugin import load_registry

    sets = ["time.adaptive=true", 'time.error_probe="hypoxia_dose"', "time.probe_tolerance=1"]
    with pytest.raises(ScenarioError, match="accumulated"):
        sc.load(SCENARIOS / "oxygen_phalanx.toml", load_registry(), sets)
    assert sc.load(SCENARIOS / "oxygen_phalanx.toml", load_registry(),
                   ["time.adaptive=true", 'time.error_probe="ldf_pct"', "time.probe_tolerance=1",
                    'time.scheme="bdf2"']).time["scheme"] == "bdf2"


# BDF2 with probe error control on the nonlinear column (arctan porosity, updated mesh): 40 s,
# a checkpoint every 10 steps
RESUMABLE = ["run", SCENARIOS / "column_monophasic.toml", "--quiet", "--set", "time.end=40",
             "--set", 'time.scheme="bdf2"', "--set", "time.adaptive=true", "--set", 'time.error_probe="p_b_bottom"',
             "--set", "time.probe_tolerance=0.05", "--set", "checkpoint.every_steps=10", "--set", "output.every=0",
             "--set", "output.plot=false", "--set", "geometry.cells_y=10"]


def test_bdf2_with_probe_control_resumes_exactly_from_a_checkpoint(tmp_path):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    r = run_cli([*RESUMABLE, "--out", whole])
    assert r.returncode == 0, r.stderr[-3000:]
    steps = json.loads((whole / "run.json").read_text())["statistics"]["steps"]
    assert 30 < steps < 200                     # adaptive: not the 80 steps of dt = 0.5 s
    rc, err = run_and_signal([*RESUMABLE, "--out", cut], cut, 25)
    assert rc != 0, "the run finished before it was killed"
    r = run_cli(["run", "--resume", cut, "--quiet"])
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads((cut / "run.json").read_text())["segments"][-1]["from_step"] == 20
    a, b = read_probes(whole), read_probes(cut)
    np.testing.assert_array_equal(a["time"], b["time"])        # the same steps, to the last bit
    for name in a:
        scale = max(np.nanmax(np.abs(a[name])), 1e-300)
        np.testing.assert_allclose(b[name], a[name], rtol=1e-10, atol=1e-10 * scale, err_msg=name)
    assert not math.isclose(a["time"][1] - a["time"][0], a["time"][-1] - a["time"][-2])


@pytest.mark.parametrize("reject_at", [1, 4])      # the first step (backward Euler), a BDF2 step
def test_a_rejected_step_leaves_no_trace_in_the_state_or_the_mesh(reject_at):
    """BDF2 on an updated geometry with the fixed point: a step tried 4 times too long and rejected,
    then redone, ends where the step taken at once does (to round-off). So the rejected steps of a
    probe-controlled run (129-444 on the phalanx's L3 at tolerance / 64) are not an error of their own
    (findings, twenty-fifth try)."""
    from mpi4py import MPI
    from poroframe.core import scenario as sc
    from poroframe.core.model import prepare
    from poroframe.core.plugin import load_registry
    from poroframe.fem.problem import Problem
    from poroframe.run import petsc_options

    def final_state(reject_at: int | None):
        registry = load_registry()
        s = sc.load(SCENARIOS / "column_monophasic.toml", registry, [
            "geometry.cells_y=4", 'curves.load.points=[[0.0, 0.0], [4.0, 1500.0]]', 'curves.load.interpolation="linear"',
            'solver.preset="direct"', 'geometry.motion="updated"', "solver.geometry_iterations=10",
            'time.scheme="bdf2"', "solver.rtol=1e-12", "solver.stol=0"])
        geometry = registry.geometries["column"].build(MPI.COMM_WORLD, s.geometry.parameters)
        problem = Problem(prepare(s, registry), geometry, petsc_options(s))
        scheme, t = BDF2(problem, True, False), 0.0
        for step in range(1, 5):
            if step == reject_at:
                scheme.advance(step, t + 2.0, 2.0)
                scheme.reject()
            t += 0.5
            scheme.advance(step, t, 0.5)
            scheme.accept()
        out = problem.w_prev.x.array.copy(), geometry.mesh.geometry.x.copy()
        problem.destroy()
        return out

    (w, x), (w_r, x_r) = final_state(None), final_state(reject_at)
    assert np.max(np.abs(w_r - w)) <= 1e-12 * np.max(np.abs(w))
    assert np.max(np.abs(x_r - x)) <= 1e-12 * np.max(np.abs(x))
    assert np.max(np.abs(w)) > 0
