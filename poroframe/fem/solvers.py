"""Solver presets: the linear-solver stack of each Newton iteration, chosen by name in a
scenario's ``[solver] preset``; ``[solver.petsc]`` options are applied over the preset's.

=============  ====================================================================================
``direct``     the published solver: a new Jacobian and a new LU factorisation every Newton
               iteration (``preonly`` + LU). The reference for accuracy; the slowest on big meshes.
``lagged``     a new Jacobian every iteration as the operator of right-preconditioned GMRES; the LU
               factorisation is kept across iterations and steps as its preconditioner and rebuilt
               only when GMRES needs more than ``max_linear_iterations``, a step needs more than
               ``refactor_newton`` iterations, or Δt changed by more than ``refactor_dt_ratio``.
               Newton converges as with ``direct`` (the linear solves are exact to ``linear_rtol``).
``chord``      the Jacobian and its factorisation are both kept (the chord / modified Newton
               method): each iteration costs one residual and one triangular solve; Newton converges
               linearly, and the Jacobian is rebuilt under the same rules as ``lagged``.
``fieldsplit`` no factorisation of the displacement, the bulk of the unknowns (about 92 % on the
               phalanx): the choice for big meshes and many ranks. FGMRES on the block system
               with a multiplicative (block lower-triangular) fieldsplit preconditioner: one
               smoothed-aggregation AMG V-cycle (GAMG, block size = space dimension, rigid-body
               near-nullspace, one local symmetric SOR sweep as smoother) on the displacement
               block ``u`` (the vector fields), an LU factorisation (``linear_solver``) of the
               pressure block ``p`` (the scalar fields together; BoomerAMG there failed on
               some states of big meshes, see the preset's options). The linear system is
               built for it (see :mod:`poroframe.fem.linear`):
               the phases' row combinations (the p_l row becomes the interstitial-fluid
               balance, whose block is not indefinite), the preconditioning matrix P = J + the
               phases' preconditioner terms (the fixed-stress mass), and a constant per-block
               diagonal scaling, so that Krylov tolerances weigh every block alike. Inexact
               Newton: the Krylov tolerance follows the block residual (Eisenstat–Walker, choice
               2, between ``linear_rtol`` and 0.1); the AMG hierarchies are kept across
               iterations and steps and rebuilt under the ``lagged`` rules; a solve's first
               Jacobian is also its second iteration's (:data:`JACOBIAN_LAG`; a retried
               solve evaluates it at every iteration).
``auto``       ``chord`` on a mesh of fewer than :data:`AUTO_CELLS` cells, ``fieldsplit`` on bigger
               ones (benchmarks/results/scaling_refined.md: on the 35k-cell refined mesh
               fieldsplit takes 8.9 s/step on 2 ranks against chord's 16.9, with 2.8× less memory
               and a better speed-up; on the 1.7k-cell shipped meshes chord is faster); the
               preset used is recorded in run.json.
=============  ====================================================================================

Whatever the preset, a failed solve with a kept preconditioner (or a diverging chord iteration)
is retried once as plain Newton — a fresh Jacobian and preconditioner at every iteration —
before it counts as failed.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

PRESETS = ("direct", "lagged", "chord", "fieldsplit")
AUTO = "auto"
AUTO_CELLS = 10_000   # cells from which ``auto`` takes fieldsplit: fieldsplit is 1.9x faster than chord
                      # at 35k cells (benchmarks/results/scaling_refined.md), chord faster at 1.7k

# how the Newton solver keeps its preconditioner (see fem.Reuse)
REUSE = {"direct": "none", "lagged": "preconditioner", "chord": "jacobian", "fieldsplit": "preconditioner"}

# Newton iterations per Jacobian assembly within a solve (fem.Reuse.jacobian_lag): fieldsplit's
# step takes 1.7-1.8 Newton iterations, and the first one's Jacobian serves the second as the
# Krylov operator (refined mesh, 0-60 s of Set1: Jacobian assemblies -30 %, Newton iterations
# 54 -> 56; docs/solvers.md)
JACOBIAN_LAG = {"fieldsplit": 2}

# the presets whose linear system is built for a block preconditioner: row combinations,
# preconditioner terms, block scaling and an inexact (Eisenstat–Walker) Krylov tolerance
BLOCK = frozenset({"fieldsplit"})


def resolve(preset: str, cells: int | None) -> str:
    """The preset a run on a mesh of ``cells`` cells uses (``auto`` decided by the mesh size;
    None: not known yet, fieldsplit's options stand for auto's)."""
    if preset != AUTO:
        return preset
    return "chord" if cells is not None and cells < AUTO_CELLS else "fieldsplit"


def petsc_options(solver: Mapping[str, Any], overrides: Mapping[str, Any] = {}, cells: int | None = None) -> dict:
    """PETSc options (without prefix) of the validated ``[solver]`` table on a mesh of ``cells``
    cells, then ``overrides``."""
    preset = resolve(solver["preset"], cells)
    if preset not in _LINEAR:  # validated by the scenario; here for a caller that builds the table itself
        raise ValueError(f"unknown solver preset {preset!r}; allowed: {', '.join(PRESETS)}")
    options: dict[str, Any] = {
        "snes_type": "newtonls", "snes_linesearch_type": solver["line_search"],
        # convergence is decided block-wise by fem.NewtonSolver; SNES's own limit is a backstop
        "snes_max_it": solver["max_iterations"] + 1,
    }
    options.update(_LINEAR[preset](solver))
    options.update(overrides)
    return options


def _lu(solver: Mapping[str, Any]) -> dict:
    return {"pc_type": "lu", "pc_factor_mat_solver_type": solver["linear_solver"]}


def _krylov(solver: Mapping[str, Any]) -> dict:
    return {"ksp_rtol": solver["linear_rtol"], "ksp_atol": 0.0, "ksp_pc_side": "right",
            "ksp_max_it": 500, "ksp_gmres_restart": 150}


def _direct(solver: Mapping[str, Any]) -> dict:
    """One LU solve per linear system (direct and chord)."""
    return {"ksp_type": "preonly", **_lu(solver)}


def _lagged(solver: Mapping[str, Any]) -> dict:
    """GMRES preconditioned by a (kept) LU factorisation."""
    return {"ksp_type": "gmres", **_krylov(solver), **_lu(solver)}


def _fieldsplit(solver: Mapping[str, Any]) -> dict:
    """FGMRES with one multiplicative fieldsplit sweep u | p: one AMG V-cycle on u, LU on p (see
    the module docstring; benchmarks/results/solver_research.md for the measurements behind it)."""
    return {
        "ksp_type": "fgmres", **_krylov(solver), "ksp_norm_type": "unpreconditioned",
        "ksp_max_it": 300, "ksp_gmres_restart": 100,
        "pc_type": "fieldsplit", "pc_fieldsplit_type": "multiplicative",
        "fieldsplit_u_ksp_type": "preonly", "fieldsplit_u_pc_type": "gamg",
        "fieldsplit_u_pc_gamg_type": "agg", "fieldsplit_u_pc_gamg_threshold": 0.02,
        "fieldsplit_u_pc_gamg_aggressive_coarsening": 1,
        # one local symmetric SOR sweep per smoothing: +6 % Krylov iterations against Chebyshev(4)
        # + Jacobi, at 60 % of the cost per V-cycle (docs/solvers.md)
        "fieldsplit_u_mg_levels_ksp_type": "richardson", "fieldsplit_u_mg_levels_pc_type": "sor",
        "fieldsplit_u_mg_levels_ksp_max_it": 1,
        # the pressures exactly, by LU of their (scaled) block: BoomerAMG on it, with one V-cycle
        # or three, failed outright on states of the 237k-cell L8 mesh (FGMRES made no progress
        # in 300 iterations, twice, then the step was halved: 10-13 min lost each time), where
        # LU converges in 8 iterations; LU costs the same time there (two steps from one state:
        # 19/41 Krylov, 60/55 s against three V-cycles' 22/41, 59/54 s), and on the refined mesh
        # 656 s against 672 s over the full protocol with 2 % more memory (894 against 874 MB per
        # rank). The block is 2 of the ~25 unknowns per vertex (8 % of L8's), so its
        # factorisation stays small next to the displacement's AMG (docs/solvers.md;
        # benchmarks/results/space_time_findings.md)
        "fieldsplit_p_ksp_type": "preonly", **{f"fieldsplit_p_{k}": v for k, v in _lu(solver).items()},
    }


# the linear-solver options of each preset
_LINEAR: dict[str, Callable[[Mapping[str, Any]], dict]] = {
    "direct": _direct, "lagged": _lagged, "chord": _direct, "fieldsplit": _fieldsplit}
