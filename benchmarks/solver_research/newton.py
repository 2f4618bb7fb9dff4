"""Newton–Krylov runs on the phalanx (see common.NK): Newton and Krylov iterations per step.

usage: bin/fenicsx python3 benchmarks/solver_research/newton.py --scale 0.6 --steps "7x4,1x6" --config fs_lower --ew 1 --reuse step
"""
import argparse, resource, sys, time
sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
from mpi4py import MPI
import common as C

ap = argparse.ArgumentParser()
ap.add_argument("--mesh", default="gen")
ap.add_argument("--scale", type=float, default=1.0)
ap.add_argument("--steps", default="7x4,1x4")
ap.add_argument("--config", default="fs_lower")
ap.add_argument("--ew", type=int, default=1)
ap.add_argument("--rtol-lin", type=float, default=1e-8)
ap.add_argument("--reuse", default="none")
ap.add_argument("--u-smooth", type=int, default=4)
ap.add_argument("--verbose", type=int, default=1)
args = ap.parse_args()
comm = MPI.COMM_WORLD
t0 = time.perf_counter()
scenario, model, problem = C.build(args.mesh, args.scale, comm)
ncell = comm.allreduce(problem.geometry.mesh.topology.index_map(3).size_local)
ndof = problem.W.dofmap.index_map.size_global * problem.W.dofmap.index_map_bs
C.say(comm, f"mesh {args.mesh} scale {args.scale}: {ncell} cells, {ndof} unknowns, ranks {comm.size}; "
            f"config {args.config} ew {args.ew} rtol_lin {args.rtol_lin} reuse {args.reuse} u_smooth {args.u_smooth}")
nk = C.NK(problem, scenario, args.config, bool(args.ew), args.rtol_lin, args.reuse, u_smooth=args.u_smooth)
nk.verbose = bool(args.verbose)
C.say(comm, "block scales:", {k: f"{v:.3e}" for k, v in nk.scales.items()})
t = float(problem.time.value)
tot_n = tot_k = 0
for seg in args.steps.split(","):
    dt, n = seg.split("x")
    for _ in range(int(n)):
        t += float(dt)
        ok, nn, kry, builds = nk.step(t, float(dt))
        tot_n += nn; tot_k += sum(kry)
        C.say(comm, f"t={t:6.1f} dt={float(dt):g} newton={nn} conv={ok} krylov={kry} pc_builds={builds}")
        if not ok:
            C.say(comm, "NOT CONVERGED"); sys.exit(1)
        problem.accept()
mem = comm.allreduce(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, op=MPI.MAX)
C.say(comm, f"total newton {tot_n} krylov {tot_k}; peak RSS per rank {mem:.0f} MB; wall {time.perf_counter()-t0:.0f} s (meaningless under load)")
