"""The linear system a block preconditioner sees: the phases' row combinations (a test-function
substitution in the residual), the per-block diagonal scaling of the Jacobian and of the
preconditioning matrix, the inexact-Newton (Eisenstat–Walker) Krylov tolerance, and the stop of a
Krylov solve that has stagnated."""

from __future__ import annotations

from typing import Sequence

import numpy as np
import ufl
from petsc4py import PETSc

from poroframe.core.phase import VECTOR, Field, RowCombination


def combine_rows(F, test, fields: Sequence[Field], gdim: int, combinations: Sequence[RowCombination]):
    """``F`` with its test function v replaced by T v, where T adds ``factor``·q_target to the
    test function q_source of each combination: the target row of the system becomes target +
    factor·source. T is constant and invertible, so ``F(T v) = 0`` has the solutions of
    ``F(v) = 0`` and Newton on it makes the same iterates."""
    if not combinations:
        return F
    names = [f.name for f in fields]
    original = list(ufl.split(test)) if len(fields) > 1 else [test]
    pieces = list(original)
    for c in combinations:
        i, j = names.index(c.source), names.index(c.target)
        pieces[i] = pieces[i] + c.factor * original[j]
    components = []
    for f, piece in zip(fields, pieces):
        components += [piece[k] for k in range(gdim)] if f.shape == VECTOR else [piece]
    return ufl.replace(F, {test: ufl.as_vector(components)})


class BlockScaling:
    """A constant diagonal scaling per block of unknowns, so that a Krylov tolerance weighs
    every block alike (the pressure rows of the SI-unit Jacobian are ~1e-15 against ~1e2 for
    the displacement).

    With D = d_i on the dofs of block i, d_i = 1/sqrt(geometric mean of |diag P|) over its
    owned non-Dirichlet rows (fixed at the first call of :meth:`fix`), the solver works on
    Â = S J D, P̂ = S P D, rhs S·b, answer δ = D·y, where S = D except on the Dirichlet rows,
    where S = 1/D: those rows stay identity rows with the Newton step of the condition.
    """

    def __init__(self, blocks: Sequence[np.ndarray], bc_rows: np.ndarray, template, comm):
        self._blocks, self._comm = [np.asarray(b, dtype=np.int64) for b in blocks], comm
        self._bc = np.zeros(template.getLocalSize(), dtype=bool)
        self._bc[bc_rows] = True
        self.D, self.S, self.R = template.duplicate(), template.duplicate(), template.duplicate()
        self.factors: np.ndarray | None = None

    def fix(self, P) -> None:
        """Choose the factors from the diagonal of ``P`` (once: a kept preconditioner must live in
        the same units as every later Jacobian)."""
        if self.factors is not None:
            return
        diag = np.abs(P.getDiagonal().getArray(readonly=True))
        logs = []
        for b in self._blocks:
            rows = b[~self._bc[b]]
            values = diag[rows][diag[rows] > 0]
            logs.append((np.sum(np.log(values)), len(values)))
        total = self._comm.allreduce(np.array(logs, dtype=float))
        self.factors = np.array([1.0 if n == 0 else float(np.exp(-0.5 * s / n)) for s, n in total])
        d = np.ones(self._bc.size)
        for b, factor in zip(self._blocks, self.factors):
            d[b] = factor
        s = np.where(self._bc, 1.0 / d, d)
        self.D.getArray()[:], self.S.getArray()[:], self.R.getArray()[:] = d, s, 1.0 / s

    def scale(self, M) -> None:
        """M ← S M D in place."""
        M.diagonalScale(self.S, self.D)

    def presolve(self, ksp, rhs, x) -> None:
        rhs.pointwiseMult(rhs, self.S)

    def postsolve(self, ksp, rhs, x) -> None:
        x.pointwiseMult(x, self.D)
        rhs.pointwiseMult(rhs, self.R)       # the caller's rhs (the residual) as it was

    def unscaled_product(self, M, x, out, work) -> None:
        """out ← J x for J = S⁻¹ M D⁻¹ (the physical Jacobian of a scaled M)."""
        work.pointwiseDivide(x, self.D)
        M.mult(work, out)
        out.pointwiseMult(out, self.R)


class ForcingTerm:
    """The inexact-Newton Krylov tolerance η_k of Eisenstat and Walker (1996), choice 2:
    η_k = γ (r_k / r_{k−1})^α with the safeguard max(η_k, γ η_{k−1}^α) when γ η_{k−1}^α > 0.1,
    within [``minimum``, ``maximum``]; r is the Newton solver's block-scaled residual. The first
    iteration of a solve uses ``initial``. With ``target`` (the Newton tolerance on r) η_k is
    also at least ``margin``·target/r_k (Kelley 1995, §6.3): a linear solve never reduces the
    residual far below the level at which Newton stops, so the last iteration is not
    oversolved."""

    def __init__(self, minimum: float, maximum: float = 0.1, initial: float = 1e-3,
                 gamma: float = 0.9, alpha: float = 1.618, target: float = 0.0, margin: float = 0.1):
        self.minimum, self.maximum, self.initial = minimum, maximum, initial
        self.gamma, self.alpha = gamma, alpha
        self.target, self.margin = target, margin
        self._r: float | None = None
        self._eta = initial

    def next(self, it: int, r: float) -> float:
        """η for the linear solve of Newton iteration ``it`` at residual ``r``."""
        if it == 0 or self._r is None or self._r <= 0:
            eta = self.initial
        else:
            eta = self.gamma * (r / self._r) ** self.alpha
            guard = self.gamma * self._eta ** self.alpha
            if guard > 0.1:
                eta = max(eta, guard)
        if self.target > 0 and r > 0:
            eta = max(eta, self.margin * self.target / r)
        self._r, self._eta = r, float(np.clip(eta, self.minimum, self.maximum))
        return self._eta


class Stagnation:
    """A Krylov convergence test added to PETSc's own: a solve whose residual norm, after at least
    ``window`` iterations, is above ``ratio`` times its value ``window`` iterations earlier has
    stagnated and is stopped (DIVERGED_BREAKDOWN) instead of running on to ``ksp_max_it``; the
    Newton solver then fails or retries the step as for any failed linear solve.

    Why: on the 237k-cell L8 phalanx a preconditioner that had gone useless left FGMRES's
    residual at 1.000 of its start for all of its 300 iterations, twice per step (kept and fresh
    preconditioner), 10–13 minutes per failure (benchmarks/results/space_time_findings.md).
    Converging solves there reduce the residual 1000-fold in 10–40 iterations, so 50 iterations
    with less than 1 % reduction stop only a solve that has stopped converging.
    ``stopped``: the solves stopped so far; ``last``: (iterations, residual ratio) of the latest.
    """

    def __init__(self, window: int = 50, ratio: float = 0.99):
        self.window, self.ratio = window, ratio
        self._history: list[float] = []
        self.stopped = 0
        self.last: tuple[int, float] | None = None

    def __call__(self, ksp, its: int, rnorm: float, *args, **kwargs) -> int:
        if its == 0:
            self._history = []
        self._history.append(float(rnorm))
        if its >= self.window and len(self._history) > self.window:
            before = self._history[-1 - self.window]
            if before > 0 and rnorm > self.ratio * before:
                self.stopped += 1
                self.last = (its, float(rnorm / before))
                return PETSc.KSP.ConvergedReason.DIVERGED_BREAKDOWN
        return PETSc.KSP.ConvergedReason.ITERATING
