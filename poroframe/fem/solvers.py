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
``fieldsplit`` a block preconditioner for FGMRES on the displacement block ``u`` (the vector
               fields) and the pressure block ``p`` (the scalar fields): full Schur-complement
               factorisation, with inner GMRES solves of ``u`` preconditioned by smoothed-aggregation
               AMG (GAMG) with the rigid-body near-nullspace, and of the Schur complement
               preconditioned by BoomerAMG on A_pp − A_pu diag(A_uu)⁻¹ A_up (``selfp``). No
               factorisation: memory grows linearly with the mesh, the choice for big meshes and
               many ranks. (Cheaper variants — upper factorisation, preonly inner solves — did not
               converge on the phalanx, whose pressure blocks differ from the displacement block by
               15 orders of magnitude in SI units.)
=============  ====================================================================================

Whatever the preset, a failed solve with a kept preconditioner (or a diverging chord iteration)
is retried once as plain Newton — a fresh Jacobian and preconditioner at every iteration —
before it counts as failed.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

PRESETS = ("direct", "lagged", "chord", "fieldsplit")

# how the Newton solver keeps its preconditioner (see fem.Reuse)
REUSE = {"direct": "none", "lagged": "preconditioner", "chord": "jacobian", "fieldsplit": "preconditioner"}


def petsc_options(solver: Mapping[str, Any], overrides: Mapping[str, Any] = {}) -> dict:
    """PETSc options (without prefix) of the validated ``[solver]`` table, then ``overrides``."""
    preset = solver["preset"]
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
    """FGMRES with the full Schur-complement block preconditioner (see the module docstring)."""
    return {
        "ksp_type": "fgmres", **_krylov(solver),
        "pc_type": "fieldsplit", "pc_fieldsplit_type": "schur",
        "pc_fieldsplit_schur_fact_type": "full", "pc_fieldsplit_schur_precondition": "selfp",
        "fieldsplit_u_ksp_type": "gmres", "fieldsplit_u_ksp_rtol": 1e-6,
        "fieldsplit_u_pc_type": "gamg", "fieldsplit_u_pc_gamg_threshold": 0.02,
        "fieldsplit_p_ksp_type": "gmres", "fieldsplit_p_ksp_rtol": 1e-6,
        "fieldsplit_p_pc_type": "hypre", "fieldsplit_p_pc_hypre_type": "boomeramg",
    }


# the linear-solver options of each preset
_LINEAR: dict[str, Callable[[Mapping[str, Any]], dict]] = {
    "direct": _direct, "lagged": _lagged, "chord": _direct, "fieldsplit": _fieldsplit}
