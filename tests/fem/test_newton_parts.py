"""The parts of the Newton solver (poroframe.fem.reuse, .convergence) on their own, and the
names poroframe.fem re-exports."""

from __future__ import annotations

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from poroframe import fem
from poroframe.fem.convergence import BlockConvergence
from poroframe.fem.reuse import Reuse, ReusePolicy
from poroframe.fem.solvers import PRESETS, petsc_options

Reason = PETSc.SNES.ConvergedReason


def test_every_exported_name_resolves():
    assert sorted(set(fem.__all__)) == sorted(fem.__all__)
    for name in fem.__all__:
        assert getattr(fem, name) is not None, name
    assert callable(fem.jit) and fem.NewtonSolver.__module__ == "poroframe.fem.newton"


def test_without_reuse_every_jacobian_rebuilds():
    policy = ReusePolicy(Reuse("none"))
    for _ in range(3):
        assert policy.rebuild_due()
        policy.built()
    policy.after_linear_solve(10**6)
    assert policy.factorisations == 3


def test_a_kept_preconditioner_is_rebuilt_by_its_rules():
    policy = ReusePolicy(Reuse("preconditioner", max_linear_iterations=30, max_newton_iterations=4,
                               dt_ratio=2.0))
    policy.set_dt(1.0)
    assert policy.rebuild_due()                 # none built yet
    policy.built()
    assert not policy.rebuild_due()
    policy.set_dt(1.9)                          # within the ratio
    assert not policy.rebuild_due()
    policy.set_dt(0.4)                          # 1.0 / 0.4 > 2
    assert policy.rebuild_due()
    policy.built()
    policy.after_linear_solve(30)
    assert not policy.rebuild_due()
    policy.after_linear_solve(31)               # GMRES needed too many iterations
    assert policy.rebuild_due()
    policy.built()
    policy.after_solve(reason=2, iterations=4)
    assert not policy.rebuild_due()
    policy.after_solve(reason=2, iterations=5)  # too many Newton iterations
    assert policy.rebuild_due()
    policy.built()
    policy.after_solve(reason=-5, iterations=1)  # failed
    assert policy.rebuild_due()
    policy.built()
    policy.begin_plain_newton()
    assert policy.rebuild_due()
    policy.built()
    assert policy.rebuild_due()                 # every iteration while retrying
    policy.end_plain_newton()
    assert policy.rebuild_due()                 # and once more after the retry
    policy.built()
    assert not policy.rebuild_due() and policy.factorisations == 7


def test_a_lagged_jacobian_is_reassembled_every_lag_th_iteration_unless_retrying():
    policy = ReusePolicy(Reuse("preconditioner", jacobian_lag=2))
    assert [policy.lags(it) for it in range(5)] == [False, True, False, True, False]
    policy.begin_plain_newton()
    assert not any(policy.lags(it) for it in range(5))     # the retry: a Jacobian every iteration
    policy.end_plain_newton()
    assert policy.lags(1)
    assert not any(ReusePolicy(Reuse("preconditioner")).lags(it) for it in range(5))   # lag 1


def convergence(**kw):
    args = dict(rtol=1e-6, atol=0.0, stol=0.0, max_iterations=5, force_iteration=True, divergence=1e10)
    args.update(kw)
    return BlockConvergence([np.array([0]), np.array([1])], MPI.COMM_SELF, **args)


def never():
    raise AssertionError("not needed at this iteration")


def test_block_convergence_reasons():
    c = convergence()
    assert c.test(0, np.array([np.nan, 1.0]), never, never) == Reason.DIVERGED_FNORM_NAN
    assert c.test(0, np.zeros(2), never, never) == Reason.CONVERGED_FNORM_ABS
    assert c.test(0, np.array([1.0, 1e-9]), never, never) == Reason.ITERATING   # forced
    np.testing.assert_array_equal(c.reference, [1.0, 1e-9])
    assert c.last[1] == 1.0
    # each block against its own reference (the coupling terms may raise it)
    assert c.test(1, np.array([1e-7, 1e-14]), lambda: np.array([0.0, 1e-7]), never) \
        == Reason.CONVERGED_FNORM_RELATIVE
    assert c.test(1, np.array([1e-7, 1e-14]), lambda: np.zeros(2), never) == Reason.ITERATING
    assert c.test(5, np.array([1e-3, 1e-3]), lambda: np.zeros(2), never) == Reason.DIVERGED_MAX_IT
    assert c.test(1, np.array([1e11, 0.0]), lambda: np.zeros(2), never) == Reason.DIVERGED_DTOL


def test_block_convergence_by_the_update():
    c = convergence(stol=1e-8, force_iteration=False)
    c.test(0, np.array([1.0, 1.0]), never, never)
    update = lambda: (np.array([1e-9, 1e-9]), np.array([1.0, 1.0]))
    assert c.test(1, np.array([0.5, 0.5]), lambda: np.zeros(2), update) == Reason.CONVERGED_SNORM_RELATIVE


def test_the_increment_test_holds_back_a_step_whose_update_is_large_against_its_change():
    """With increment_rtol a step that passes the residual (or update) test has converged only when
    every block's Newton update is within increment_rtol of its change over the step, or within
    INCREMENT_FLOOR of its solution (a block the step hardly changes)."""
    c = convergence(increment_rtol=1e-3, force_iteration=False)
    c.test(0, np.array([1.0, 1.0]), never, never)
    small = np.array([1e-7, 1e-7])                   # passes rtol = 1e-6 against the reference 1
    update = lambda: (np.array([1e-4, 1e-9]), np.array([1.0, 1.0]))   # (|dx|, |x|) per block
    # block 0 changed by 1e-2 over the step: an update of 1e-4 is 1e-2 of it, above 1e-3
    assert c.test(1, small, lambda: np.zeros(2), update, lambda: np.array([1e-2, 1e-2])) == Reason.ITERATING
    # the same update against a change of 0.2: within 1e-3 of it
    assert c.test(2, small, lambda: np.zeros(2), update, lambda: np.array([0.2, 1e-2])) \
        == Reason.CONVERGED_FNORM_RELATIVE
    # a block that does not change passes when its update is round-off against its solution
    still = lambda: (np.array([1e-4, 1e-11]), np.array([1.0, 1.0]))
    assert c.test(3, small, lambda: np.zeros(2), still, lambda: np.array([0.2, 0.0])) \
        == Reason.CONVERGED_FNORM_RELATIVE
    assert c.test(4, small, lambda: np.zeros(2), update, lambda: np.array([0.2, 0.0])) == Reason.ITERATING
    # not converged at the last iteration allowed: diverged, not accepted
    assert c.test(5, small, lambda: np.zeros(2), update, lambda: np.array([1e-2, 1e-2])) == Reason.DIVERGED_MAX_IT
    # the residual test still decides first: a large residual is not converged whatever the update
    assert c.test(1, np.array([0.5, 0.5]), lambda: np.zeros(2), update, never) == Reason.ITERATING


def test_without_increment_rtol_the_increment_is_never_asked_for():
    c = convergence(force_iteration=False)
    c.test(0, np.array([1.0, 1.0]), never, never, never)
    assert c.test(1, np.array([1e-7, 1e-7]), lambda: np.zeros(2), never, never) == Reason.CONVERGED_FNORM_RELATIVE


def test_the_stol_and_increment_tests_share_one_update():
    calls = []
    c = convergence(stol=1e-8, increment_rtol=1e-3, force_iteration=False)
    c.test(0, np.array([1.0, 1.0]), never, never)

    def update():
        calls.append(1)
        return np.array([1e-9, 1e-9]), np.array([1.0, 1.0])
    assert c.test(1, np.array([0.5, 0.5]), lambda: np.zeros(2), update, lambda: np.array([1.0, 1.0])) \
        == Reason.CONVERGED_SNORM_RELATIVE
    assert len(calls) == 1


def test_presets_and_overrides():
    solver = {"preset": "direct", "line_search": "basic", "max_iterations": 25,
              "linear_solver": "mumps", "linear_rtol": 1e-10}
    for preset in PRESETS:
        options = petsc_options(dict(solver, preset=preset), {"ksp_type": "cg"})
        assert options["snes_max_it"] == 26 and options["ksp_type"] == "cg"
    assert petsc_options(dict(solver, preset="chord")) == petsc_options(solver)
    with pytest.raises(ValueError, match="unknown solver preset"):
        petsc_options(dict(solver, preset="multigrid"))
