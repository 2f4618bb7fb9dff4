"""The linear system of the block presets (poroframe.fem.linear): the row combination keeps the
solution, the block scaling keeps the Newton step and equalises the blocks, the
Eisenstat–Walker forcing term follows its formula, the split of the displacement block is
nodal, and a stagnated Krylov solve is stopped early."""

from __future__ import annotations

import numpy as np
import pytest
import ufl
from dolfinx import fem as dfem
from dolfinx import mesh as dmesh
from dolfinx.fem import petsc as fem_petsc
from mpi4py import MPI
from petsc4py import PETSc

from poroframe.core.phase import Field, RowCombination
from poroframe.fem.fieldsplit import Split, set_splits
from poroframe.fem.forms import compile_form
from poroframe.fem.linear import BlockScaling, ForcingTerm, Stagnation, combine_rows
from poroframe.fem.spaces import mixed_space


def _two_fields():
    domain = dmesh.create_unit_square(MPI.COMM_WORLD, 6, 6)
    fields = (Field("a", "Pa", "a"), Field("b", "Pa", "b"))
    W = mixed_space(domain, fields)
    return domain, fields, W


def _solve(a_form, L_form, bcs):
    A = fem_petsc.assemble_matrix(compile_form(a_form), bcs=bcs)
    A.assemble()
    b = fem_petsc.assemble_vector(compile_form(L_form))
    fem_petsc.apply_lifting(b, [compile_form(a_form)], bcs=[bcs])
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    fem_petsc.set_bc(b, bcs)
    ksp = PETSc.KSP().create(MPI.COMM_WORLD)
    ksp.setOperators(A)
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    x = b.duplicate()
    ksp.solve(b, x)
    return A, b, x


def test_row_combination_changes_the_rows_not_the_solution():
    """Two coupled reaction–diffusion equations: with a = −b's row added to a's, the system has
    the same solution and a's row no longer holds b's coupling term."""
    domain, fields, W = _two_fields()
    w, v = ufl.TrialFunction(W), ufl.TestFunction(W)
    (a, b), (qa, qb) = ufl.split(w), ufl.split(v)
    x = ufl.SpatialCoordinate(domain)
    dx = ufl.dx
    F = (ufl.inner(ufl.grad(a), ufl.grad(qa)) + 5.0 * ufl.inner(ufl.grad(b), ufl.grad(qa)) + a * qa
         + 5.0 * ufl.inner(ufl.grad(b), ufl.grad(qb)) + b * qb - x[0] * qa - x[1] * qb) * dx
    T = combine_rows(F, v, fields, 2, [RowCombination("b", "a", -1.0, "a -= b")])
    facets = dmesh.locate_entities_boundary(domain, 1, lambda p: np.isclose(p[0], 0.0))
    bcs = [dfem.dirichletbc(PETSc.ScalarType(0.0), dfem.locate_dofs_topological(W.sub(i), 1, facets), W.sub(i))
           for i in range(2)]
    _, _, x_plain = _solve(ufl.lhs(F), ufl.rhs(F), bcs)
    A_t, _, x_comb = _solve(ufl.lhs(T), ufl.rhs(T), bcs)
    assert np.allclose(x_plain.getArray(), x_comb.getArray(), rtol=1e-10, atol=1e-14)
    # the combined a-row has no b-stiffness left: its entries in the b columns are b's mass only
    _, dofs_a = W.sub(0).collapse()
    _, dofs_b = W.sub(1).collapse()
    A_plain = fem_petsc.assemble_matrix(compile_form(ufl.lhs(F)))
    A_plain.assemble()
    owned = W.dofmap.index_map.size_local * W.dofmap.index_map_bs
    ra = np.asarray(dofs_a)[np.asarray(dofs_a) < owned][:5]
    coupling_plain = sum(np.abs(A_plain.getValues([int(r)], list(map(int, dofs_b)))).sum() for r in ra)
    coupling_comb = sum(np.abs(A_t.getValues([int(r)], list(map(int, dofs_b)))).sum() for r in ra)
    assert coupling_comb < 0.2 * coupling_plain


def test_block_scaling_keeps_the_newton_step_and_equalises_the_blocks():
    n = 6
    A = PETSc.Mat().createAIJ([n, n], comm=MPI.COMM_SELF)
    A.setUp()
    values = np.diag([4e2, 3e2, 5e2, 2e-15, 3e-15, 1.0])   # last row: a Dirichlet row
    values[0, 3] = values[3, 0] = 1e-6
    values[1, 4] = values[4, 1] = 2e-6
    for i in range(n):
        A.setValues([i], list(range(n)), values[i])
    A.assemble()
    b = A.createVecLeft()
    b.setArray(np.array([1.0, -2.0, 0.5, 1e-15, -2e-15, 0.25]))
    exact = np.linalg.solve(values, b.getArray())
    scaling = BlockScaling([np.array([0, 1, 2]), np.array([3, 4, 5])], np.array([5]), b, MPI.COMM_SELF)
    scaling.fix(A)
    assert scaling.factors[0] == pytest.approx(1 / np.sqrt(np.exp(np.mean(np.log([4e2, 3e2, 5e2])))))
    assert scaling.factors[1] == pytest.approx(1 / np.sqrt(np.sqrt(2e-15 * 3e-15)))   # BC row left out
    As = A.copy()
    scaling.scale(As)
    d = np.abs(As.getDiagonal().getArray())
    assert np.all((d > 0.5) & (d < 2.0))           # every block's diagonal near 1, BC row exactly 1
    assert d[5] == pytest.approx(1.0)
    rhs, y = b.copy(), b.duplicate()
    scaling.presolve(None, rhs, y)
    ksp = PETSc.KSP().create(MPI.COMM_SELF)
    ksp.setOperators(As)
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    ksp.solve(rhs, y)
    scaling.postsolve(None, rhs, y)
    assert np.allclose(y.getArray(), exact, rtol=1e-12)
    assert np.allclose(rhs.getArray(), b.getArray(), rtol=1e-14)   # the caller's residual restored
    out, work = b.duplicate(), b.duplicate()
    scaling.unscaled_product(As, b, out, work)
    assert np.allclose(out.getArray(), values @ b.getArray(), rtol=1e-12)


def test_forcing_term_follows_eisenstat_walker_choice_2():
    f = ForcingTerm(minimum=1e-8, maximum=0.1, initial=1e-3)
    assert f.next(0, 1.0) == 1e-3
    assert f.next(1, 0.1) == pytest.approx(0.9 * 0.1 ** 1.618)
    eta = f.next(2, 1e-6)                         # fast convergence: small tolerance
    assert eta == pytest.approx(max(0.9 * (1e-5) ** 1.618, 1e-8))
    assert f.next(3, 1e-6) == pytest.approx(0.1)  # stagnation: capped at the maximum
    assert f.next(0, 5.0) == 1e-3                 # a new solve starts again


def test_forcing_term_does_not_oversolve_the_last_newton_iteration():
    """With the Newton tolerance as target, η ≥ margin·target/r (Kelley): near convergence the
    Krylov tolerance is loosened to what Newton still needs, never tightened."""
    plain = ForcingTerm(minimum=1e-8, maximum=0.1, initial=1e-3)
    kept = ForcingTerm(minimum=1e-8, maximum=0.1, initial=1e-3, target=1e-6, margin=0.1)
    for f in (plain, kept):
        f.next(0, 1.0)
    assert plain.next(1, 1e-5) == pytest.approx(max(0.9 * 1e-5 ** 1.618, 1e-8))
    assert kept.next(1, 1e-5) == pytest.approx(0.1 * 1e-6 / 1e-5)       # the safeguard decides
    far = ForcingTerm(minimum=1e-8, maximum=0.1, initial=1e-3, target=1e-6)
    far.next(0, 1.0)
    assert far.next(1, 0.05) == pytest.approx(0.9 * 0.05 ** 1.618)       # far from it: EW as before
    capped = ForcingTerm(minimum=1e-8, maximum=0.1, initial=1e-3, target=1e-6)
    capped.next(0, 1.0)
    assert capped.next(1, 1e-7) == 0.1                                   # never above the maximum


def test_the_displacement_split_is_nodal():
    """Interleaved x, y dofs: the IS gets block size 2 (AMG aggregates nodes)."""
    comm = MPI.COMM_SELF
    n = 8
    coords = np.repeat(np.random.default_rng(0).random((n // 2, 2)), 2, axis=0)
    comps = np.tile([0, 1], n // 2)
    ksp = PETSc.KSP().create(comm)
    A = PETSc.Mat().createAIJ([n + 2, n + 2], comm=comm)
    A.setUp()
    A.assemble()
    ksp.setOperators(A)
    pc = ksp.getPC()
    objects = set_splits(pc, [Split("u", np.arange(n), coords, comps), Split("p", np.arange(n, n + 2))],
                         0, n + 2, comm)
    u_is = [o for o in objects if isinstance(o, PETSc.IS)][0]
    assert u_is.getBlockSize() == 2
    objects2 = set_splits(PETSc.KSP().create(comm).getPC(), [Split("u", np.arange(n), coords, comps[::-1].copy())],
                          0, n, comm)
    assert [o for o in objects2 if isinstance(o, PETSc.IS)][0].getBlockSize() == 1


def test_stagnation_stops_a_flat_residual_history_only():
    Reason = PETSc.KSP.ConvergedReason
    test = Stagnation(window=5, ratio=0.99)
    flat = [test(None, k, 1.0 - 1e-9 * k) for k in range(6)]
    assert flat[:5] == [Reason.ITERATING] * 5 and flat[5] == Reason.DIVERGED_BREAKDOWN
    assert test.stopped == 1 and test.last[0] == 5 and test.last[1] == pytest.approx(1.0)
    slow = [test(None, k, 0.995 ** k) for k in range(200)]      # 2.5 % per 5 iterations: converging
    assert set(slow) == {Reason.ITERATING} and test.stopped == 1
    assert test(None, 0, 1.0) == Reason.ITERATING              # a new solve starts a new history
    assert [test(None, k, 1.0) for k in range(1, 5)] == [Reason.ITERATING] * 4


def _shift_solve(n: int, stagnation: Stagnation | None) -> tuple[int, int]:
    """FGMRES without preconditioner on the cyclic shift (A e_i = e_{i+1}), b = e_0: the residual
    stays at ‖b‖ until iteration n, the textbook stagnation of GMRES."""
    A = PETSc.Mat().createAIJ([n, n], nnz=1, comm=PETSc.COMM_SELF)
    for i in range(n):
        A.setValue((i + 1) % n, i, 1.0)
    A.assemble()
    b = A.createVecLeft()
    b.set(0.0)
    b.setValue(0, 1.0)
    b.assemble()
    x = b.duplicate()
    ksp = PETSc.KSP().create(PETSc.COMM_SELF)
    ksp.setOperators(A)
    ksp.setType("fgmres")
    ksp.getPC().setType("none")
    ksp.setTolerances(rtol=1e-8, max_it=3 * n)
    ksp.setGMRESRestart(3 * n)
    if stagnation is not None:
        ksp.addConvergenceTest(stagnation)
    ksp.solve(b, x)
    out = ksp.getIterationNumber(), ksp.getConvergedReason()
    for o in (ksp, A, b, x):
        o.destroy()
    return out


def test_stagnation_stops_gmres_early_and_leaves_petscs_own_test_working():
    its, reason = _shift_solve(120, None)
    assert its == 120 and reason > 0                       # converged, at the very end
    test = Stagnation()
    assert _shift_solve(120, test) == (test.window, PETSc.KSP.ConvergedReason.DIVERGED_BREAKDOWN)
    assert test.stopped == 1
