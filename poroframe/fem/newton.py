"""Newton's method through PETSc SNES for the mixed problem: residual and Jacobian assembly,
the linear-solver set-up from PETSc options, block-wise convergence and preconditioner reuse."""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem import petsc as fem_petsc
from petsc4py import PETSc

from poroframe.fem.compilation import jit
from poroframe.fem.convergence import BlockConvergence
from poroframe.fem.fieldsplit import Split, set_splits
from poroframe.fem.linear import BlockScaling, ForcingTerm, Stagnation
from poroframe.fem.reuse import Reuse, ReusePolicy

_solver_ids = itertools.count()

_REASONS = {getattr(PETSc.SNES.ConvergedReason, n): n for n in dir(PETSc.SNES.ConvergedReason)
            if n.isupper() or n.startswith(("CONVERGED", "DIVERGED"))}


@dataclass(frozen=True)
class NewtonResult:
    """The outcome of one Newton solve (both SNES solves, when it was retried)."""

    converged: bool
    reason: str
    iterations: int
    linear_iterations: int
    residual_norm: float          # max over blocks of |F_i| / reference_i (scaled, -)
    block_norms: tuple[float, ...]  # |F_i| per block, in that equation's own units
    factorisations: int = 0       # preconditioner set-ups (e.g. LU factorisations) in this solve
    stagnated: str = ""           # a Krylov solve stopped as stagnated: "after N iterations, residual
                                  # R× its value 50 iterations earlier" (Stagnation); "" if none


class NewtonSolver:
    """Newton's method through PETSc SNES on ``F(w) = 0`` with Dirichlet conditions ``bcs``.

    Convergence is judged per block of unknowns (one block per field, ``blocks``: local dofs),
    see :class:`~poroframe.fem.convergence.BlockConvergence` for the test with ``rtol``,
    ``atol``, ``stol``, ``max_iterations``, ``force_iteration``, ``divergence`` and
    ``increment_rtol``, whose step start x_n :meth:`begin_step` sets (else: the solve's initial guess).
    ``options`` are PETSc options without prefix; each solver gets its own prefix so that runs
    in one process do not share options. ``reuse`` says when the preconditioner is rebuilt;
    ``splits`` define the blocks of a fieldsplit preconditioner (with ``pc_type = fieldsplit``);
    ``P`` is the form of a preconditioning matrix other than the Jacobian; ``scaling`` solves
    each linear system in per-block scaled unknowns (:class:`~poroframe.fem.linear.BlockScaling`);
    ``forcing`` sets the Krylov tolerance of each iteration (inexact Newton,
    :class:`~poroframe.fem.linear.ForcingTerm`). A Krylov solve (any KSP but preonly) that has
    stagnated is stopped early (``stagnation``, :class:`~poroframe.fem.linear.Stagnation`) and
    counts as a failed linear solve. A failed solve with a kept preconditioner is
    retried once as plain Newton.
    """

    def __init__(self, F, w, bcs: Sequence, options: Mapping[str, Any], blocks: Sequence[np.ndarray],
                 rtol: float, atol: float, stol: float, max_iterations: int,
                 force_iteration: bool = True, J=None, reuse: Reuse = Reuse(),
                 splits: Sequence[Split] = (), divergence: float = 1e10, P=None, scaling: bool = False,
                 forcing: ForcingTerm | None = None, increment_rtol: float = 0.0):
        self._comm = w.function_space.mesh.comm
        self._compile(F, w, J, P)
        self._bcs, self._w = list(bcs), w
        self._allocate()
        owned = self._x.getLocalSize()
        owned_blocks = [np.asarray(b, dtype=np.int64)[np.asarray(b) < owned] for b in blocks]
        self._convergence = BlockConvergence(owned_blocks, self._comm, rtol, atol, stol,
                                             max_iterations, force_iteration, divergence, increment_rtol)
        self._policy = ReusePolicy(reuse)
        self._scaling = BlockScaling(owned_blocks, self._bc_rows(owned), self._x, self._comm) if scaling else None
        if self._scaling is not None:
            self._objects += [self._scaling.D, self._scaling.S, self._scaling.R]
        self._forcing = forcing
        self.prefix = f"poroframe{next(_solver_ids)}_"
        opts = PETSc.Options()
        for key, value in options.items():
            opts[self.prefix + key] = value
        self.snes = self._create_snes(splits, owned)

    # ------------------------------------------------------------------ set-up
    def _compile(self, F, w, J, P) -> None:
        """The residual form, its Jacobian (the Gateaux derivative unless ``J`` is given) and the
        preconditioning form ``P`` (None: the Jacobian)."""
        if J is None:
            J = ufl.derivative(F, w, ufl.TrialFunction(w.function_space))
        self._L, self._a = jit(self._comm, lambda: fem.form(F)), jit(self._comm, lambda: fem.form(J))
        self._p_form = None if P is None else jit(self._comm, lambda: fem.form(P))

    def _bc_rows(self, owned: int) -> np.ndarray:
        """The owned local rows of the Dirichlet conditions."""
        rows = [bc.dof_indices()[0] for bc in self._bcs]
        rows = np.unique(np.concatenate(rows)) if rows else np.zeros(0, dtype=np.int64)
        return rows[rows < owned]

    def _allocate(self) -> None:
        """Residual vector, Jacobian matrix, the solution and work vectors."""
        self._b = fem_petsc.create_vector(self._L)
        self._A = fem_petsc.create_matrix(self._a)
        self._x = self._w.x.petsc_vec.copy()
        self._x0 = self._x.duplicate()       # the initial guess, for the retry
        self._start = self._x.duplicate()    # x_n, the state the step starts from (increment test)
        self._started = False                # begin_step has been called: x_n is set
        self._objects: list = []              # further PETSc objects to destroy
        self._Ax, self._xj, self._work = self._x.duplicate(), self._x.duplicate(), self._x.duplicate()

    def _create_snes(self, splits: Sequence[Split], owned: int):
        """The SNES with its callbacks; KSP and PC configured from the prefixed options (and the
        fieldsplit blocks)."""
        snes = PETSc.SNES().create(self._comm)
        snes.setOptionsPrefix(self.prefix)
        snes.setFunction(self._residual, self._b)
        self._P = self._A
        if self._policy.reuse.separate_preconditioner or self._p_form is not None:
            self._P = fem_petsc.create_matrix(self._p_form or self._a)
            self._objects.append(self._P)
        snes.setJacobian(self._jacobian, self._A, self._P)
        snes.setFromOptions()
        ksp = snes.getKSP()
        if self._scaling is not None:
            ksp.setPreSolve(self._scaling.presolve)
            ksp.setPostSolve(self._scaling.postsolve)
        if splits:
            start = self._x.getOwnershipRange()[0]
            self._objects += set_splits(ksp.getPC(), splits, start, owned, self._comm)
        ksp.setFromOptions()
        self.stagnation = Stagnation()
        if ksp.getType() != PETSc.KSP.Type.PREONLY:
            ksp.addConvergenceTest(self.stagnation)
        snes.setConvergenceTest(self._converged)
        return snes

    # ------------------------------------------------------------------ the run's controls
    def set_dt(self, dt: float) -> None:
        """Tell the solver the step's Δt [s] (a kept preconditioner may be rebuilt)."""
        self._policy.set_dt(dt)

    def begin_step(self, start) -> None:
        """The state x_n (a PETSc vector of the solution's layout) the coming step starts from,
        whatever its initial guess: the increment test is relative to x − x_n in every solve until
        the next call (a step solved again, e.g. on its own configuration, keeps its x_n). Before
        the first call each solve's own initial guess is x_n."""
        start.copy(self._start)
        self._started = True

    def refresh(self) -> None:
        """Rebuild the preconditioner at the next Jacobian evaluation (e.g. after a failure)."""
        self._policy.refresh()

    @property
    def convergence_reference(self) -> list[float]:
        """The run's largest initial residual per block so far (part of a checkpoint)."""
        return [float(v) for v in self._convergence.reference]

    def restore_convergence_reference(self, values: Sequence[float]) -> None:
        self._convergence.reference = np.asarray(values, dtype=float).copy()

    def block_norms(self, vec) -> np.ndarray:
        """The norm of each block of ``vec``, over all ranks."""
        return self._convergence.norms(vec)

    # ------------------------------------------------------------------ SNES callbacks
    def _converged(self, snes, it, norms):
        f = self.block_norms(snes.getFunction()[0])
        reason = self._convergence.test(
            it, f, lambda: self._term_sizes(snes.getSolution()),
            lambda: (self.block_norms(snes.getSolutionUpdate()), self.block_norms(snes.getSolution())),
            lambda: self._increment(snes.getSolution()))
        if it > 0 and reason == PETSc.SNES.ConvergedReason.ITERATING:
            self._policy.after_linear_solve(snes.getKSP().getIterationNumber())
        if self._forcing is not None and reason == PETSc.SNES.ConvergedReason.ITERATING:
            snes.getKSP().setTolerances(rtol=self._forcing.next(it, self._convergence.last[1]))
        return reason

    def _increment(self, x) -> np.ndarray:
        """The block norms of x − x_n, the iterate's change over the step."""
        x.copy(self._work)
        self._work.axpy(-1.0, self._start)
        return self.block_norms(self._work)

    def _term_sizes(self, x) -> np.ndarray:
        """Size of the largest coupling term in each equation: max_j |(J P_j x)_i|, where P_j
        keeps block j of x only (so terms that balance each other are not netted out)."""
        blocks = self._convergence.blocks
        sizes = np.zeros(len(blocks))
        xa = x.getArray(readonly=True)
        for block in blocks:
            self._xj.set(0.0)
            self._xj.getArray()[block] = xa[block]
            if self._scaling is not None:            # the physical Jacobian of the scaled one
                self._scaling.unscaled_product(self._A, self._xj, self._Ax, self._work)
            else:
                self._A.mult(self._xj, self._Ax)
            sizes = np.maximum(sizes, self.block_norms(self._Ax))
        return sizes

    def _residual(self, snes, x, b) -> None:
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        x.copy(self._w.x.petsc_vec)
        self._w.x.scatter_forward()
        with b.localForm() as b_local:
            b_local.set(0.0)
        fem_petsc.assemble_vector(b, self._L)
        if self._bcs_unmet(x):      # after a solve's first iteration x meets them: the lifting is 0
            fem_petsc.apply_lifting(b, [self._a], bcs=[self._bcs], x0=[x], alpha=-1.0)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem_petsc.set_bc(b, self._bcs, x, -1.0)

    # relative mismatch g − x of the Dirichlet values below which the lifting is left out
    LIFTING_TOLERANCE = 1e-14

    def _bcs_unmet(self, x) -> bool:
        """Whether the iterate ``x`` misses a Dirichlet value g by more than
        :data:`LIFTING_TOLERANCE` (relative to max |g|, any rank): only then does the lifting
        −J (g − x) of the residual differ from zero (apply_lifting costs a Jacobian evaluation
        on every constrained cell)."""
        if not self._bcs:
            return False
        self._work.set(0.0)
        fem_petsc.set_bc(self._work, self._bcs, x, -1.0)     # −(g − x) on the constrained rows
        mismatch = self._work.norm(PETSc.NormType.INFINITY)
        self._work.set(0.0)
        fem_petsc.set_bc(self._work, self._bcs)               # g
        return mismatch > self.LIFTING_TOLERANCE * self._work.norm(PETSc.NormType.INFINITY)

    def _jacobian(self, snes, x, A, P) -> None:
        rebuild = self._policy.rebuild_due()
        # PETSc rebuilds a preconditioner only when its matrix P has changed: a kept one is a P
        # left untouched (chord: A is P and is not reassembled; lagged: A is a separate matrix)
        if self._policy.reuse.keeps_jacobian and not rebuild:
            return                          # the chord method: keep J and its factorisation
        if not rebuild and self._policy.lags(snes.getIterationNumber()):
            return                          # J of the solve's previous iteration (jacobian_lag)
        separate = self._P.handle != self._A.handle
        self._assemble_jacobian(A, self._a)
        if rebuild and separate:
            self._assemble_jacobian(self._P, self._p_form or self._a)
        if self._scaling is not None:
            self._scaling.fix(self._P)
            self._scaling.scale(A)
            if rebuild and separate:
                self._scaling.scale(self._P)
        if rebuild:
            self._policy.built()

    def _assemble_jacobian(self, M, form) -> None:
        M.zeroEntries()
        fem_petsc.assemble_matrix(M, form, bcs=self._bcs)
        M.assemble()

    # ------------------------------------------------------------------ solving
    def solve(self) -> NewtonResult:
        """Solve from the current state of ``w`` and leave the (last) iterate in it."""
        self._w.x.petsc_vec.copy(self._x)
        self._x.copy(self._x0)
        if not self._started:
            self._x.copy(self._start)
        before, stopped = self._policy.factorisations, self.stagnation.stopped
        reason, iterations, linear = self._snes_solve()
        if reason <= 0 and self._policy.reuse.keeps:
            # a kept preconditioner may have gone stale, or the chord method diverged: retry
            # once as plain Newton (fresh Jacobian and preconditioner at every iteration)
            self._policy.begin_plain_newton()
            self._x0.copy(self._x)
            reason, more, more_linear = self._snes_solve()
            iterations, linear = iterations + more, linear + more_linear
            self._policy.end_plain_newton()
        self._policy.after_solve(reason, iterations)
        self._x.copy(self._w.x.petsc_vec)
        self._w.x.scatter_forward()
        block_norms, scaled = self._convergence.last
        return NewtonResult(converged=reason > 0, reason=_REASONS.get(reason, str(reason)),
                            iterations=iterations, linear_iterations=linear,
                            residual_norm=scaled, block_norms=tuple(float(v) for v in block_norms),
                            factorisations=self._policy.factorisations - before,
                            stagnated=self._stagnation_note(stopped))

    def _stagnation_note(self, stopped_before: int) -> str:
        """What the stagnation test stopped during this solve ("" if nothing)."""
        if self.stagnation.stopped == stopped_before or self.stagnation.last is None:
            return ""
        its, ratio = self.stagnation.last
        n = self.stagnation.stopped - stopped_before
        return (f"{n} Krylov solve(s) stopped as stagnated, the last after {its} iterations with its "
                f"residual at {ratio:.3f} of its value {self.stagnation.window} iterations earlier")

    def _snes_solve(self) -> tuple[int, int, int]:
        """One SNES solve from ``_x``: (reason, Newton iterations, linear iterations)."""
        self.snes.solve(None, self._x)
        return (self.snes.getConvergedReason(), self.snes.getIterationNumber(),
                self.snes.getLinearSolveIterations())

    def destroy(self) -> None:
        """Remove this solver's options and destroy its PETSc objects."""
        opts = PETSc.Options()
        for key in list(opts.getAll()):
            if key.startswith(self.prefix):
                opts.delValue(key)
        for obj in (self.snes, self._A, self._b, self._x, self._x0, self._start, self._Ax, self._xj, self._work,
                    *self._objects):
            obj.destroy()
