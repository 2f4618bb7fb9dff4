"""tests/conftest.py under pytest-xdist, as ``make test`` runs it: the group each test runs in, a
line a test reports reaching the summary from a worker, and each worker's own JIT cache."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent

TESTS = '''
import pytest

@pytest.mark.mpi
def test_two_ranks(report):
    report("reported from a worker")

def test_one():
    pass

def test_two():
    pass
'''


def test_groups_and_reported_lines_under_two_workers(tmp_path):
    (tmp_path / "conftest.py").write_text((HERE / "conftest.py").read_text())
    (tmp_path / "test_a.py").write_text(TESTS)
    (tmp_path / "pytest.ini").write_text("[pytest]\nmarkers =\n    mpi: runs a command under mpirun -n 2\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    p = subprocess.run([sys.executable, "-m", "pytest", "-n", "2", "--dist", "loadgroup", "-v",
                        "-p", "no:cacheprovider", str(tmp_path)],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]
    assert "test_a.py::test_two_ranks@mpi" in p.stdout          # the 2-rank tests' one group
    assert "test_a.py::test_one@test_a.py" in p.stdout          # the others: their module's
    assert "test_a.py::test_two@test_a.py" in p.stdout
    assert "reported from a worker" in p.stdout.split("reported by the tests", 1)[-1]


UNMARKED = '''
import subprocess

import pytest

def test_unmarked_two_ranks():
    subprocess.run(["mpirun", "-n", "2", "true"])

def test_unmarked_one_rank():
    subprocess.run(["mpirun", "-n", "1", "--version"], capture_output=True)

@pytest.mark.mpi
def test_marked():
    subprocess.run(["mpirun", "--version"], capture_output=True)
'''


def test_an_unmarked_test_starting_two_ranks_fails(tmp_path):
    (tmp_path / "conftest.py").write_text((HERE / "conftest.py").read_text())
    (tmp_path / "test_b.py").write_text(UNMARKED)
    (tmp_path / "pytest.ini").write_text("[pytest]\nmarkers =\n    mpi: runs a command under mpirun -n 2\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    p = subprocess.run([sys.executable, "-m", "pytest", "-v", "-p", "no:cacheprovider", str(tmp_path)],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 1, p.stdout[-3000:]
    assert "test_b.py::test_unmarked_two_ranks FAILED" in p.stdout
    assert "starts 2 MPI ranks but is not marked @pytest.mark.mpi" in p.stdout
    assert "test_b.py::test_unmarked_one_rank PASSED" in p.stdout
    assert "test_b.py::test_marked PASSED" in p.stdout


def test_mpi_ranks_reads_the_launch_line():
    from tests.conftest import mpi_ranks

    assert mpi_ranks(["mpirun", "-n", "2", "python3"]) == 2
    assert mpi_ranks(["/usr/bin/mpiexec", "-np", "4", "x"]) == 4
    assert mpi_ranks(["python3", "-n", "2"]) == 1
    assert mpi_ranks("mpirun -n 2 x") == 1          # a shell string: not parsed (no shell=True here)
    assert mpi_ranks(["mpirun", "x"]) == 1


def test_each_worker_compiles_into_its_own_jit_cache():
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if not worker:
        pytest.skip("not under pytest-xdist (TEST_JOBS=1): one process, one cache")
    from dolfinx import jit

    assert Path(jit.get_options()["cache_dir"]).parts[-3:] == ("poroframe-tests", worker, "fenics")
