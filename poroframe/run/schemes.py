"""Time-stepping schemes: how the state at the end of a step is computed from the accepted ones."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from poroframe.fem.problem import Problem


@dataclass(frozen=True)
class Solved:
    """A step's solution, not yet accepted: the Newton result and the error estimate (the
    largest relative difference per field from the linear extrapolation, -; None if not
    estimated)."""

    result: Any
    error: float | None


class BackwardEuler:
    """Backward Euler (the problem's residual is the implicit Euler step of length Δt)."""

    def __init__(self, problem: Problem, linear_predictor: bool, estimate_error: bool):
        self.problem = problem
        self.linear_predictor, self.estimate_error = linear_predictor, estimate_error

    def advance(self, step: int, t: float, dt: float) -> Solved:
        """Solve the step ``step`` ending at ``t`` [s] of length ``dt`` [s] (SolveError if it fails)."""
        self.problem.set_time(t, dt)
        self.problem.predict(dt, self.linear_predictor)
        result = self.problem.solve(step, t)
        return Solved(result, self.problem.error_estimate() if self.estimate_error else None)

    def accept(self) -> None:
        """The solved step becomes the last accepted one."""
        self.problem.accept()

    def reject(self) -> None:
        """Back to the last accepted step (the solve failed, or the step is redone)."""
        self.problem.restore()
