import sys; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
import numpy as np
from mpi4py import MPI
from petsc4py import PETSc
import common as C
comm = MPI.COMM_WORLD
scenario, model, problem = C.build("gen", 1.0, comm)
t = C.march(problem, scenario, 4, 4, comm)
problem.set_time(5, 1.0); problem.predict(1.0, False)
blocks = C.Blocks(problem); sysm = C.System(problem, scenario)
A, P, b = sysm.assemble()
dP = C.block_stats(P, blocks, sysm.bc_local)
scales = {n: 1.0/np.sqrt(dP[n]) for n in blocks.names}
D = C.scaling_vector(blocks, scales, b)
As, Ps, rhs = C.scale_system(A, P, b, blocks, sysm.bc_local, D, scales)
nsp, comps = blocks.u_nullspace()
for name, names, amg in (("u", ["u"], C.amg_u), ("p", blocks.p_names, C.amg_p), ("pl", ["p_l"], C.amg_p), ("pb", ["p_b"], C.amg_p)):
    iset = blocks.iset(names)
    M = Ps.createSubMatrix(iset, iset)
    if name == "u": M.setNearNullSpace(nsp)
    r = rhs.getSubVector(iset).copy()
    print(name, "finite rows", np.isfinite(M.norm()), "rhs", r.norm(), "diag min/max", M.getDiagonal().min(), M.getDiagonal().max())
    o = {"ksp_type": "gmres", "ksp_rtol": 1e-8, "ksp_max_it": 200, "ksp_gmres_restart": 200, "ksp_norm_type": "unpreconditioned", "ksp_pc_side": "right"}
    amg("", o)
    pre = f"t{name}_"
    po = PETSc.Options()
    for k, v in o.items(): po[pre + k] = v
    ksp = PETSc.KSP().create(comm); ksp.setOptionsPrefix(pre); ksp.setOperators(M); ksp.setFromOptions()
    x = r.duplicate()
    ksp.solve(r, x)
    print(name, "its", ksp.getIterationNumber(), "reason", ksp.getConvergedReason(), "pcfail", ksp.getPC().getFailedReason() if hasattr(ksp.getPC(),'getFailedReason') else None)
