"""poroframe.checkpoint_format: which checkpoint of a results directory is good, read without
MPI or DOLFINx (so that a driver process never becomes an MPI process)."""

import subprocess
import sys

from poroframe import checkpoint_format as cf
from tests.helpers import good_checkpoint


def test_the_newest_good_checkpoint_is_found_past_damaged_ones(tmp_path):
    assert cf.newest_good(tmp_path) is None                           # no checkpoints at all
    root = tmp_path / cf.DIRECTORY
    good_checkpoint(root / "step-00000010", {"steps.csv": "a\n"}, time=10.0, step=10)
    good_checkpoint(root / "step-00000020", {"steps.csv": "a\nb\n"}, time=20.0, step=20)
    (root / "step-00000020" / "steps.csv").write_text("a\nc\n")       # same size, other bytes
    (root / "step-00000030").mkdir()                                  # cut off before its manifest
    found = cf.newest_good(tmp_path)
    assert found.path.name == "step-00000010" and found.manifest["time"] == 10.0
    assert found.skipped == ("step-00000030: no checkpoint.json (its write did not finish)",
                             "step-00000020: steps.csv does not match its checksum (corrupted)")


def test_a_checkpoint_missing_what_a_resume_reads_is_not_good(tmp_path):
    d = good_checkpoint(tmp_path / cf.DIRECTORY / "step-00000001", {})
    m = (d / cf.MANIFEST).read_text().replace('"stepper": {}, ', "")
    (d / cf.MANIFEST).write_text(m)
    assert cf.problem_with(d) is None                                 # its files are good
    assert cf.newest_good(tmp_path) == ("step-00000001: checkpoint.json: no entry 'stepper'",)


def test_it_imports_neither_mpi_nor_dolfinx():
    code = ("import sys; import poroframe.checkpoint_format; "
            "bad = [m for m in ('mpi4py', 'dolfinx', 'petsc4py') if m in sys.modules]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)
