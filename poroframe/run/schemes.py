"""Time-stepping schemes: how the state at the end of a step is computed from the accepted ones.

Every phase writes its time derivatives as (X − previous X)/Δt with ``measures.dt`` = Δt.
Backward Euler is that residual as it stands. Variable-step BDF2 is the same residual with
Δt replaced by Δt_eff and the previous level by a combination of the last two
(:class:`poroframe.core.state.State`, ``history``): with ω = Δt_n/Δt_{n−1},

    dX/dt ≈ (X − X̃)/Δt_eff,   Δt_eff = Δt·(1 + ω)/(1 + 2ω),
    X̃ = a·X_n + b·X_{n−1},   a = (1 + ω)²/(1 + 2ω),  b = −ω²/(1 + 2ω)   (a + b = 1),

the quantities combined as quantities (a·Q(w_n) + b·Q(w_{n−1})), so that the scheme stays
second order for Q nonlinear in the fields.

Backward-Euler steps of BDF2 (a = 1, b = 0): its first step (no older state yet); a step whose
ratio ω exceeds :data:`MAX_RATIO` (zero-stability of variable-step BDF2 needs ω < 1 + √2);
and a step that starts where a load curve's slope jumps (:func:`kinks`; a restart: BDF2
across a jump in the data's slope is first order, one backward-Euler step costs one O(Δt²)
local error). The points of a half-cosine curve are no restarts (zero slope on both sides:
one backward-Euler step where its curvature is largest cost more than BDF2 across it). The
error probe's history does not restart: its extrapolation across a kink measures the kink
too, which shortens the steps next to one (conservative) rather than leaving the first steps
after it unchecked.

Internal variables are updated once per step from the increment w_{n+1} − w_n over the true
Δt, as before; Dirichlet and natural conditions are taken at t_{n+1}. With
``geometry.motion = "updated"`` backward Euler solves each step on the mesh of t_n, as
published (a first-order lag of the geometry, consistent with its order); a BDF2 step (not
its backward-Euler steps) is solved on the mesh extrapolated to t_{n+1},
x_n + ω·(x_n − x_{n−1}) (an O(Δt²) error), and the mesh is moved to x_{n+1} on acceptance:
with the lag alone BDF2 was first order on the phalanx (the ldf_pct differences between
Δt = 1, 0.5 and 0.25 s halved instead of quartering). Every level's quantities are evaluated
on the step's mesh. So BDF2 is second order there too (verified on the nonlinear column,
tests/verification/test_time_order.py).

A scheme's :meth:`advance` returns the solved step with an error estimate: the field
estimate of the problem (``[time] error_tolerance``) or, with ``[time] error_probe``, the local
error of that probe (:class:`poroframe.run.stepping.ProbeError`, given as a callable-backed
estimator; the scheme supplies its order and local-error constant), and with both the field
estimate next to it.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Any, Sequence

from poroframe.fem.problem import Problem
from poroframe.run.probes import REDUCTIONS, reduction
from poroframe.run.stepping import ProbeError

MAX_RATIO = 2.0      # a BDF2 step longer than this multiple of the previous one is backward Euler


@dataclass(frozen=True)
class Solved:
    """A step's solution, not yet accepted: the Newton result and the error estimate (the
    largest relative difference per field from the linear extrapolation, -; or the error
    probe's local error in its unit; None if not estimated) and the order p of the method
    that made the step (the estimate is O(Δt^(p+1)))."""

    result: Any
    error: float | None
    order: int = 1
    field_error: float | None = None    # the field estimate next to the probe's (both held), or None


class BackwardEuler:
    """Backward Euler (the problem's residual is the implicit Euler step of length Δt)."""

    order = 1

    def __init__(self, problem: Problem, linear_predictor: bool, estimate_error: bool,
                 probe: ProbeError | None = None, restarts: Sequence[float] = (),
                 fields_with_probe: bool = False):
        self.problem = problem
        self.linear_predictor, self.estimate_error, self.probe = linear_predictor, estimate_error, probe
        self.fields_with_probe = fields_with_probe and probe is not None   # both estimates held
        self.restarts = tuple(sorted(restarts))     # times [s] where a BDF2 step restarts as BE

    def advance(self, step: int, t: float, dt: float) -> Solved:
        """Solve the step ``step`` ending at ``t`` [s] of length ``dt`` [s] (SolveError if it fails)."""
        order, constant, history = self._method(dt, self._restarts_at(t - dt))
        self.problem.set_time(t, dt, history)
        self.problem.predict(dt, self.linear_predictor)
        result = self.problem.solve(step, t)
        if self.probe is not None:
            fields = self.problem.error_estimate() if self.fields_with_probe else None
            return Solved(result, self.probe.estimate(t, order, constant), order, fields)
        # the field estimate (linear extrapolation) is O(Δt²) whatever the scheme
        return Solved(result, self.problem.error_estimate() if self.estimate_error else None, 1)

    def _restarts_at(self, t: float) -> bool:
        i = bisect.bisect_left(self.restarts, t - 1e-9 * max(1.0, abs(t)))
        return i < len(self.restarts) and abs(self.restarts[i] - t) <= 1e-9 * max(1.0, abs(t))

    def _method(self, dt: float, restart: bool = False) -> tuple[int, float, tuple[float, float, float] | None]:
        """(order, local-error constant C [s^(p+1)], the problem's history (None: plain BE))."""
        return 1, 0.5 * dt * dt, None

    def start(self, t: float) -> None:
        """The loop starts afresh at ``t`` [s] from the initial state."""
        if self.probe is not None:
            self.probe.start(t)

    def accept(self) -> None:
        """The solved step becomes the last accepted one."""
        if self.probe is not None:
            self.probe.accept()
        self.problem.accept()

    def reject(self) -> None:
        """Back to the last accepted step (the solve failed, or the step is redone)."""
        self.problem.restore()

    def state(self) -> dict:
        """What a checkpoint keeps of the scheme (the error probe's history; the older state
        and Δt_{n−1} are in the problem's snapshot)."""
        return {"probe": self.probe.state()} if self.probe is not None else {}

    def restore(self, state: dict) -> None:
        if self.probe is not None and "probe" in state:
            self.probe.restore(state["probe"])


class BDF2(BackwardEuler):
    """Variable-step BDF2 (second order, A-stable; see the module docstring)."""

    order = 2

    def _method(self, dt: float, restart: bool = False) -> tuple[int, float, tuple[float, float, float] | None]:
        dt_prev = self.problem.previous_dt
        if restart or dt_prev is None or dt / dt_prev > MAX_RATIO:
            return 1, 0.5 * dt * dt, (dt, 1.0, 0.0)
        w = dt / dt_prev
        history = (dt * (1 + w) / (1 + 2 * w), (1 + w) ** 2 / (1 + 2 * w), -w * w / (1 + 2 * w))
        # local error C·y''' of the variable-step formula (h = Δt, h1 = Δt_{n−1})
        return 2, dt * dt * (dt + dt_prev) ** 2 / (6 * (2 * dt + dt_prev)), history


SCHEMES: dict[str, type[BackwardEuler]] = {"backward_euler": BackwardEuler, "bdf2": BDF2}


def build(problem: Problem, model) -> BackwardEuler:
    """The ``[time] scheme`` of a run, with the ``[time] error_probe`` estimator if one is set."""
    time = model.scenario.time
    name = time.get("error_probe", "")
    probe = None
    if name:
        spec = next(p for p in model.scenario.probes if p.name == name)
        compiled = REDUCTIONS[reduction(spec)](problem, model, spec)
        probe = ProbeError(lambda t: compiled.value(problem.comm, t), spec.relative_to_time)
    return SCHEMES[time.get("scheme", "backward_euler")](problem, time["predictor"] == "linear",
                                                         time["adaptive"], probe,
                                                         kinks(model.scenario.curves.values()),
                                                         time["adaptive"] and time["error_tolerance"] > 0)


SLOPE_CONTINUOUS = ("half_cosine",)     # interpolations whose slope is continuous at their points


def kinks(curves) -> set[float]:
    """Times [s] at which a load curve's slope may jump: every point of a linear or step curve,
    and the jumps (a time given twice) of any curve."""
    out: set[float] = set()
    for curve in curves:
        smooth = curve.interpolation in SLOPE_CONTINUOUS
        out |= {t for t in curve.times if not smooth or curve.times.count(t) > 1}
    return out
