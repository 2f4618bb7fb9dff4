"""GAMG on the u block: iterations to 1e-8 vs set-up cost (operator complexity, set-up seconds in
the same process: only ratios mean anything under the shared load)."""
import sys, time; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
import numpy as np
from mpi4py import MPI
from petsc4py import PETSc
import common as C
comm = MPI.COMM_WORLD
s = float(sys.argv[1])
scenario, model, problem = C.build("gen", s, comm)
C.march(problem, scenario, 7, 7, comm, log=False)
problem.set_time(8, 1.0); problem.predict(1.0, False)
blocks = C.Blocks(problem); sysm = C.System(problem, scenario, transform=True)
A, P, b = sysm.assemble()
dP = C.block_stats(P, blocks, sysm.bc_local)
scales = {n: 1.0/np.sqrt(dP[n]) for n in blocks.names}
D = C.scaling_vector(blocks, scales, b)
As, Ps, rhs = C.scale_system(A, P, b, blocks, sysm.bc_local, D, scales)
nsp, comps = blocks.u_nullspace()
iset = blocks.iset(["u"])
M = Ps.createSubMatrix(iset, iset); M.setBlockSize(3); M.setNearNullSpace(nsp)
nnz0 = M.getInfo()["nz_used"]
r = M.createVecLeft(); r.setRandom()
for k, (tag, th, agg, sm) in enumerate([("agg1 th.02 sm2", 0.02, 1, 2), ("agg1 th.02 sm4", 0.02, 1, 4), ("agg1 th.05 sm3", 0.05, 1, 3),
                                         ("agg0 th.0 sm3", 0.0, 0, 3), ("agg0 th.02 sm3", 0.02, 0, 3), ("agg0 th.05 sm3", 0.05, 0, 3)]):
    o = {"ksp_type": "gmres", "ksp_rtol": 1e-8, "ksp_max_it": 300, "ksp_gmres_restart": 300, "ksp_norm_type": "unpreconditioned", "ksp_pc_side": "right"}
    C.amg_u("", o, smooth_its=sm, threshold=th, aggressive=agg)
    pre = f"gc{k}_"
    po = PETSc.Options()
    for kk, v in o.items(): po[pre + kk] = v
    ksp = PETSc.KSP().create(comm); ksp.setOptionsPrefix(pre); ksp.setOperators(M); ksp.setFromOptions()
    t0 = time.perf_counter(); ksp.setUp(); tset = time.perf_counter() - t0
    pc = ksp.getPC(); n = pc.getMGLevels()
    ops = [pc.getMGSmoother(l).getOperators()[0] for l in range(n)]
    cx = sum(o_.getInfo()["nz_used"] for o_ in ops) / nnz0
    sizes = [o_.getSize()[0] for o_ in ops]
    x = r.duplicate(); t0 = time.perf_counter(); ksp.solve(r, x); tsol = time.perf_counter() - t0
    C.say(comm, f"{tag:16s} its {ksp.getIterationNumber():3d}  levels {n} sizes {sizes}  op.complexity {cx:.2f}  setup {tset:.2f}s solve {tsol:.2f}s")
    ksp.destroy()
