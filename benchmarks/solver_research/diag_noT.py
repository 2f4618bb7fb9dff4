"""Why the untransformed phalanx system fails: per-split converged reasons, p_l block diagonal signs."""
import sys; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
import numpy as np
from mpi4py import MPI
from petsc4py import PETSc
import common as C
comm = MPI.COMM_WORLD
s = float(sys.argv[1]); T = int(sys.argv[2])
scenario, model, problem = C.build("gen", s, comm)
C.march(problem, scenario, 28, 4, comm, log=False)
problem.set_time(29, 1.0); problem.predict(1.0, False)
blocks = C.Blocks(problem); sysm = C.System(problem, scenario, transform=bool(T))
A, P, b = sysm.assemble()
mask = np.ones(A.getLocalSize()[0], bool); mask[sysm.bc_local] = False
d = A.getDiagonal().getArray()
for n, loc in zip(blocks.names, blocks.local):
    dd = d[loc[mask[loc]]]
    print(f"T={T} {n}: diag<0 in {np.sum(dd<0)}/{len(dd)} rows; min {dd.min():.2e} max {dd.max():.2e}")
# diagonal dominance of the p_l rows: |a_ii| vs sum_j!=i |a_ij| within p_l block and to p_b
il, ib = blocks.iset(["p_l"]), blocks.iset(["p_b"])
All = A.createSubMatrix(il, il); Alb = A.createSubMatrix(il, ib)
r1 = All.copy(); r1.abs() if hasattr(r1,'abs') else None
def rowabs(M):
    v = M.createVecLeft(); 
    M2 = M.copy(); 
    ai, aj, av = M2.getValuesCSR(); s = np.add.reduceat(np.abs(av), ai[:-1]) if len(av) else np.zeros(0)
    return s, ai, aj, av
sll, ai, aj, av = rowabs(All); slb, *_ = rowabs(Alb)
dl = All.getDiagonal().getArray()
ok = np.abs(dl) < 0.5   # exclude BC rows (diag 1)
print(f"T={T} p_l rows: median |diag| {np.median(np.abs(dl[ok])):.2e}, median row-sum |A_ll| {np.median(sll[ok]):.2e}, median row-sum |A_l,b| {np.median(slb[ok]):.2e}")
# unscaled preset with per-split converged reasons
from poroframe import solvers
o = solvers.petsc_options(dict(scenario.solver, preset="fieldsplit"))
o = {k: v for k, v in o.items() if not k.startswith("snes")}
o.update(ksp_rtol=1e-8, ksp_max_it=50, fieldsplit_u_ksp_converged_reason=None, fieldsplit_p_ksp_converged_reason=None,
         ksp_converged_reason=None, fieldsplit_p_ksp_max_it=30, fieldsplit_u_ksp_max_it=30, ksp_error_if_not_converged=0)
nsp, _ = blocks.u_nullspace()
ksp = C.make_ksp(comm, A, A, blocks, o, "dg_", nsp, "u|p")
rhs = b.copy(); rhs.scale(-1); x = rhs.duplicate()
ksp.solve(rhs, x)
print("outer", ksp.getIterationNumber(), ksp.getConvergedReason(), ksp.getPC().getFailedReason())
for k in ksp.getPC().getFieldSplitSubKSP():
    print(" sub", k.getOptionsPrefix(), k.getIterationNumber(), k.getConvergedReason(), k.getPC().getType(), k.getPC().getFailedReason())
