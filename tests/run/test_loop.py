"""The time loop (poroframe.run.loop) with a stand-in scheme and observers: the order in which
observers hear of steps, redone steps, failures, and the state a checkpoint keeps."""

from pathlib import Path
from types import SimpleNamespace

import pytest

from poroframe.errors import SolveError
from poroframe.run.fields import Snapshots
from poroframe.run.loop import Observer, TimeLoop
from poroframe.run.probes import REDUCTIONS
from poroframe.run.schemes import Solved
from poroframe.run.stepping import StepControl, TimeStepper


class Problem:
    def __init__(self):
        self.times = []

    def set_time(self, t, dt):
        self.times.append((t, dt))


class Scheme:
    """Fails the solves listed in ``fail`` (by step attempt), with the errors of ``errors``."""

    def __init__(self, events, fail=(), errors=None, retry=True):
        self.events, self.fail, self.errors, self.attempts = events, set(fail), errors or {}, 0
        self.retry = retry

    def advance(self, step, t, dt):
        self.attempts += 1
        self.events.append(("advance", step, t))
        if self.attempts in self.fail:
            raise SolveError(f"step {step}, t = {t:g} s: Newton did not converge", retry=self.retry)
        return Solved(SimpleNamespace(iterations=2), self.errors.get(self.attempts))

    def accept(self):
        self.events.append(("scheme.accept",))

    def reject(self):
        self.events.append(("scheme.reject",))


class Recorder(Observer):
    name = "recorder"

    def __init__(self, events):
        self.events, self.accepted = events, 0

    def on_start(self, start):
        self.events.append(("start", start.t, start.step, start.resumed))

    def on_reject(self, step):
        self.events.append(("reject", step.step, step.result is None))

    def before_accept(self, step):
        self.events.append(("before", step.step))

    def on_accept(self, step):
        self.accepted += 1
        self.events.append(("accept", step.step, step.t, step.done))

    def on_failure(self):
        self.events.append(("failure",))

    def state(self):
        return {"accepted": self.accepted}

    def restore(self, state):
        self.accepted = state["accepted"]


def loop(control, **scheme):
    events = []
    return TimeLoop(Problem(), Scheme(events, **scheme), TimeStepper(control), [Recorder(events)]), events


def test_observers_hear_of_each_step_around_its_acceptance():
    lp, events = loop(StepControl(0.0, 2.0, 1.0))
    lp.start()
    lp.run()
    assert lp.problem.times == [(0.0, 1.0)]
    assert events == [("start", 0.0, 0, None),
                      ("advance", 1, 1.0), ("before", 1), ("scheme.accept",), ("accept", 1, 1.0, False),
                      ("advance", 2, 2.0), ("before", 2), ("scheme.accept",), ("accept", 2, 2.0, True)]


def test_a_failed_solve_is_redone_with_a_shorter_step_then_reported_when_it_cannot_be():
    adaptive = StepControl(0.0, 1.0, 0.5, adaptive=True, dt_min=0.25)
    lp, events = loop(adaptive, fail={1})
    lp.start()
    lp.run()
    assert events[1:4] == [("advance", 1, 0.5), ("reject", 1, True), ("scheme.reject",)]
    assert events[4] == ("advance", 1, 0.25) and lp.stepper.rejected == 1
    lp, events = loop(StepControl(0.0, 2.0, 1.0), fail={2})
    lp.start()
    with pytest.raises(SolveError):
        lp.run()
    assert events[-2:] == [("advance", 2, 2.0), ("failure",)]


def test_a_failure_a_shorter_step_cannot_cure_stops_the_run_at_once():
    lp, events = loop(StepControl(0.0, 1.0, 0.5, adaptive=True, dt_min=0.01), fail={1}, retry=False)
    lp.start()
    with pytest.raises(SolveError) as failure:
        lp.run()
    assert not failure.value.retry and lp.stepper.rejected == 0
    assert events[1:] == [("advance", 1, 0.5), ("failure",)]


def test_a_step_over_its_error_tolerance_is_redone():
    control = StepControl(0.0, 1.0, 0.5, adaptive=True, error_tolerance=1e-3)
    lp, events = loop(control, errors={1: 1.0})
    lp.start()
    lp.run()
    assert events[1:4] == [("advance", 1, 0.5), ("reject", 1, False), ("scheme.reject",)]
    assert lp.stepper.rejected == 1 and lp.stepper.done


def test_the_state_of_the_loop_and_its_observers_resumes():
    lp, _ = loop(StepControl(0.0, 3.0, 1.0))
    lp.start()
    lp.step()
    state = lp.state()
    assert state["time"] == 1.0 and state["stepper"]["step"] == 1
    assert state["observers"] == {"recorder": {"accepted": 1}}
    again, events = loop(StepControl(0.0, 3.0, 1.0))
    found = SimpleNamespace(manifest=dict(state, problem={}), path=Path("checkpoint"))
    again.problem.load = lambda read, scalars: None
    again.resume(found)
    assert again.observers[0].accepted == 1 and again.stepper.step == 1
    assert again.problem.times == [(1.0, 1.0)] and events[0] == ("start", 1.0, 1, found)
    again.run()
    assert again.observers[0].accepted == 3 and again.stepper.t == 3.0


def test_snapshot_times_are_reached_once_each():
    s = Snapshots([1.0, 2.0, 2.5, 5.0], t=1.0)       # a resumed run: 1.0 is behind it
    assert [s.reached(t) for t in (1.5, 2.0, 3.0, 4.0, 5.0, 6.0)] == [False, True, True, False, True, False]


def test_every_probe_reduction_of_the_scenario_has_a_compiler():
    from poroframe.core import scenario

    reduce = next(p for p in scenario.PROBE if p.name == "reduce")
    assert set(REDUCTIONS) == {*reduce.choices, "curve"}
