"""Versions of the numerical stack actually loaded (for ``--version`` and ``run.json``)."""

from __future__ import annotations

import os


def loaded_blas() -> list[str]:
    """Shared objects of BLAS/LAPACK mapped into this process, resolved to real paths.

    Reads ``/proc/self/maps`` after PETSc is imported, so it names the library the dynamic
    linker really picked (through Debian's alternatives), not the one that was asked for.
    """
    found: list[str] = []
    try:
        with open("/proc/self/maps", encoding="utf-8") as maps:
            for line in maps:
                path = line.split()[-1] if "/" in line else ""
                name = os.path.basename(path)
                if ("blas" in name or "lapack" in name or "mkl" in name) and path not in found:
                    found.append(path)
    except OSError:
        return ["unknown (no /proc/self/maps)"]
    return found or ["none loaded yet"]


def blas_vendor(paths: list[str]) -> str:
    """A short name for the BLAS implementation among ``paths``."""
    joined = " ".join(paths).lower()
    for key, name in (("openblas", "OpenBLAS"), ("mkl", "MKL"), ("blis", "BLIS"),
                      ("atlas", "ATLAS")):
        if key in joined:
            return name
    return "reference BLAS" if "blas" in joined else "unknown"


def versions() -> dict[str, str]:
    """Versions of poroframe and of the stack underneath it, as strings."""
    import dolfinx
    from mpi4py import MPI
    import petsc4py
    from petsc4py import PETSc

    import poroframe

    blas = loaded_blas()
    return {
        "poroframe": poroframe.__version__,
        "dolfinx": dolfinx.__version__,
        "petsc": "%d.%d.%d" % PETSc.Sys.getVersion(),
        "petsc4py": petsc4py.__version__,
        "mpi": MPI.Get_library_version().replace("\x00", "").splitlines()[0].strip(),   # C string padding
        "blas": f"{blas_vendor(blas)} ({', '.join(blas)})",
    }
