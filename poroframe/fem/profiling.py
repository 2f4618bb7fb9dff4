"""Time spent in the phases of the Newton solves (assembly, preconditioner set-up, linear
solves), from PETSc's event log."""

from __future__ import annotations

from petsc4py import PETSc

_EVENTS = {"residual": "SNESFunctionEval", "jacobian": "SNESJacobianEval", "pc_setup": "PCSetUp",
           "linear_solve": "KSPSolve"}


def start_profiling() -> None:
    """Start PETSc's event log (cheap); :func:`profile` then reads the time per phase."""
    PETSc.Log.begin()


def profile() -> dict[str, float]:
    """Seconds spent so far on this rank in residual and Jacobian assembly, preconditioner
    set-up (LU factorisation, AMG hierarchy) and linear solves (Krylov iterations and
    triangular solves; PETSc's KSPSolve event does not include PCSetUp)."""
    return {k: PETSc.Log.Event(v).getPerfInfo()["time"] for k, v in _EVENTS.items()}
