"""Scratch: build the real phalanx problem through poroframe and the linear-solver pieces
(fixed-stress preconditioning matrix, per-block scaling, fieldsplit KSPs).

Run through bin/fenicsx of a checkout of commit aef69dc (see README.md).
"""
from __future__ import annotations

import sys
import time

import numpy as np
import ufl
from dolfinx import fem as dfem
from dolfinx.fem import petsc as fem_petsc
from mpi4py import MPI
from petsc4py import PETSc
from dolfinx.fem import petsc as fem_petsc

from poroframe import fem as pfem
from poroframe.model import prepare
from poroframe.plugin import load_registry
from poroframe.problem import Problem
from poroframe.run import petsc_options
from poroframe.scenario import load

SCENARIO = "scenarios/phalanx_set1_draft.toml"
REFINED = str(__import__("pathlib").Path(__file__).resolve().parents[2] / "data" / "meshes" / "phalanx_refined.msh")
DERIV = "vascular.porosity_derivative"
POROS = "vascular.porosity"


def say(comm, *a):
    if comm.rank == 0:
        print(*a, flush=True)


def build(mesh: str = "gen", scale: float = 1.0, comm=MPI.COMM_WORLD, extra=(), mono=False):
    registry = load_registry()
    ov = ["solver.preset=direct", "checkpoint.every_steps=0"]
    if mesh == "refined":
        ov += [f'geometry.mesh_file="{REFINED}"']
    else:
        ov += [f"geometry.size_probe={0.5e-3 * scale}", f"geometry.size_inlet={1.0e-3 * scale}",
               f"geometry.size_far={1.5e-3 * scale}"]
    if mono:      # the phalanx without the vascular phase: u, p_l (incompressible, no storage)
        from poroframe.scenario import apply_overrides, parse, read_toml
        raw = read_toml(SCENARIO)
        raw, over = apply_overrides(raw, ov + list(extra))
        del raw["phases"]["vascular"]
        for tab in raw["boundary"].values():
            tab.pop("p_b", None)
        for k in ("ldf_pct", "ldf_z_pct", "eps_b_ldf"):
            raw["probes"].pop(k)
        raw["output"]["fields"] = ["u"]
        scenario = parse(raw, SCENARIO, registry, over)
    else:
        scenario = load(SCENARIO, registry, ov + list(extra))
    model = prepare(scenario, registry)
    geometry = registry.geometries[scenario.geometry.kind].build(comm, scenario.geometry.parameters)
    problem = Problem(model, geometry, petsc_options(scenario))
    return scenario, model, problem


def march(problem, scenario, t_end, dt, comm, log=True):
    """Backward-Euler steps with the problem's own (direct) Newton solver."""
    t = float(problem.time.value)
    while t < t_end - 1e-9:
        h = min(dt, t_end - t)
        t += h
        problem.set_time(t, h)
        problem.predict(h, False)
        r = problem.solve(0, t)
        problem.accept()
        if log:
            say(comm, f"  load step t={t:g} dt={h:g} newton={r.iterations}")
    return t


class Blocks:
    """Dofs of each field (local indices of the mixed space, owned only) and global ISs."""

    def __init__(self, problem):
        self.problem = problem
        W = problem.W
        self.comm = problem.comm
        imap = W.dofmap.index_map
        self.owned = imap.size_local * W.dofmap.index_map_bs
        self.start = imap.local_range[0] * W.dofmap.index_map_bs
        self.names = [f.name for f in problem.model.fields]
        self.local = []
        for name in self.names:
            _, dofs = problem.field_function(name)
            d = np.sort(np.asarray(dofs, dtype=np.int64))
            self.local.append(d[d < self.owned])
        self.iu = self.names.index("u")
        self.p_names = [n for n in self.names if n != "u"]

    def iset(self, names):
        idx = np.sort(np.concatenate([self.local[self.names.index(n)] for n in names]))
        return PETSc.IS().createGeneral((self.start + idx).astype(PETSc.IntType), comm=self.comm)

    def u_nullspace(self):
        """Rigid-body modes on the sorted owned u dofs (same order as iset(['u']))."""
        V, dofs = self.problem.field_function("u")
        gdim = self.problem.measures.gdim
        x, c = pfem.dof_coordinates(V, gdim)
        dofs = np.asarray(dofs, dtype=np.int64)
        order = np.argsort(dofs)
        keep = order[dofs[order] < self.owned]
        return pfem._rigid_body_modes(x[keep], c[keep], self.comm), c[keep]


def jacobian_forms(problem, scenario, fs_factor=1.0, transform=False, fs_kind="nonsym"):
    """(F, J, P) UFL forms of the mixed problem.

    transform: test the residual with v' = (w, q_l, q_b - q_l), i.e. the p_l row becomes
    the mixture balance minus the blood balance (the IF balance).
    P = J + fs_factor * sum_ij beta_i alpha_j / (K_dr dt) * p_j q_i (vertex-lumped mass).
    """
    W = problem.W
    F = problem.residual
    w = problem.w
    v = ufl.TestFunction(W)
    names = [f.name for f in problem.model.fields]
    if transform and "p_b" in names:
        # components of v: u (3), p_l, p_b in field order
        comps = [v[i] for i in range(v.ufl_shape[0])]
        off = {}
        k = 0
        for f in problem.model.fields:
            n = 3 if f.shape == "vector" else 1
            off[f.name] = k
            k += n
        comps[off["p_b"]] = comps[off["p_b"]] - comps[off["p_l"]]
        vt = ufl.as_vector(comps)
        F = ufl.replace(F, {v: vt})
    du = ufl.TrialFunction(W)
    J = ufl.derivative(F, w, du)
    # fixed-stress terms
    E = scenario.raw["phases"]["solid"]["E"]
    nu = scenario.raw["phases"]["solid"]["nu"]
    mu, lmbda = E / (2 * (1 + nu)), E * nu / ((1 + nu) * (1 - 2 * nu))
    gdim = problem.measures.gdim
    Kdr = lmbda + 2 * mu / gdim
    mono = "p_b" not in names
    st = problem.state.restricted(() if mono else (DERIV, POROS, "interstitium.solid_pressure"), "scratch")
    fields = ufl.split(w)
    p = dict(zip(names, fields))
    trial = dict(zip(names, ufl.split(du)))
    test = dict(zip(names, ufl.split(v)))
    if not mono:
        eb = st.law(POROS)
        cep = st.law(DERIV)
    if not mono:
        gapterm = cep * (p["p_b"] - p["p_l"])
        alpha = {"p_l": 1 - eb + gapterm, "p_b": eb - gapterm}
        beta = {"p_l": 1.0, "p_b": eb}
        if transform:
            beta = {"p_l": 1.0 - eb, "p_b": eb}
    else:
        alpha, beta = {"p_l": 1.0}, {"p_l": 1.0}
    if fs_kind == "sym":
        beta = dict(alpha)
    dxl = problem.measures.dx(metadata={"quadrature_rule": "vertex", "quadrature_degree": 1})
    dt = problem.dt
    mass = 0
    for i in alpha:
        for j in alpha:
            mass += fs_factor * beta[i] * alpha[j] / (Kdr * dt) * trial[j] * test[i] * dxl
    P = J + mass if fs_factor else J
    return F, J, P, Kdr


class System:
    """Assembled F, J, P at the current state (w), with the problem's BCs."""

    def __init__(self, problem, scenario, fs_factor=1.0, transform=False, fs_kind="nonsym"):
        F, J, P, self.Kdr = jacobian_forms(problem, scenario, fs_factor, transform, fs_kind)
        comm = problem.comm
        self.L = pfem.jit(comm, lambda: dfem.form(F))
        self.a = pfem.jit(comm, lambda: dfem.form(J))
        self.ap = pfem.jit(comm, lambda: dfem.form(P))
        self.problem = problem
        self.bcs = problem.bcs
        self.A = fem_petsc.create_matrix(self.a)
        self.P = fem_petsc.create_matrix(self.ap)
        self.b = fem_petsc.create_vector(self.L)
        bcd = np.unique(np.concatenate([bc.dof_indices()[0] for bc in self.bcs]))
        self.bc_local = bcd[bcd < problem.W.dofmap.index_map.size_local * problem.W.dofmap.index_map_bs]

    def assemble(self):
        x = self.problem.w.x.petsc_vec
        with self.b.localForm() as bl:
            bl.set(0.0)
        fem_petsc.assemble_vector(self.b, self.L)
        fem_petsc.apply_lifting(self.b, [self.a], bcs=[self.bcs], x0=[x], alpha=-1.0)
        self.b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem_petsc.set_bc(self.b, self.bcs, x, -1.0)
        for M, a in ((self.A, self.a), (self.P, self.ap)):
            M.zeroEntries()
            fem_petsc.assemble_matrix(M, a, bcs=self.bcs)
            M.assemble()
        return self.A, self.P, self.b      # b = F (residual); solve J d = -F


def block_stats(M, blocks, bc_local):
    """median |diag| per block (BC rows excluded), and max |entry| of each (i,j) block."""
    d = M.getDiagonal().getArray()
    mask = np.ones(len(d), bool)
    mask[bc_local] = False
    out = {}
    for n, loc in zip(blocks.names, blocks.local):
        dd = np.abs(d[loc[mask[loc]]])
        dd = np.concatenate(blocks.comm.allgather(dd))      # one constant for all ranks
        out[n] = float(np.median(dd)) if len(dd) else 1.0
    return out


def scaling_vector(blocks, scales, template):
    """Vector holding, on each block's dofs, that block's constant."""
    s = template.duplicate()
    arr = s.getArray()
    for n, loc in zip(blocks.names, blocks.local):
        arr[loc] = scales[n]
    return s


def scale_system(A, P, b, blocks, bc_local, D, dscale):
    """A <- D A D, P <- D P D, rhs for the scaled unknowns y (d = D y); BC rows: diag 1,
    rhs = (g - x)/D.  Returns scaled copies (A, P, rhs)."""
    As, Ps = A.copy(), P.copy()
    for M in (As, Ps):
        M.diagonalScale(D, D)
    rows = (blocks.start + bc_local).astype(PETSc.IntType)
    for M in (As, Ps):
        M.zeroRows(rows, diag=1.0)
    rhs = b.copy()
    rhs.scale(-1.0)
    Dinv = D.copy()
    Dinv.reciprocal()
    arr = rhs.getArray()
    dv, di = D.getArray(readonly=True), Dinv.getArray(readonly=True)
    bcm = np.zeros(len(arr), bool)
    bcm[bc_local] = True
    arr[~bcm] *= dv[~bcm]
    arr[bcm] *= di[bcm]
    return As, Ps, rhs


def amg_u(prefix, o, smooth_its=4, threshold=0.02, aggressive=1):
    """GAMG on the displacement block (rigid-body near-nullspace composed on its IS, block size 3):
    aggressive coarsening on the first level (the default), threshold 0.02, Chebyshev(4)/Jacobi;
    eigen-estimates by GMRES (the default for matrices not flagged SPD). (No aggressive coarsening
    with threshold 0.05 and Chebyshev(3) cuts iterations by ~1/3 but has operator complexity 5.6
    against 1.2 and a ~20x set-up: out_gamg_cost_s0.45.txt.)"""
    o[prefix + "pc_type"] = "gamg"
    o[prefix + "pc_gamg_type"] = "agg"
    o[prefix + "pc_gamg_threshold"] = threshold
    o[prefix + "pc_gamg_aggressive_coarsening"] = aggressive
    o[prefix + "mg_levels_ksp_type"] = "chebyshev"
    o[prefix + "mg_levels_pc_type"] = "jacobi"
    o[prefix + "mg_levels_ksp_max_it"] = smooth_its
    o[prefix + "mg_levels_ksp_chebyshev_esteig_steps"] = 10


def amg_p(prefix, o, strong=0.25):
    o[prefix + "pc_type"] = "hypre"
    o[prefix + "pc_hypre_type"] = "boomeramg"
    o[prefix + "pc_hypre_boomeramg_coarsen_type"] = "HMIS"
    o[prefix + "pc_hypre_boomeramg_interp_type"] = "ext+i"
    o[prefix + "pc_hypre_boomeramg_strong_threshold"] = strong
    o[prefix + "pc_hypre_boomeramg_P_max"] = 4
    o[prefix + "pc_hypre_boomeramg_agg_nl"] = 0


_KEEP = []


def make_ksp(comm, A, P, blocks, opts, prefix, nsp_u, split_mode):
    """KSP on (A, P) with PCFIELDSPLIT ISs set: split_mode 'u|p' (u and all pressures),
    'u|p_l|p_b' (three splits), or None (no fieldsplit)."""
    ksp = PETSc.KSP().create(comm)
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(A, P)
    po = PETSc.Options()
    for k, v in opts.items():
        po[prefix + k] = v
    ksp.setFromOptions()
    pc = ksp.getPC()
    keep = []
    if split_mode:
        pc.setType("fieldsplit")
        isu = blocks.iset(["u"])
        isu.setBlockSize(3)
        isu.compose("nearnullspace", nsp_u)
        groups = [("u", isu)]
        if split_mode == "u|p":
            groups.append(("p", blocks.iset(blocks.p_names)))
        else:
            for n in blocks.p_names:
                groups.append((n, blocks.iset([n])))
        for name, iset in groups:
            pc.setFieldSplitIS((name, iset))
            keep.append(iset)
    ksp.setFromOptions()
    _KEEP.append(keep)
    return ksp


def clear_prefix(prefix):
    po = PETSc.Options()
    for k in list(po.getAll()):
        if k.startswith(prefix):
            po.delValue(k)


def block_err(x, xref, blocks):
    xa, ra = x.getArray(readonly=True), xref.getArray(readonly=True)
    out = {}
    for n, loc in zip(blocks.names, blocks.local):
        num = blocks.comm.allreduce(float(np.sum((xa[loc] - ra[loc]) ** 2)))
        den = blocks.comm.allreduce(float(np.sum(ra[loc] ** 2)))
        out[n] = np.sqrt(num / den) if den > 0 else np.sqrt(num)
    return out


# ----------------------------------------------------------------------------- Newton–Krylov
KRY = {"ksp_type": "fgmres", "ksp_atol": 0.0, "ksp_max_it": 400, "ksp_gmres_restart": 400,
       "ksp_norm_type": "unpreconditioned"}


def nk_options(name, u_smooth=4):
    o = dict(KRY)
    if name.startswith("fs_"):
        fact = name.split("_")[1]
        o.update(pc_type="fieldsplit", pc_fieldsplit_type="schur", pc_fieldsplit_schur_fact_type=fact,
                 pc_fieldsplit_schur_precondition="a11")
    elif name == "mult_2":
        o.update(pc_type="fieldsplit", pc_fieldsplit_type="multiplicative")
    else:
        raise ValueError(name)
    o["fieldsplit_u_ksp_type"] = "preonly"
    amg_u("fieldsplit_u_", o, smooth_its=u_smooth)
    o["fieldsplit_p_ksp_type"] = "preonly"
    amg_p("fieldsplit_p_", o)
    return o


class NK:
    """Newton–Krylov steps: poroframe's block-wise convergence test on the physical residual
    (problem.solver's own residual, block norms and term sizes); the linear solve on the scaled,
    IF-balance-transformed system with fixed-stress P and a fieldsplit preconditioner."""

    def __init__(self, problem, scenario, config="fs_lower", ew=True, rtol_lin=1e-8, reuse="none",
                 max_newton=25, u_smooth=4, prefix="nk_", fs_factor=1.0):
        self.problem, self.comm = problem, problem.comm
        s = scenario.solver
        self.rtol, self.stol, self.atol = s["rtol"], s["stol"], s["atol"]
        self.ps = problem.solver
        self.blocks = Blocks(problem)
        self.sysm = System(problem, scenario, fs_factor=fs_factor, transform=True)
        self.nsp, _ = self.blocks.u_nullspace()
        self.ew, self.rtol_lin, self.reuse, self.max_newton = ew, rtol_lin, reuse, max_newton
        A, P, b = self.sysm.assemble()
        dP = block_stats(P, self.blocks, self.sysm.bc_local)
        self.scales = {n: 1.0 / np.sqrt(dP[n]) for n in self.blocks.names}   # fixed for the run
        self.D = scaling_vector(self.blocks, self.scales, b)
        self.Dinv = self.D.copy(); self.Dinv.reciprocal()
        self.As, self.Ps = A.copy(), P.copy()
        self.rows = (self.blocks.start + self.sysm.bc_local).astype(PETSc.IntType)
        self.bcmask = np.zeros(b.getLocalSize(), bool); self.bcmask[self.sysm.bc_local] = True
        self.ksp = make_ksp(self.comm, self.As, self.Ps, self.blocks, nk_options(config, u_smooth),
                            prefix, self.nsp, "u|p")
        self.rhs, self.y = b.duplicate(), b.duplicate()
        self.have_pc = False
        self.builds = 0
        self.verbose = False

    def describe(self):
        sub = self.ksp.getPC().getFieldSplitSubKSP()
        pcu = sub[0].getPC()
        try:
            n = pcu.getMGLevels()
            sizes = [pcu.getMGSmoother(l).getOperators()[0].getSize()[0] for l in range(n)]
            say(self.comm, f"   GAMG u levels {n}: sizes {sizes}")
        except Exception as e:
            say(self.comm, f"   GAMG describe failed: {e}")

    def _fill(self, A, P, b):
        for src, dst in ((A, self.As), (P, self.Ps)):
            src.copy(dst, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
            dst.diagonalScale(self.D, self.D)
            dst.zeroRows(self.rows, diag=1.0)
        b.copy(self.rhs); self.rhs.scale(-1.0)
        arr = self.rhs.getArray(); dv, di = self.D.getArray(readonly=True), self.Dinv.getArray(readonly=True)
        m = self.bcmask
        arr[~m] *= dv[~m]; arr[m] *= di[m]

    def step(self, t, dt):
        problem, ps = self.problem, self.ps
        problem.set_time(t, dt)
        problem.predict(dt, False)
        x = problem.w.x.petsc_vec
        kry, newton, eta_prev, fprev, dvec = [], 0, None, None, None
        converged, builds0 = False, self.builds
        while True:
            ps._residual(None, x, ps._b)
            f = ps.block_norms(ps._b)
            if not np.all(np.isfinite(f)):
                break
            if newton == 0:
                ps._reference = np.maximum(ps._reference, f)
            else:
                ps._A.zeroEntries(); fem_petsc.assemble_matrix(ps._A, ps._a, bcs=problem.bcs); ps._A.assemble()
                refk = np.maximum(ps._reference, ps._term_sizes(x))
                if np.all(f <= self.rtol * refk + self.atol):
                    converged = True; break
                if np.all(ps.block_norms(dvec) <= self.stol * ps.block_norms(x)):
                    converged = True; break
            if newton >= self.max_newton:
                break
            A, P, b = self.sysm.assemble()
            rebuild = (self.reuse == "none" or not self.have_pc or (self.reuse == "step" and newton == 0))
            self._fill(A, P, b)
            fn = self.rhs.norm()
            if self.ew and fprev is not None:      # Eisenstat–Walker, choice 2
                eta = 0.9 * (fn / fprev) ** 1.618
                if eta_prev is not None and 0.9 * eta_prev ** 1.618 > 0.1:
                    eta = max(eta, 0.9 * eta_prev ** 1.618)
                eta = min(max(eta, 1e-10), 0.1)
            else:
                eta = 1e-3 if self.ew else self.rtol_lin
            fprev, eta_prev = fn, eta
            self.ksp.setTolerances(rtol=eta)
            self.ksp.getPC().setReusePreconditioner(not rebuild)
            if rebuild:
                self.builds += 1; self.have_pc = True
            self.y.set(0.0)
            tic = time.perf_counter()
            if rebuild and self.verbose:
                self.ksp.setUp()
                say(self.comm, f"   pc setup {time.perf_counter()-tic:.1f} s")
                if self.builds == 1:
                    self.describe()
            self.ksp.solve(self.rhs, self.y)
            its = self.ksp.getIterationNumber()
            if self.verbose:
                say(self.comm, f"   newton {newton}: krylov {its} eta {eta:.1e} ({time.perf_counter()-tic:.1f} s)")
            if self.reuse == "lagged" and its > 30:
                self.have_pc = False
            if self.ksp.getConvergedReason() < 0:
                say(self.comm, f"   KSP failed reason {self.ksp.getConvergedReason()} after {its}")
            kry.append(its)
            dvec = self.y.copy(); dvec.pointwiseMult(self.y, self.D)
            x.axpy(1.0, dvec)
            x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
            problem.w.x.scatter_forward()
            newton += 1
        return converged, newton, kry, self.builds - builds0


def march_nk(nk, t_end, dt, comm, log=True):
    t = float(nk.problem.time.value)
    while t < t_end - 1e-9:
        h = min(dt, t_end - t)
        t += h
        ok, n, kry, builds = nk.step(t, h)
        if log:
            say(comm, f"  NK load step t={t:g} dt={h:g} newton={n} krylov={kry} conv={ok}")
        if not ok:
            raise RuntimeError("NK loading failed")
        nk.problem.accept()
    return t
