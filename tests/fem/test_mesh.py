"""poroframe.fem.mesh: collective helpers on more than one rank."""

import os
import subprocess
import sys

import pytest

SCRIPT = """
import numpy as np
from mpi4py import MPI
from dolfinx import mesh
from poroframe import fem
domain = mesh.create_box(MPI.COMM_WORLD, [[0.0, -1.0, 2.0], [3.0, 1.0, 5.0]], [4, 3, 5])
low, high = fem.bounding_box(domain)
local = domain.geometry.x
assert MPI.COMM_WORLD.size == 2 and local.shape[0] < 5 * 4 * 6, "the box must be split over the ranks"
boxes = MPI.COMM_WORLD.gather((low.tolist(), high.tolist()))   # one writer: no interleaved lines
if MPI.COMM_WORLD.rank == 0:
    for rank, (lo, hi) in enumerate(boxes):
        print("BOX", rank, lo, hi, flush=True)
"""


@pytest.mark.mpi
def test_bounding_box_is_the_whole_mesh_on_every_rank():
    """On 2 ranks each rank holds part of the nodes; the box is the whole mesh's on both (the
    pickled allreduce of arrays it used before raised there, breaking slices on 2 ranks)."""
    out = subprocess.run(["mpirun", "-n", "2", sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                         timeout=300, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    assert out.returncode == 0, out.stderr[-2000:]
    boxes = sorted(line.split(maxsplit=2)[1:] for line in out.stdout.splitlines() if line.startswith("BOX"))
    assert [rank for rank, _ in boxes] == ["0", "1"]
    for _, box in boxes:
        assert box == "[0.0, -1.0, 2.0] [3.0, 1.0, 5.0]"
