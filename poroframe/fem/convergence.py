"""The block-wise convergence test of the Newton solver: one residual norm per field, each
judged against its own reference, because the equations differ by many orders of magnitude in
SI units."""

from __future__ import annotations

import functools
from typing import Callable, Sequence

import numpy as np
from petsc4py import PETSc

Reason = PETSc.SNES.ConvergedReason


# a block whose Newton update is below this fraction of its solution passes the increment test
# whatever its change over the step (a field the step hardly changes: its update is round-off)
INCREMENT_FLOOR = 1e-10


class BlockConvergence:
    """A step has converged when, for every block i, |F_i| <= rtol·R_i + atol, where the
    reference R_i is the larger of the largest initial residual of block i seen so far in the
    run and max_j |(J P_j x)_i|, the size of the largest coupling term of that equation at the
    current iterate (P_j keeps block j of x); or when every block's Newton update is below
    ``stol`` relative to the block's solution. A residual that grows above ``divergence`` times
    its reference, or is not finite, is diverged. With ``force_iteration`` at least one Newton
    iteration is made.

    Neither reference shrinks with Δt, so the error a step is accepted with does not either, and it
    adds up over the steps (measured on the phalanx: benchmarks/results/space_time_findings.md,
    twenty-fourth and twenty-fifth tries). With ``increment_rtol`` > 0 a step that passes either test
    has converged only when also every block's Newton update is below ``increment_rtol`` times the
    block's change over the step, |x − x_n| (or below :data:`INCREMENT_FLOOR` times its solution,
    for a block that hardly changes): an error relative to the step's own change, as FEBio's
    displacement test is.

    ``blocks`` are the owned local dofs of each block; ``last`` holds (|F_i| per block, max_i
    |F_i|/R_i) of the latest test.
    """

    def __init__(self, blocks: Sequence[np.ndarray], comm, rtol: float, atol: float, stol: float,
                 max_iterations: int, force_iteration: bool, divergence: float,
                 increment_rtol: float = 0.0):
        self.blocks = list(blocks)
        self._comm = comm
        self.reference = np.zeros(len(self.blocks))
        self.last = (np.zeros(len(self.blocks)), 0.0)
        self._rtol, self._atol, self._stol, self._divergence = rtol, atol, stol, divergence
        self._max_it, self._force = max_iterations, force_iteration
        self._increment_rtol = increment_rtol

    def norms(self, vec) -> np.ndarray:
        """The Euclidean norm of each block of the PETSc vector ``vec``, over all ranks."""
        arr = vec.getArray(readonly=True)
        local = np.array([np.dot(arr[b], arr[b]) for b in self.blocks])
        return np.sqrt(self._comm.allreduce(local))

    def test(self, it: int, f: np.ndarray, coupling: Callable[[], np.ndarray],
             update: Callable[[], tuple[np.ndarray, np.ndarray]],
             increment: Callable[[], np.ndarray] | None = None) -> int:
        """The SNES reason after iteration ``it`` with block residual norms ``f``; ``coupling()``
        gives the coupling-term sizes at the iterate, ``update()`` the block norms of (Newton
        update, solution), ``increment()`` those of the iterate's change over the step, x − x_n
        (needed with ``increment_rtol`` > 0); each is called only when needed, and once."""
        if not np.all(np.isfinite(f)):
            return Reason.DIVERGED_FNORM_NAN
        reference = self._reference(it, f, coupling)
        scaled = np.where(reference > 0, f / np.where(reference > 0, reference, 1), 0.0)
        self.last = (f, float(scaled.max(initial=0.0)))
        if it == 0 and not np.any(f):
            return Reason.CONVERGED_FNORM_ABS          # an exact equilibrium: nothing to do
        if it > 0 and self.last[1] > self._divergence:
            return Reason.DIVERGED_DTOL
        if it == 0 and self._force:
            return Reason.ITERATING
        norms = functools.cache(update)         # the stol and increment tests share one call
        reason = Reason.ITERATING
        if np.all(f <= self._rtol * reference + self._atol):
            reason = Reason.CONVERGED_FNORM_RELATIVE
        elif it > 0 and self._stol > 0:
            dx, x = norms()
            if np.all(dx <= self._stol * x):
                reason = Reason.CONVERGED_SNORM_RELATIVE
        if reason != Reason.ITERATING and self._increment_rtol > 0:
            if it == 0 or increment is None:
                reason = Reason.ITERATING                  # no update yet to judge
            else:
                dx, x = norms()
                if not np.all((dx <= self._increment_rtol * increment()) | (dx <= INCREMENT_FLOOR * x)):
                    reason = Reason.ITERATING
        if reason != Reason.ITERATING:
            return reason
        if it >= self._max_it:
            return Reason.DIVERGED_MAX_IT
        return Reason.ITERATING

    def _reference(self, it: int, f: np.ndarray, coupling: Callable[[], np.ndarray]) -> np.ndarray:
        """R_i: the run's largest initial residual (updated at iteration 0), and afterwards also
        the coupling-term sizes at the iterate."""
        if it == 0:
            self.reference = np.maximum(self.reference, f)
            return self.reference
        return np.maximum(self.reference, coupling())
