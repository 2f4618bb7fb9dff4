"""The zero-pivot claim: PETSc ILU/LU on the pressure block, unscaled against scaled (IF-transformed
system, s = 1, t = 29 s), as GMRES preconditioners on that block alone."""
import sys; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
import numpy as np
from mpi4py import MPI
from petsc4py import PETSc
import common as C
comm = MPI.COMM_WORLD
scenario, model, problem = C.build("gen", 1.0, comm)
C.march(problem, scenario, 28, 7, comm, log=False)
problem.set_time(29, 1.0); problem.predict(1.0, False)
blocks = C.Blocks(problem); sysm = C.System(problem, scenario, transform=True)
A, P, b = sysm.assemble()
dP = C.block_stats(P, blocks, sysm.bc_local)
scales = {n: 1.0/np.sqrt(dP[n]) for n in blocks.names}
D = C.scaling_vector(blocks, scales, b)
As, Ps, rhs = C.scale_system(A, P, b, blocks, sysm.bc_local, D, scales)
iset = blocks.iset(blocks.p_names)
for tag, M in (("unscaled", P), ("scaled", Ps)):
    Mp = M.createSubMatrix(iset, iset)
    for pct in ("ilu", "lu"):
        r = Mp.createVecLeft(); r.setRandom()
        ksp = PETSc.KSP().create(comm); ksp.setOperators(Mp); ksp.setType("gmres")
        ksp.setTolerances(rtol=1e-8, max_it=200); ksp.getPC().setType(pct)
        ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED); ksp.setPCSide(PETSc.PC.Side.RIGHT)
        x = r.duplicate()
        try:
            ksp.solve(r, x)
            print(f"{tag:9s} {pct}: its {ksp.getIterationNumber()} reason {ksp.getConvergedReason()} pc_failed {ksp.getPC().getFailedReason()}", flush=True)
        except Exception as e:
            print(f"{tag:9s} {pct}: error {str(e)[:200]}", flush=True)
