"""The FEniCSx environment that bin/fenicsx provides (issue 2)."""

import subprocess
import sys
from pathlib import Path

import dolfinx
import numpy as np
import pytest

from poroframe.environment import blas_vendor, loaded_blas, versions

HERE = Path(__file__).parent


def test_dolfinx_is_0_9():
    assert dolfinx.__version__.startswith("0.9.")


def test_petsc_loads_openblas_not_reference_blas():
    from petsc4py import PETSc

    # Force a dense LAPACK call through PETSc so that its BLAS is surely mapped.
    A = PETSc.Mat().createDense((8, 8), comm=PETSc.COMM_SELF)
    A.setUp()
    for i in range(8):
        A[i, i] = 2.0
    A.assemble()
    paths = loaded_blas()
    assert blas_vendor(paths) == "OpenBLAS", paths
    assert not any(p.endswith("/blas/libblas.so.3") for p in paths), paths


def test_versions_names_everything():
    v = versions()
    assert set(v) == {"poroframe", "dolfinx", "petsc", "petsc4py", "mpi", "blas"}
    assert v["petsc"].startswith("3.")
    assert "OpenBLAS" in v["blas"]
    assert all(value.isprintable() for value in v.values())     # run.json and --version are text


def _poisson_script() -> str:
    return (HERE / "mpi_poisson.py").read_text()


@pytest.mark.mpi
def test_poisson_two_ranks_equals_serial(tmp_path):
    """Same discrete solution (its L2 norm and point values) on 1 and 2 MPI ranks."""
    script = HERE / "mpi_poisson.py"
    outs = []
    for n in (1, 2):
        out = tmp_path / f"poisson{n}.txt"
        cmd = ["mpirun", "-n", str(n), sys.executable, str(script), str(out)]
        subprocess.run(cmd, check=True, timeout=300)
        outs.append(np.loadtxt(out))
    serial, parallel = outs
    assert serial[0] > 0.0
    np.testing.assert_allclose(parallel, serial, rtol=1e-10)
