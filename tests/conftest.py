"""Shared test hooks.

- Lines tests report into the run's closing summary (e.g. the Slurm tests' array sizes,
  resubmissions and wall times), so that a CI log shows them. They travel on the test's report
  (``user_properties``), so that they reach the summary from pytest-xdist's workers too.
- Under ``pytest -n 2 --dist loadgroup`` (``make test``): the tests that start 2 MPI ranks (marker
  ``mpi``) run one after another on one worker, and the Slurm tests (one local cluster per
  session) on one worker; every other module runs whole on one worker (its module-scoped
  fixtures, some of them whole calibrations, are computed once), the modules shared between the
  two workers (pytest-xdist hands the groups out largest first, a worker takes the next when it
  has two tests left). So at most three processes run on the two cores, never two 2-rank runs at
  once. MPI ranks there yield the core when they wait (``OMPI_MCA_mpi_yield_when_idle``) instead
  of spinning on it, and each worker has its own JIT cache (below). A test that starts
  ``mpirun -n 2`` without the ``mpi`` marker fails.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPORTED: list[str] = []

if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("OMPI_MCA_mpi_yield_when_idle", "1")
    # One JIT cache per worker (set before any test module imports dolfinx, which reads it then;
    # the runs a test starts inherit it): FFCx's cache is safe only between processes that take
    # poroframe's lock (poroframe.fem.compilation), and tests also compile through DOLFINx
    # directly; two workers compiling one form into an empty cache at once fail. XDG_CACHE_HOME
    # moves the workers' other caches (matplotlib's) with it: DOLFINx has no variable of its own.
    _cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    os.environ["XDG_CACHE_HOME"] = str(_cache / "poroframe-tests" / os.environ["PYTEST_XDIST_WORKER"])


MPI_LAUNCHERS = ("mpirun", "mpiexec")


def mpi_ranks(argv) -> int:
    """The ranks a command starts: N of ``mpirun -n N ...`` (``-np``, ``--n``, ``--np`` too), else 1."""
    argv = [str(a) for a in ([argv] if isinstance(argv, (str, bytes, os.PathLike)) else argv)]
    if not argv or Path(argv[0].split()[0]).name not in MPI_LAUNCHERS:
        return 1
    for flag, value in zip(argv, argv[1:]):
        if flag in ("-n", "-np", "--n", "--np") and value.isdigit():
            return int(value)
    return 1


@pytest.fixture(autouse=True)
def _mpi_runs_only_in_the_mpi_group(request, monkeypatch):
    """A test not marked ``mpi`` that starts ``mpirun -n 2`` (or more) fails: unmarked, it would
    run beside another worker's tests and oversubscribe the two cores. Checks the commands the
    test's own process starts, not those its subprocesses start."""
    if request.node.get_closest_marker("mpi"):
        return
    import subprocess

    start = subprocess.Popen.__init__

    def checked(self, *a, **kw):
        args = a[0] if a else kw.get("args", ())
        if mpi_ranks(args) > 1:
            raise RuntimeError(f"{request.node.nodeid} starts {mpi_ranks(args)} MPI ranks "
                               "but is not marked @pytest.mark.mpi (tests/conftest.py)")
        start(self, *a, **kw)

    monkeypatch.setattr(subprocess.Popen, "__init__", checked)


def mpi_sessions() -> set[Path]:
    """Open MPI's (PRRTE's) session directories in the temporary folder: ``prterun.HOST.PID.UID``."""
    import tempfile

    return set(Path(tempfile.gettempdir()).glob("prterun.*.*.*"))


def remove_dead_sessions(sessions) -> None:
    """Remove the session directories of mpirun processes that are gone. A killed mpirun leaves
    its own, and a later mpirun that gets the same PID (pid_max is 32768 here) fails in
    prte_init ("PMIX_ERR_EXISTS"), as a run of the whole suite once did."""
    import shutil

    for d in sessions:
        *_, pid, uid = d.name.split(".")
        if uid != str(os.getuid()):
            continue                    # another user's
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(d, ignore_errors=True)
        except (ValueError, PermissionError):
            pass


@pytest.fixture(autouse=True, scope="session")
def _no_dead_mpi_sessions():
    """Remove the Open MPI session directories of mpirun processes that are gone, before and after
    the suite: a later mpirun given the same PID fails in prte_init."""
    remove_dead_sessions(mpi_sessions())
    yield
    remove_dead_sessions(mpi_sessions())


@pytest.fixture
def report(request):
    """``report(line)``: a line for the test run's summary ("reported by the tests")."""
    return lambda line: request.node.user_properties.append(("reported", str(line)))


def group_of(item) -> str:
    """The pytest-xdist group a test runs in: ``mpi``, ``slurm`` or its module."""
    if "slurm_cluster" in getattr(item, "fixturenames", ()):
        return "slurm"
    if item.get_closest_marker("mpi"):
        return "mpi"
    return item.nodeid.split("::")[0]


@pytest.hookimpl(tryfirst=True)      # before pytest-xdist reads the groups from the marks
def pytest_collection_modifyitems(config, items):
    for item in items:
        if not item.get_closest_marker("xdist_group"):
            item.add_marker(pytest.mark.xdist_group(group_of(item)))


def pytest_runtest_logreport(report):
    if report.when == "call" or (report.when == "setup" and report.outcome != "passed"):
        REPORTED.extend(value for key, value in report.user_properties if key == "reported")


def pytest_terminal_summary(terminalreporter):
    if REPORTED:
        terminalreporter.section("reported by the tests")
        for line in REPORTED:
            terminalreporter.write_line(line)
