"""The time loop: asks the time-stepping scheme for each step's state, lets the step-size
control accept or reject it, and tells the observers (outputs, statistics, checkpoints)."""

from __future__ import annotations

import logging
import time as _time
from dataclasses import dataclass
from typing import Any, Callable, Protocol

from poroframe.errors import SolveError
from poroframe.run import checkpoint
from poroframe.run.stepping import TimeStepper

log = logging.getLogger("poroframe")


@dataclass(frozen=True)
class Start:
    """Where the loop starts: time t [s] and accepted steps so far; ``resumed`` the checkpoint
    it continues from (None: a fresh start) and ``read_s`` the seconds spent reading it;
    ``state`` returns the loop's state as a checkpoint keeps it (see :meth:`TimeLoop.state`)."""

    t: float
    step: int
    resumed: checkpoint.Found | None
    read_s: float
    state: Callable[[], dict]


@dataclass(frozen=True)
class StepInfo:
    """One attempted step: its end time t [s], Δt [s] and number; the Newton result (None when
    the solve failed) and the error estimate (None if not adaptive or on the first step); the
    control's count of redone steps so far and whether the run has reached its end; the field
    estimate held next to a probe's (None without both)."""

    t: float
    dt: float
    step: int
    result: Any
    error: float | None
    rejected: int
    done: bool
    field_error: float | None = None


class Observer(Protocol):
    """What the loop tells those that watch it. Subclass it to get no-op defaults; ``name`` is
    the key of the observer's :meth:`state` in a checkpoint."""

    name: str

    def on_start(self, start: Start) -> None:
        """The loop starts (the initial state is set, or restored from a checkpoint)."""

    def on_reject(self, step: StepInfo) -> None:
        """A step was solved but rejected by its error estimate, or its solve failed; it is redone."""

    def before_accept(self, step: StepInfo) -> None:
        """A step is accepted; the problem still holds the previous step as the old state."""

    def on_accept(self, step: StepInfo) -> None:
        """A step was accepted."""

    def on_failure(self) -> None:
        """A solve failed for good (Δt cannot be cut further); the run stops with a SolveError."""

    def state(self) -> dict:
        """What a checkpoint keeps of this observer (JSON-able)."""
        return {}

    def restore(self, state: dict) -> None:
        """Continue from a checkpoint's :meth:`state`."""


class TimeLoop:
    """Steps from the start (or a checkpoint) to the end of the scenario's time interval."""

    def __init__(self, problem, scheme, stepper: TimeStepper, observers: list[Observer]):
        self.problem, self.scheme, self.stepper, self.observers = problem, scheme, stepper, observers

    def state(self) -> dict:
        """The time [s], the step-size control's and the scheme's state and every observer's, by name."""
        return {"time": self.stepper.t, "stepper": self.stepper.state(), "scheme": self._scheme_state(),
                "observers": {o.name: o.state() for o in self.observers}}

    def _scheme_state(self) -> dict:
        return self.scheme.state() if hasattr(self.scheme, "state") else {}

    def start(self) -> None:
        c = self.stepper.c
        self.problem.set_time(c.start, c.dt)
        if hasattr(self.scheme, "start"):      # optional for a scheme (see schemes.BackwardEuler)
            self.scheme.start(c.start)
        self._begin(Start(c.start, 0, None, 0.0, self.state))

    def resume(self, found: checkpoint.Found, read_s: float = 0.0) -> None:
        """Continue from the checkpoint ``found`` (``read_s``: the seconds its mesh took to read)."""
        m = found.manifest
        load0 = _time.perf_counter()
        checkpoint.load_problem(found, self.problem)
        read_s += _time.perf_counter() - load0
        self.stepper.restore(m["stepper"])
        if hasattr(self.scheme, "restore"):
            self.scheme.restore(m.get("scheme", {}))
        for o in self.observers:
            o.restore(m["observers"][o.name])
        self.problem.set_time(self.stepper.t, m["stepper"]["dt"])
        self._begin(Start(self.stepper.t, self.stepper.step, found, read_s, self.state))

    def _begin(self, start: Start) -> None:
        for o in self.observers:
            o.on_start(start)

    def run(self) -> None:
        """Step to the end; a solve that fails for good raises SolveError (observers told first)."""
        try:
            while not self.stepper.done:
                self.step()
        except SolveError:
            for o in self.observers:
                o.on_failure()
            raise

    def step(self) -> bool:
        """Attempt the next step; True if it was accepted, False if it is to be redone."""
        t, dt = self.stepper.propose()
        step = self.stepper.step + 1
        try:
            solved = self.scheme.advance(step, t, dt)
        except SolveError as e:
            if not e.retry or not self.stepper.reject():
                raise
            log.warning("%s; retrying with dt = %g s", e, self.stepper.propose()[1])
            self.reject(self._info(t, dt, step, None, None))
            return False
        if not self.stepper.accept(solved.result.iterations, solved.error, solved.order, solved.field_error):
            log.info("t = %g s: error estimate %.3g (fields %s) > 2 x tolerance; redoing with dt = %g s",
                     t, solved.error, "-" if solved.field_error is None else f"{solved.field_error:.3g}",
                     self.stepper.propose()[1])
            self.reject(self._info(t, dt, step, solved.result, solved.error, solved.field_error))
            return False
        self.accept(self._info(t, dt, step, solved.result, solved.error, solved.field_error))
        return True

    def _info(self, t: float, dt: float, step: int, result, error: float | None,
              field_error: float | None = None) -> StepInfo:
        return StepInfo(t, dt, step, result, error, self.stepper.rejected, self.stepper.done, field_error)

    def accept(self, info: StepInfo) -> None:
        for o in self.observers:
            o.before_accept(info)
        self.scheme.accept()
        for o in self.observers:
            o.on_accept(info)

    def reject(self, info: StepInfo) -> None:
        for o in self.observers:
            o.on_reject(info)
        self.scheme.reject()
