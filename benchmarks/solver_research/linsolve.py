"""Linear-solver experiments on the real phalanx Jacobian J d = -F at a loaded state.

usage: bin/fenicsx python3 benchmarks/solver_research/linsolve.py --mesh gen --scale 1.0 \
          --t-load 28 --dt-load 4 --configs preset,fs_lower,...
"""
from __future__ import annotations

import argparse
import sys
import time

sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

import common as C

ap = argparse.ArgumentParser()
ap.add_argument("--mesh", default="gen")
ap.add_argument("--scale", type=float, default=1.0)
ap.add_argument("--t-load", type=float, default=28.0)
ap.add_argument("--dt-load", type=float, default=4.0)
ap.add_argument("--dt", type=float, default=1.0)
ap.add_argument("--configs", default="all")
ap.add_argument("--fs", type=float, default=1.0)
ap.add_argument("--fs-kind", default="nonsym")
ap.add_argument("--transform", type=int, default=0)
ap.add_argument("--newton-iterate", type=int, default=0, help="take J after this many exact Newton updates")
ap.add_argument("--maxit", type=int, default=300)
ap.add_argument("--view", default="")
ap.add_argument("--load-nk", type=int, default=0)
ap.add_argument("--mono", type=int, default=0)
ap.add_argument("--direct", type=int, default=2, help="0: no direct reference, 1: scaled only, 2: scaled and unscaled")
args = ap.parse_args()
comm = MPI.COMM_WORLD
t0 = time.perf_counter()
scenario, model, problem = C.build(args.mesh, args.scale, comm, mono=bool(args.mono))
ncell = comm.allreduce(problem.geometry.mesh.topology.index_map(3).size_local)
ndof = problem.W.dofmap.index_map.size_global * problem.W.dofmap.index_map_bs
C.say(comm, f"mesh {args.mesh} scale {args.scale}: {ncell} cells, {ndof} unknowns, fields "
            f"{[f.name for f in model.fields]}, ranks {comm.size}  (built in {time.perf_counter()-t0:.0f} s)")
if args.load_nk:
    nk_load = C.NK(problem, scenario, "fs_lower", True, prefix="load_")
    t = C.march_nk(nk_load, args.t_load, args.dt_load, comm)
else:
    t = C.march(problem, scenario, args.t_load, args.dt_load, comm)
t += args.dt
problem.set_time(t, args.dt)
problem.predict(args.dt, False)
blocks = C.Blocks(problem)
sysm = C.System(problem, scenario, args.fs, bool(args.transform), args.fs_kind)
A, P, b = sysm.assemble()
nsp, comps = blocks.u_nullspace()
C.say(comm, f"state t={t:g} dt={args.dt:g}; u component pattern of sorted u dofs: {comps[:9]}")

# exact Newton updates first, if asked (direct solve)
for k in range(args.newton_iterate):
    ksp = PETSc.KSP().create(comm); ksp.setOperators(A); ksp.setType("preonly")
    ksp.getPC().setType("lu"); ksp.getPC().setFactorSolverType("mumps")
    d = b.duplicate(); rhs = b.copy(); rhs.scale(-1); ksp.solve(rhs, d)
    problem.w.x.petsc_vec.axpy(1.0, d); problem.w.x.scatter_forward()
    A, P, b = sysm.assemble(); ksp.destroy()

# scales
dA = C.block_stats(A, blocks, sysm.bc_local)
dP = C.block_stats(P, blocks, sysm.bc_local)
C.say(comm, "median |diag J| per block:", {k: f"{v:.3e}" for k, v in dA.items()})
C.say(comm, "median |diag P| per block:", {k: f"{v:.3e}" for k, v in dP.items()})
# block max entries
for i, ni in enumerate(blocks.names):
    row = []
    for j, nj in enumerate(blocks.names):
        isr, isc = blocks.iset([ni]), blocks.iset([nj])
        sub = A.createSubMatrix(isr, isc)
        row.append(f"{sub.norm(PETSc.NormType.INFINITY):.2e}")
        sub.destroy()
    C.say(comm, f"  ||J[{ni},:]||_inf by column block: {row}")
F_norms = {n: np.sqrt(comm.allreduce(float(np.sum(b.getArray()[loc] ** 2)))) for n, loc in zip(blocks.names, blocks.local)}
C.say(comm, "|F| per block:", {k: f"{v:.3e}" for k, v in F_norms.items()})
scales = {n: 1.0 / np.sqrt(dP[n]) for n in blocks.names}
D = C.scaling_vector(blocks, scales, b)
As, Ps, rhs_s = C.scale_system(A, P, b, blocks, sysm.bc_local, D, scales)
dAs = C.block_stats(As, blocks, sysm.bc_local)
C.say(comm, "scaled: median |diag| per block:", {k: f"{v:.3e}" for k, v in dAs.items()})

# the Peclet-like numbers of the pressure blocks: stiffness vs the FS mass, from P - J diag
# reference: direct solve of the scaled system (MUMPS)
def direct(M, rhs):
    ksp = PETSc.KSP().create(comm); ksp.setOperators(M); ksp.setType("preonly")
    pc = ksp.getPC(); pc.setType("lu"); pc.setFactorSolverType("mumps")
    x = rhs.duplicate(); ksp.solve(rhs, x); ksp.destroy(); return x

if args.direct:
    y_ref = direct(As, rhs_s)
else:
    y_ref = rhs_s.duplicate(); y_ref.set(1.0)
d_ref = y_ref.copy(); d_ref.pointwiseMult(d_ref, D)
if args.direct > 1:
    # unscaled direct, to check that scaling does not change the answer
    rhs_u = b.copy(); rhs_u.scale(-1)
    d_ref_u = direct(A, rhs_u)
    C.say(comm, "direct scaled vs unscaled, rel diff per block:",
          {k: f"{v:.1e}" for k, v in C.block_err(d_ref_u, d_ref, blocks).items()})

KRY = {"ksp_type": "fgmres", "ksp_rtol": 1e-8, "ksp_atol": 0.0, "ksp_max_it": args.maxit,
       "ksp_gmres_restart": 300, "ksp_norm_type": "unpreconditioned"}


def cfg_preset():
    from poroframe import solvers
    o = solvers.petsc_options(dict(scenario.solver, preset="fieldsplit"))
    o = {k: v for k, v in o.items() if not k.startswith("snes")}
    o.update(ksp_rtol=1e-8, ksp_max_it=args.maxit)
    return o


def schur(fact="lower", pre="a11", u_inner="preonly", p_inner="preonly", p_split=None, p_sub="hypre"):
    o = dict(KRY)
    o.update(pc_type="fieldsplit", pc_fieldsplit_type="schur", pc_fieldsplit_schur_fact_type=fact,
             pc_fieldsplit_schur_precondition=pre)
    o["fieldsplit_u_ksp_type"] = u_inner
    if u_inner != "preonly":
        o["fieldsplit_u_ksp_rtol"] = 1e-6
    C.amg_u("fieldsplit_u_", o)
    o["fieldsplit_p_ksp_type"] = p_inner
    if p_inner != "preonly":
        o["fieldsplit_p_ksp_rtol"] = 1e-6
    if p_split is None:
        C.amg_p("fieldsplit_p_", o)
    else:   # nested fieldsplit on the pressures, by the dof ordering inside the p split
        o["fieldsplit_p_pc_type"] = "fieldsplit"
        o["fieldsplit_p_pc_fieldsplit_type"] = p_split
        for n in blocks.p_names:
            o[f"fieldsplit_p_fieldsplit_{n}_ksp_type"] = "preonly"
            C.amg_p(f"fieldsplit_p_fieldsplit_{n}_", o)
    return o


def multiplicative(kind="multiplicative", three=False):
    o = dict(KRY)
    o.update(pc_type="fieldsplit", pc_fieldsplit_type=kind)
    o["fieldsplit_u_ksp_type"] = "preonly"
    C.amg_u("fieldsplit_u_", o)
    names = blocks.p_names if three else ["p"]
    for n in names:
        o[f"fieldsplit_{n}_ksp_type"] = "preonly"
        C.amg_p(f"fieldsplit_{n}_", o)
    return o


CONFIGS = {
    # name: (options, scaled?, use P (fixed stress)?, split mode)
    "preset_unscaled": (cfg_preset, False, False, "u|p"),
    "preset_scaled": (cfg_preset, True, False, "u|p"),
    "selfp_lower_scaled": (lambda: schur("lower", "selfp"), True, False, "u|p"),
    "a11J_lower_scaled": (lambda: schur("lower", "a11"), True, False, "u|p"),
    "fs_lower_unscaled": (lambda: schur("lower", "a11"), False, True, "u|p"),
    "fs_lower": (lambda: schur("lower", "a11"), True, True, "u|p"),
    "fs_full": (lambda: schur("full", "a11"), True, True, "u|p"),
    "fs_upper": (lambda: schur("upper", "a11"), True, True, "u|p"),
    "fs_diag": (lambda: schur("diag", "a11"), True, True, "u|p"),
    "fs_lower_padd": (lambda: schur("lower", "a11", p_split="additive"), True, True, "u|p"),
    "fs_lower_pmult": (lambda: schur("lower", "a11", p_split="multiplicative"), True, True, "u|p"),
    "mult_2": (lambda: multiplicative(), True, True, "u|p"),
    "mult_3": (lambda: multiplicative(three=True), True, True, "u|p_l|p_b"),
    "add_3": (lambda: multiplicative("additive", three=True), True, True, "u|p_l|p_b"),
    "fs_lower_inner": (lambda: schur("lower", "a11", u_inner="gmres", p_inner="gmres"), True, True, "u|p"),
}
names = list(CONFIGS) if args.configs == "all" else args.configs.split(",")
ref_rhs_norm = rhs_s.norm()
for i, name in enumerate(names):
    make, scaled, use_fs, mode = CONFIGS[name]
    opts = make()
    if "fs_lower_p" in name:
        pass
    prefix = f"c{i}_"
    if args.view and name in args.view.split(","):
        opts["ksp_view"] = None
    M, Pm = (As, Ps) if scaled else (A, P)
    if not use_fs:
        Pm = M
    if scaled:
        rhs = rhs_s
    else:
        rhs = b.copy(); rhs.scale(-1)
    tt = time.perf_counter()
    try:
        ksp = C.make_ksp(comm, M, Pm, blocks, opts, prefix, nsp, mode)
        if "p_split" in str(make) or name in ("fs_lower_padd", "fs_lower_pmult"):
            # the nested split: ISs of p_l, p_b inside the p block (local numbering of the p split)
            ksp.setUp()
            sub = ksp.getPC().getFieldSplitSubKSP()[1]
            pp = sub.getPC()
            isp = blocks.iset(blocks.p_names).getIndices()
            pstart = comm.exscan(len(isp)) or 0
            for n in blocks.p_names:
                mine = blocks.iset([n]).getIndices()
                loc = np.searchsorted(isp, mine)
                pp.setFieldSplitIS((n, PETSc.IS().createGeneral((pstart + loc).astype(PETSc.IntType), comm=comm)))
            pp.setFromOptions()
        ksp.setUp()
        inner = {}
        if mode:
            for sk in ksp.getPC().getFieldSplitSubKSP():
                nm = sk.getOptionsPrefix()
                inner[nm] = 0
                def mon(k, it, rn, nm=nm):
                    if it > 0:
                        inner[nm] += 1
                sk.setMonitor(mon)
        x = rhs.duplicate(); x.set(0.0)
        ksp.solve(rhs, x)
        its, reason = ksp.getIterationNumber(), ksp.getConvergedReason()
        r = rhs.duplicate(); M.mult(x, r); r.axpy(-1.0, rhs)
        rel = r.norm() / rhs.norm()
        d = x.copy()
        if scaled:
            d.pointwiseMult(x, D)
            # true residual in scaled norm
        else:
            # the residual of the unscaled solution, measured in the scaled norm
            y = d.copy(); y.pointwiseDivide(d, D)
            rs = rhs_s.duplicate(); As.mult(y, rs); rs.axpy(-1.0, rhs_s)
            rel = (rel, rs.norm() / ref_rhs_norm)
        err = C.block_err(d, d_ref, blocks)
        fin = np.isfinite(x.norm())
        C.say(comm, f"[{name}] its={its} reason={reason} finite={fin} rel_true_res={rel} "
                    f"err_vs_direct={ {k: f'{v:.1e}' for k, v in err.items()} } inner_its={ {k.split('_')[-2]: v for k, v in inner.items() if v} }")
        ksp.destroy()
    except Exception as e:
        C.say(comm, f"[{name}] FAILED: {type(e).__name__}: {e}")
    C.clear_prefix(prefix)
C.say(comm, f"total {time.perf_counter()-t0:.0f} s")
