"""Checking a run's PETSc options before anything is written: each raw ``[solver.petsc]`` option
is given to a throwaway SNES (with its KSP and PC) on a tiny matrix, and an option PETSc refuses
(a bad value, an unknown type name) or never reads (an unknown name) becomes a message naming it.

How: the throwaway objects get the run's options under a fresh prefix; ``setFromOptions``
fails on a value PETSc cannot read, and PETSc's own record of which options were queried
(``PetscOptionsUsed``, the machinery of ``-options_left``) tells the names it never read. An
option that makes ``setFromOptions`` fail is found by trying each raw option alone over the
preset's. Options PETSc reads only when a solve is set up or viewed (sub-solvers of a fieldsplit
or block preconditioner, matrix and factorisation packages, viewers) cannot be judged this way
and are let through.
"""

from __future__ import annotations

import ctypes
import functools
import itertools
from contextlib import contextmanager
from typing import Any, Mapping

from poroframe.core.parameter import did_you_mean

# read only at set-up or solve time (sub-solvers, factor packages, viewers): not judged
DEFERRED_PREFIXES = ("fieldsplit_", "sub_", "mg_", "mat_", "redundant_", "telescope_", "ksp_view",
                     "snes_view", "pc_view", "ksp_converged_reason", "snes_converged_reason")
_ids = itertools.count()
# PETSc error codes: 56 (no support), 62/63 (bad argument / out of range), 86 (unknown type)
_WHY = {86: "unknown type name", 63: "a value PETSc cannot read for this option",
        62: "a value PETSc cannot read for this option", 56: "not supported with these settings"}


def problems(preset: Mapping[str, Any], raw: Mapping[str, Any]) -> list[tuple[str, str]]:
    """[(KEY, why)] for the raw options ``raw`` (KEY without prefix) that PETSc refuses or never
    reads when applied over the preset's options ``preset``."""
    raw = {str(k): v for k, v in raw.items()}
    if not raw:
        return []
    failed, unread = _trial({**preset, **raw}, raw)
    if failed is not None:
        out = [(key, _refused(key, value, code)) for key, value in raw.items()
               for code in [_trial({**preset, key: value}, {})[0]] if code is not None]
        return out or [(", ".join(raw), f"PETSc refuses these options together (error {failed})")]
    return [(key, "not an option SNES, KSP or PC read with these settings (an unknown name, or one the "
             "chosen preset's solvers do not use)" + did_you_mean(key, preset))
            for key in unread if not key.startswith(DEFERRED_PREFIXES)]


def _refused(key: str, value: Any, code: int) -> str:
    why = _WHY.get(code, f"PETSc error {code}")
    if isinstance(value, bool):
        why += " (a flag such as ksp_monitor is given as an empty string: ksp_monitor = \"\")"
    types = _registered_types(key) if code == 86 else []
    return f"{value!r} refused: {why}" + (f"; allowed: {', '.join(types)}" if types else "")


def _registered_types(key: str) -> list[str]:
    """The type names petsc4py knows for an option ``..._type`` of KSP, PC, SNES or its line search."""
    from petsc4py import PETSc

    kinds = (("linesearch_type", getattr(PETSc.SNES, "LineSearchType", None)), ("ksp_type", PETSc.KSP.Type),
             ("pc_type", PETSc.PC.Type), ("snes_type", PETSc.SNES.Type))
    for suffix, kind in kinds:
        if key.endswith(suffix) and kind is not None:
            return sorted({v for k, v in vars(kind).items() if not k.startswith("_") and isinstance(v, str)})
    return []


def _trial(options: Mapping[str, Any], judged: Mapping[str, Any]) -> tuple[int | None, list[str]]:
    """(PETSc's error code or None, the keys of ``judged`` PETSc did not read) of a throwaway
    SNES configured from ``options``."""
    from petsc4py import PETSc

    prefix = f"poroframe_check{next(_ids)}_"
    db = PETSc.Options()
    for key, value in options.items():
        db[prefix + key] = value
    code = None
    A = PETSc.Mat().createAIJ([4, 4], nnz=1, comm=PETSc.COMM_SELF)
    snes = PETSc.SNES().create(PETSc.COMM_SELF)
    try:
        for i in range(4):
            A[i, i] = 1.0
        A.assemble()
        snes.setOptionsPrefix(prefix)
        snes.setJacobian(None, A, A)
        with _quiet_errors():
            try:
                snes.setFromOptions()
                snes.getKSP().setFromOptions()
            except PETSc.Error as e:
                code = int(e.ierr)
        unread = [key for key in judged if _used(prefix + key) is False]
    finally:
        snes.destroy()
        A.destroy()
        for key in options:
            db.delValue(prefix + key)
    return code, unread


def _used(name: str) -> bool | None:
    """Whether PETSc read the option ``name`` (without '-'); None where that cannot be asked."""
    f = _petsc_options_used()
    if f is None:
        return None
    used = ctypes.c_int(0)
    if f(None, name.encode(), ctypes.byref(used)) != 0:
        return None
    return bool(used.value)


@functools.lru_cache(maxsize=1)
def _petsc_options_used():
    """``PetscOptionsUsed`` of the PETSc library petsc4py loaded (None if it cannot be found)."""
    from petsc4py import PETSc  # noqa: F401  (loads the library)

    try:
        with open("/proc/self/maps") as maps:
            paths = [line.split()[-1] for line in maps if "libpetsc" in line and ".so" in line]
        for path in [*dict.fromkeys(paths), None]:
            lib = ctypes.CDLL(path)
            if hasattr(lib, "PetscOptionsUsed"):
                f = lib.PetscOptionsUsed
                f.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.POINTER(ctypes.c_int)]
                f.restype = ctypes.c_int
                return f
    except OSError:
        pass
    return None


@contextmanager
def _quiet_errors():
    from petsc4py import PETSc

    PETSc.Sys.pushErrorHandler("ignore")
    try:
        yield
    finally:
        PETSc.Sys.popErrorHandler()
