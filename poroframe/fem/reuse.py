"""When a Newton solver keeps its preconditioner or Jacobian: the policy (a frozen setting) and
its state during a run."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Reuse:
    """When a Newton solver keeps its preconditioner (and, for ``jacobian``, its Jacobian).

    ``mode``: ``none`` (new Jacobian and preconditioner every iteration: the published solver),
    ``preconditioner`` (new Jacobian every iteration as the Krylov operator, preconditioner kept
    across iterations and steps), ``jacobian`` (Jacobian and its factorisation kept: the chord
    method). A kept preconditioner is rebuilt at the next iteration after a linear solve needed
    more than ``max_linear_iterations`` or failed, after a solve needed more than
    ``max_newton_iterations``, or when Δt changed by more than ``dt_ratio`` since it was built.
    ``jacobian_lag`` k > 1 (``mode = preconditioner``): within a solve, the Krylov operator J is
    reassembled only at iterations 0, k, 2k, … (PETSc's ``snes_lag_jacobian``), unless a rebuild
    is due; the retry as plain Newton reassembles it at every iteration.
    """

    mode: str = "none"
    max_linear_iterations: int = 30
    max_newton_iterations: int = 4
    dt_ratio: float = 2.0
    jacobian_lag: int = 1

    @property
    def keeps(self) -> bool:
        """Whether anything is kept between Jacobian evaluations."""
        return self.mode != "none"

    @property
    def separate_preconditioner(self) -> bool:
        """Whether the preconditioner is built from its own matrix (lagged: the Krylov operator
        is reassembled every iteration, the preconditioner's matrix only on a rebuild)."""
        return self.mode == "preconditioner"

    @property
    def keeps_jacobian(self) -> bool:
        """Whether the Jacobian itself is kept with its factorisation (the chord method)."""
        return self.mode == "jacobian"


class ReusePolicy:
    """The state of a kept preconditioner during a run: whether one exists, whether it must be
    rebuilt at the next Jacobian evaluation, the Δt [s] it was built for, and how many were
    built (factorisations)."""

    def __init__(self, reuse: Reuse):
        self.reuse = reuse
        self.factorisations = 0
        self._have_pc = False          # a preconditioner (factorisation) exists
        self._refresh = True           # rebuild it at the next Jacobian evaluation
        self._every_iteration = False  # plain Newton (the retry after a failed solve)
        self._pc_dt: float | None = None
        self._dt: float | None = None

    def set_dt(self, dt: float) -> None:
        """The step's Δt [s]: a kept preconditioner built for a much different one is rebuilt."""
        self._dt = dt
        if self._pc_dt is not None and self.reuse.keeps:
            ratio = max(dt / self._pc_dt, self._pc_dt / dt)
            if ratio > self.reuse.dt_ratio:
                self._refresh = True

    def refresh(self) -> None:
        """Rebuild the preconditioner at the next Jacobian evaluation."""
        self._refresh = True

    def rebuild_due(self) -> bool:
        """Whether the Jacobian evaluation about to happen builds a new preconditioner."""
        return not self.reuse.keeps or self._every_iteration or self._refresh or not self._have_pc

    def lags(self, iteration: int) -> bool:
        """Whether Newton iteration ``iteration`` of a solve keeps the previous iteration's
        Jacobian (``jacobian_lag``; never during the retry as plain Newton)."""
        lag = self.reuse.jacobian_lag
        return lag > 1 and not self._every_iteration and iteration % lag != 0

    def built(self) -> None:
        """A new preconditioner was just built (for the current Δt)."""
        self._have_pc, self._refresh, self._pc_dt = True, False, self._dt
        self.factorisations += 1

    def after_linear_solve(self, linear_iterations: int) -> None:
        """A Newton iteration's linear solve took ``linear_iterations``: too many means the kept
        preconditioner has gone stale."""
        if self.reuse.keeps and linear_iterations > self.reuse.max_linear_iterations:
            self._refresh = True

    def after_solve(self, reason: int, iterations: int) -> None:
        """A Newton solve ended (``reason`` > 0: converged) after ``iterations``."""
        if self.reuse.keeps and (reason <= 0 or iterations > self.reuse.max_newton_iterations):
            self._refresh = True

    def begin_plain_newton(self) -> None:
        """From now on a fresh Jacobian and preconditioner at every iteration (the retry)."""
        self._every_iteration = True

    def end_plain_newton(self) -> None:
        """Back to keeping; the next Jacobian evaluation builds a fresh preconditioner."""
        self._every_iteration, self._refresh = False, True
