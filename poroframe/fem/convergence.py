"""The block-wise convergence test of the Newton solver: one residual norm per field, each
judged against its own reference, because the equations differ by many orders of magnitude in
SI units."""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
from petsc4py import PETSc

Reason = PETSc.SNES.ConvergedReason


class BlockConvergence:
    """A step has converged when, for every block i, |F_i| <= rtol·R_i + atol, where the
    reference R_i is the larger of the largest initial residual of block i seen so far in the
    run and max_j |(J P_j x)_i|, the size of the largest coupling term of that equation at the
    current iterate (P_j keeps block j of x); or when every block's Newton update is below
    ``stol`` relative to the block's solution. A residual that grows above ``divergence`` times
    its reference, or is not finite, is diverged. With ``force_iteration`` at least one Newton
    iteration is made.

    ``blocks`` are the owned local dofs of each block; ``last`` holds (|F_i| per block, max_i
    |F_i|/R_i) of the latest test.
    """

    def __init__(self, blocks: Sequence[np.ndarray], comm, rtol: float, atol: float, stol: float,
                 max_iterations: int, force_iteration: bool, divergence: float):
        self.blocks = list(blocks)
        self._comm = comm
        self.reference = np.zeros(len(self.blocks))
        self.last = (np.zeros(len(self.blocks)), 0.0)
        self._rtol, self._atol, self._stol, self._divergence = rtol, atol, stol, divergence
        self._max_it, self._force = max_iterations, force_iteration

    def norms(self, vec) -> np.ndarray:
        """The Euclidean norm of each block of the PETSc vector ``vec``, over all ranks."""
        arr = vec.getArray(readonly=True)
        local = np.array([np.dot(arr[b], arr[b]) for b in self.blocks])
        return np.sqrt(self._comm.allreduce(local))

    def test(self, it: int, f: np.ndarray, coupling: Callable[[], np.ndarray],
             update: Callable[[], tuple[np.ndarray, np.ndarray]]) -> int:
        """The SNES reason after iteration ``it`` with block residual norms ``f``; ``coupling()``
        gives the coupling-term sizes at the iterate, ``update()`` the block norms of (Newton
        update, solution); each is called only when needed."""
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
        if np.all(f <= self._rtol * reference + self._atol):
            return Reason.CONVERGED_FNORM_RELATIVE
        if it > 0 and self._stol > 0:
            dx, x = update()
            if np.all(dx <= self._stol * x):
                return Reason.CONVERGED_SNORM_RELATIVE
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
