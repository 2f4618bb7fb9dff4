"""Time-step control: fixed Δt (the reference), or adaptive Δt that lands on must-points.

Adaptive control (``[time] adaptive = true``): after an accepted step Δt is multiplied by
``growth`` when Newton needed at most ``easy_newton`` iterations, kept otherwise; or — when
``error_tolerance`` > 0 — set by the error estimate e alone (the largest relative difference per
field between the solution and its linear extrapolation from the two previous steps, a
measure of the local truncation error of backward Euler, O(Δt²)):
Δt_new = Δt·clamp(0.9·√(tol/e), cutback, growth); a step with e > 2·tol is redone with
Δt·max(0.9·√(tol/e), 0.2) (the estimate's own factor: one redo, not a chain of halvings, when a
ramp starts after a long hold).
With ``error_probe`` (and ``probe_tolerance`` in the probe's unit) e is instead the local error
of that probe per step (:class:`ProbeError`, Milne's device), O(Δt^(p+1)) for the scheme of
order p that made the step: Δt_new = Δt·clamp(0.9·(tol/e)^(1/(p+1)), cutback, growth), and a
step with e > 2·tol is redone with Δt·max(0.9·(tol/e)^(1/(p+1)), 0.2). With both ``error_probe``
and ``error_tolerance`` both estimates are held: the smaller factor sets Δt, and either one over
twice its tolerance redoes the step (the probe sees only itself: where it is quiet, fields it
does not show may still move, and their error reaches it later). The error at the end is not bounded by tol: local errors add
up where the probe's dynamics do not damp them (at most about the number of steps times tol);
on Terzaghi's column, strongly damped, the probe's largest error against a time-converged
reference was 5x tol with BDF2 and 12x with backward Euler (tests/run/test_stepping.py). A
per-unit-step control (e·(end − start)/Δt held to tol) would bound that sum but took 2-40x
more steps there, the errors being damped.
With probe control, where a load curve starts to move after a constant stretch
(:func:`onsets`) the next step restarts from ``dt``: an estimate made from the quiet stretch before misses the onset's error
(on the phalanx at probe tolerance 0.4 this cut the ldf_pct error of the full protocol from 1.5
to 0.85 %-points RMS for 7 % more steps, benchmarks/results/solver_protocol.md).
A step whose Newton solve fails is redone with Δt·cutback, down to ``dt_min``. Every
must-point (the breakpoints of the load curves, the end of the stabilisation, the reference
times of relative probes, the end) is landed on exactly: the step before one is stretched by
up to 25 % or split in two equal steps, never leaving a sliver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Mapping


REJECTION_LIMIT = 0.2   # the smallest factor by which a step rejected by its error is shortened


@dataclass(frozen=True)
class StepControl:
    """The validated ``[time]`` table's step-control values (seconds, factors)."""

    start: float
    end: float
    dt: float
    adaptive: bool = False
    dt_min: float = 0.0
    dt_max: float = 0.0
    growth: float = 1.5
    cutback: float = 0.5
    easy_newton: int = 3
    error_tolerance: float = 0.0
    probe_tolerance: float = 0.0     # [the error probe's unit]; > 0: the error is a probe's
    restart_at_onsets: bool = True   # restart from dt where a load starts to move

    def __post_init__(self):
        # 0 means: dt/1024 for dt_min, no limit (the whole interval) for dt_max
        if self.dt_min <= 0:
            object.__setattr__(self, "dt_min", self.dt / 1024)
        if self.dt_max <= 0:
            object.__setattr__(self, "dt_max", self.end - self.start)

    @classmethod
    def from_time_table(cls, time: Mapping) -> "StepControl":
        return cls(time["start"], time["end"], time["dt"], time["adaptive"], time["dt_min"],
                   time["dt_max"], time["growth"], time["cutback"], time["easy_newton"],
                   time["error_tolerance"], time.get("probe_tolerance", 0.0),
                   time.get("restart_at_onsets", True))

    @property
    def tolerance(self) -> float:
        """What the error estimate is held to: the probe tolerance if set, else error_tolerance."""
        return self.probe_tolerance if self.probe_tolerance > 0 else self.error_tolerance


class TimeStepper:
    """Proposes the next (t, Δt) and learns from how each step went."""

    def __init__(self, control: StepControl, must_points: Iterable[float] = (), onsets: Iterable[float] = ()):
        self.c = control
        self.t = control.start
        self.step = 0
        self.rejected = 0
        span = control.end - control.start
        self._tiny = 1e-12 * max(span, abs(control.end))
        points = {control.end, *must_points} if control.adaptive else {control.end}
        self._must = sorted(p for p in points if control.start + self._tiny < p <= control.end)
        # with probe control only: the field estimate, relative to fields that start from rest at
        # an onset, shortens those steps by itself (a restart there took 56 steps for 35)
        restart = control.adaptive and control.restart_at_onsets and control.probe_tolerance > 0
        self._onsets = sorted(set(onsets)) if restart else []
        self._dt = min(control.dt, control.dt_max) if control.adaptive else control.dt
        self._n_fixed = max(1, math.ceil(span / control.dt - 1e-9))
        self._pending: tuple[float, float] | None = None

    @property
    def done(self) -> bool:
        return self.t >= self.c.end - self._tiny

    @property
    def expected_steps(self) -> int:
        """Steps of a fixed-Δt run; for an adaptive one the count so far plus the rest at Δt."""
        if not self.c.adaptive:
            return self._n_fixed
        return self.step + max(1, math.ceil((self.c.end - self.t) / self._dt - 1e-9))

    def propose(self) -> tuple[float, float]:
        """(t_{n+1}, Δt) of the next step."""
        if not self.c.adaptive:
            t_new = min(self.c.start + (self.step + 1) * self.c.dt, self.c.end)
            self._pending = (t_new, t_new - self.t)
            return self._pending
        dt = self._dt
        m = next(p for p in self._must if p > self.t + self._tiny)
        gap = m - self.t
        if gap <= 1.25 * dt and gap <= self.c.dt_max * (1 + 1e-12):
            dt = gap
        elif gap < 2 * dt:
            dt = gap / 2
        self._pending = (self.t + dt if dt != gap else m, dt)
        return self._pending

    def accept(self, newton_iterations: int, error: float | None = None, order: int = 1,
               field_error: float | None = None) -> bool:
        """Record the proposed step's outcome; False if its error asks for a redo (then propose
        again). ``order``: the estimate is O(Δt^(order+1)) (1 for the field estimate).
        ``field_error``: with probe control and ``error_tolerance`` > 0, the field estimate held to
        it as well (the stricter of the two sets Δt)."""
        t_new, dt = self._pending
        if not self.c.adaptive:
            self.t, self.step = t_new, self.step + 1
            return True
        estimates = [(error, self.c.tolerance, order)]          # (estimate, its tolerance, its order)
        if self.c.probe_tolerance > 0:      # with a probe, the fields' estimate is held to error_tolerance too
            estimates.append((field_error, self.c.error_tolerance, 1))
        estimates = [(e, tol, p) for e, tol, p in estimates if e is not None and tol > 0]
        factor = self.c.growth if newton_iterations <= self.c.easy_newton or estimates else 1.0
        if estimates:
            ratio = min(0.9 * (tol / max(e, 1e-300)) ** (1.0 / (p + 1)) for e, tol, p in estimates)
            factor = min(factor, max(self.c.cutback, min(self.c.growth, ratio)))
            if any(e > 2 * tol for e, tol, _ in estimates) and dt > self.c.dt_min * (1 + 1e-9):
                # redone with the estimate's own factor, down to REJECTION_LIMIT (not held to
                # cutback): the first step into a ramp after a long hold is often 5-10x too long
                self._dt = max(self.c.dt_min, dt * max(REJECTION_LIMIT, min(ratio, self.c.growth)))
                self.rejected += 1
                return False
        # a step shortened to land on a must-point does not shrink the next proposal
        base = max(dt, self._dt) if factor >= 1 else dt
        self._dt = min(self.c.dt_max, max(self.c.dt_min, base * factor))
        if self._is_onset(t_new):
            # a load starts to move: restart from dt (an estimate from the quiet stretch before
            # misses the onset's error: 1.5 %-points RMS of ldf_pct at tolerance 0.4 on the phalanx)
            self._dt = min(self._dt, max(self.c.dt_min, self.c.dt))
        self.t, self.step = t_new, self.step + 1
        return True

    def _is_onset(self, t: float) -> bool:
        return any(abs(t - o) <= self._tiny for o in self._onsets)

    def state(self) -> dict:
        """What a checkpoint keeps between two steps (JSON-able, floats exact)."""
        return {"t": self.t, "step": self.step, "rejected": self.rejected, "dt": self._dt}

    def restore(self, state: dict) -> None:
        self.t, self.step, self.rejected, self._dt = (float(state["t"]), int(state["step"]),
                                                      int(state["rejected"]), float(state["dt"]))
        self._pending = None

    def reject(self) -> bool:
        """The proposed step failed: cut Δt back; False when Δt is already at dt_min (or fixed)."""
        _, dt = self._pending
        if not self.c.adaptive or dt <= self.c.dt_min * (1 + 1e-9):
            return False
        self._dt = max(self.c.dt_min, dt * self.c.cutback)
        self.rejected += 1
        return True


def onsets(scenario) -> list[float]:
    """Times at which a load curve starts to move after a constant stretch: an adaptive run
    restarts its step from ``dt`` there."""
    return [t for curve in scenario.curves.values() for t in curve.onsets]


def must_points(scenario) -> list[float]:
    """Times an adaptive run lands on: every curve point, the end of the stabilisation, the
    reference times of relative probes, the output snapshots."""
    points = [t for curve in scenario.curves.values() for t in curve.times]
    if scenario.time["stabilisation"] > 0:
        points.append(scenario.time["start"] + scenario.time["stabilisation"])
    points += [p.relative_to_time for p in scenario.probes if p.relative_to_time >= 0]
    return points + list(scenario.snapshots)


class ProbeError:
    """The local error of one probe by Milne's device: the difference between the probe at the
    solved step and the polynomial of the scheme's order p through its last p + 1 accepted
    values, extrapolated to the new time, times C/(C − C*): C·y^(p+1) is the scheme's local
    error (given by the scheme, variable steps), C*·y^(p+1) the extrapolation's,
    C* = −Π_j (t_{n+1} − t_{n−j})/(p+1)!. Constant steps: 1/3 (backward Euler), 2/11 (BDF2).

    ``value(t)`` is the probe's raw value at the problem's current (solved, not yet accepted)
    state; a probe relative to a reference time is reported as 100·v/v_ref [%], so its error
    is 100·e/|v_ref|, and none is estimated before v_ref exists (the first accepted time at
    or after ``relative_to_time``, as in probes.csv).
    """

    KEEP = 3      # accepted values kept: enough for p = 2

    def __init__(self, value, relative_to_time: float = -1.0):
        self._value, self._t_ref = value, relative_to_time
        self._times: list[float] = []
        self._values: list[float] = []
        self._ref: float | None = None
        self._trial: tuple[float, float] | None = None

    def start(self, t: float) -> None:
        """The initial state (a fresh start) is the first accepted value."""
        self._trial = (t, self._value(t))
        self.accept()

    def estimate(self, t: float, order: int, constant: float) -> float | None:
        """The local error of the step ending at ``t`` [s] made by a scheme of ``order`` whose
        local-error constant is ``constant`` (C, in s^(p+1)); None without enough history or
        before the reference value of a relative probe."""
        v = self._value(t)
        self._trial = (t, v)
        if len(self._times) < order + 1 or (self._t_ref >= 0 and self._ref is None):
            return None
        ts, vs = self._times[-(order + 1):], self._values[-(order + 1):]
        predicted = sum(vj * math.prod((t - tk) / (tj - tk) for tk in ts if tk != tj) for tj, vj in zip(ts, vs))
        c_star = -math.prod(t - tj for tj in ts) / math.factorial(order + 1)
        error = abs(constant / (constant - c_star) * (v - predicted))
        return 100.0 * error / abs(self._ref) if self._ref is not None else error

    def accept(self) -> None:
        """The last estimated step is accepted: its value joins the history."""
        t, v = self._trial
        self._times, self._values = (self._times + [t])[-self.KEEP:], (self._values + [v])[-self.KEEP:]
        if self._t_ref >= 0 and self._ref is None and t >= self._t_ref - 1e-9 and v != 0:
            self._ref = v

    def state(self) -> dict:
        return {"times": list(self._times), "values": list(self._values), "reference": self._ref}

    def restore(self, state: dict) -> None:
        self._times = [float(v) for v in state["times"]]
        self._values = [float(v) for v in state["values"]]
        self._ref = None if state["reference"] is None else float(state["reference"])
        self._trial = None
