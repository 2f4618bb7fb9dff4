"""p_b minimum and the largest gap p_l - p_b per checkpoint of a run; usage: pb_history.py RUN"""
import sys, json
from pathlib import Path
import numpy as np
from mpi4py import MPI
from dolfinx import fem as dfem
from poroframe import fem
for c in sorted((Path(sys.argv[1]) / "checkpoints").glob("step-*")):
    path = c / "state.bp"
    mesh, ct, ft = fem.read_checkpoint_mesh(path, MPI.COMM_WORLD)
    Q = dfem.functionspace(mesh, ("Lagrange", 1))
    pl = dfem.Function(Q); pb = dfem.Function(Q)
    fem.read_checkpoint_function(path, pl, "p_l"); fem.read_checkpoint_function(path, pb, "p_b")
    t = json.loads((c / "checkpoint.json").read_text())["time"]
    g = pl.x.array - pb.x.array
    i = int(np.argmax(g)); X = Q.tabulate_dof_coordinates()[i] * 1e3
    print(f"{c.name} t = {t:8.3f} s  p_b min {pb.x.array.min():10.4g} Pa  gap max {g.max():10.4g} Pa at {np.round(X, 2)} mm  p_l max {pl.x.array.max():.4g}")
