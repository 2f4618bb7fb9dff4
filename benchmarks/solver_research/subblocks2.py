"""Quality of one V-cycle per block: GMRES iterations to 1e-8 on the u block (GAMG, variants) and on
the pressure block of the fixed-stress P (BoomerAMG, variants), scaled and IF-transformed system."""
import sys; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
import numpy as np
from mpi4py import MPI
from petsc4py import PETSc
import common as C
comm = MPI.COMM_WORLD
s = float(sys.argv[1])
scenario, model, problem = C.build("gen", s, comm)
C.march(problem, scenario, 28, 7, comm, log=False)
problem.set_time(29, 1.0); problem.predict(1.0, False)
blocks = C.Blocks(problem); sysm = C.System(problem, scenario, transform=True)
A, P, b = sysm.assemble()
dP = C.block_stats(P, blocks, sysm.bc_local)
scales = {n: 1.0/np.sqrt(dP[n]) for n in blocks.names}
D = C.scaling_vector(blocks, scales, b)
As, Ps, rhs = C.scale_system(A, P, b, blocks, sysm.bc_local, D, scales)
nsp, comps = blocks.u_nullspace()
def run(tag, names, setopts, bs=1, nn=False):
    iset = blocks.iset(names)
    M = Ps.createSubMatrix(iset, iset)
    if bs > 1: M.setBlockSize(bs)
    if nn: M.setNearNullSpace(nsp)
    r = M.createVecLeft(); r.setRandom(); 
    o = {"ksp_type": "gmres", "ksp_rtol": 1e-8, "ksp_max_it": 300, "ksp_gmres_restart": 300, "ksp_norm_type": "unpreconditioned", "ksp_pc_side": "right"}
    setopts(o)
    pre = f"sb{tag}_"
    po = PETSc.Options()
    for k, v in o.items(): po[pre + k] = v
    ksp = PETSc.KSP().create(comm); ksp.setOptionsPrefix(pre); ksp.setOperators(M); ksp.setFromOptions()
    x = r.duplicate(); ksp.solve(r, x)
    C.say(comm, f"{tag:40s} its {ksp.getIterationNumber():4d} reason {ksp.getConvergedReason()}")
def gamg(th=0.02, sm=2, sq=1, cheb=True):
    def f(o):
        C.amg_u("", o, smooth_its=sm); o["pc_gamg_threshold"] = th; o["pc_gamg_square_graph"] = sq
    return f
def g2(**kw):
    def f(o):
        C.amg_u("", o, smooth_its=kw.pop("sm", 2) if "sm" in kw else 2)
        o.pop("pc_gamg_square_graph", None)
        for k, v in kw.items(): o[k] = v
    return f
V = [("th.02 sm2 agg0", dict(pc_gamg_aggressive_coarsening=0)),
     ("th.05 sm2 agg0", dict(pc_gamg_aggressive_coarsening=0, pc_gamg_threshold=0.05)),
     ("th.05 sm3 agg0", dict(pc_gamg_aggressive_coarsening=0, pc_gamg_threshold=0.05, sm=3)),
     ("th.1 sm2 agg0", dict(pc_gamg_aggressive_coarsening=0, pc_gamg_threshold=0.1)),
     ("th.05 sm2 agg0 sor", dict(pc_gamg_aggressive_coarsening=0, pc_gamg_threshold=0.05, mg_levels_ksp_type="richardson", mg_levels_pc_type="sor")),
     ("th.02 sm2 agg1 (default)", dict()),
     ("th.05 sm2 agg0 esteig1.1", dict(pc_gamg_aggressive_coarsening=0, pc_gamg_threshold=0.05, mg_levels_ksp_chebyshev_esteig="0,0.05,0,1.1"))]
for tag, kw in V:
    run("u gamg null " + tag, ["u"], g2(**kw), 3, True)
for st in ():
    run(f"p (l+b) boomer HMIS ext+i th{st}", blocks.p_names, lambda o, st=st: C.amg_p("", o, st))
pass #, blocks.p_names, lambda o: o.update(pc_type="hypre", pc_hypre_type="boomeramg"))
pass #, ["p_l"], lambda o: C.amg_p("", o))
pass #, ["p_b"], lambda o: C.amg_p("", o))
pass #, blocks.p_names, lambda o: o.update(pc_type="gamg"))
