"""Every DOLFINx-version-specific call of poroframe (written for DOLFINx 0.9).

The rest of the package talks to DOLFINx through these functions only, so that a move to
another DOLFINx release touches this one module.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import basix.ufl
import numpy as np
import ufl
from dolfinx import default_scalar_type, fem, io
from dolfinx.fem import petsc as fem_petsc
from mpi4py import MPI
from petsc4py import PETSc

from types import MappingProxyType

from poroframe.core.geometry import Geometry, Region
from poroframe.core.phase import VECTOR, Field

_solver_ids = itertools.count()


# ----------------------------------------------------------------------------- JIT
def _comm_of(form):
    return form.ufl_domain().ufl_cargo().comm


def jit(comm: MPI.Comm, compile_):
    """Run ``compile_`` (which JIT-compiles a form or expression) safely against other jobs and
    killed ones sharing the cache directory.

    DOLFINx compiles on rank 0 and then loads on the other ranks; FFCx marks a module being
    compiled by creating its ``.c`` file and waits (10 s by default) for a ``.c.cached`` marker
    that a process killed while compiling never writes. Here rank 0 holds an exclusive lock on
    the cache directory while it compiles, so any ``.c`` without its marker found under the
    lock is stale and removed; another job waits for the lock instead of timing out. The lock
    dies with its process.
    """
    import fcntl

    from dolfinx import jit as dolfinx_jit

    lock = None
    if comm.rank == 0:
        cache = Path(dolfinx_jit.get_options()["cache_dir"])
        cache.mkdir(parents=True, exist_ok=True)
        lock = open(cache / "poroframe.lock", "w")
        fcntl.flock(lock, fcntl.LOCK_EX)
        names = set(os.listdir(cache))       # one listing: the cache holds thousands of files
        for name in names:
            if name.endswith(".c") and name + ".cached" not in names:
                (cache / name).unlink(missing_ok=True)
    try:
        return compile_()
    finally:
        if lock is not None:
            fcntl.flock(lock, fcntl.LOCK_UN)
            lock.close()


# ----------------------------------------------------------------------------- meshes
def mesh_from_gmsh_model(model, comm: MPI.Comm, gdim: int):
    """(mesh, cell_tags, facet_tags) from the gmsh model held on rank 0."""
    return io.gmshio.model_to_mesh(model, comm, 0, gdim=gdim)


def from_gmsh_model(model, comm: MPI.Comm, gdim: int) -> Geometry:
    """Distribute the gmsh model held on rank 0 and name its physical groups on every rank."""
    names = None
    if comm.rank == 0:
        names = {model.getPhysicalName(d, t): (d, t) for d, t in model.getPhysicalGroups()}
    names = comm.bcast(names, root=0)
    domain, cell_tags, facet_tags = mesh_from_gmsh_model(model, comm, gdim)
    connect_facets(domain)
    regions = {n: Region(n, d, t) for n, (d, t) in names.items() if n}
    return Geometry(domain, cell_tags, facet_tags, MappingProxyType(regions))


def connect_facets(domain) -> None:
    tdim = domain.topology.dim
    domain.topology.create_connectivity(tdim - 1, tdim)


def constant(domain, value: float):
    return fem.Constant(domain, default_scalar_type(value))


# ----------------------------------------------------------------------------- spaces
def element(domain, f: Field):
    cell = domain.basix_cell()
    shape = (domain.geometry.dim,) if f.shape == VECTOR else ()
    return basix.ufl.element(f.family, cell, f.degree, shape=shape)


def mixed_space(domain, fields: Sequence[Field]):
    """One function space for all fields (a mixed element when there are several)."""
    elements = [element(domain, f) for f in fields]
    if len(elements) == 1:
        return fem.functionspace(domain, elements[0])
    return fem.functionspace(domain, basix.ufl.mixed_element(elements))


def subspace(W, n_fields: int, index: int, component: int | None = None):
    V = W if n_fields == 1 else W.sub(index)
    return V if component is None else V.sub(component)


def split(w, n_fields: int):
    return (w,) if n_fields == 1 else ufl.split(w)


def function(V, name: str | None = None):
    f = fem.Function(V)
    if name:
        f.name = name
    return f


def dg_space(domain, degree: int):
    return fem.functionspace(domain, ("DG", degree))


def dg_output_space(domain, shape: tuple = ()):
    """Discontinuous P1 space for writing derived quantities of the given value shape."""
    return fem.functionspace(domain, ("DG", 1, shape) if shape else ("DG", 1))


def cell_dofs(V, cells=None) -> np.ndarray:
    """Local dofs of ``V`` in ``cells`` (all local cells when None)."""
    dofmap = np.asarray(V.dofmap.list)
    if cells is not None:
        dofmap = dofmap[np.asarray(cells, dtype=np.int64)]
    return np.unique(dofmap.reshape(-1))


def collapse(V):
    """(collapsed space, map from its dofs to the parent's); a space that is not a subspace
    (a one-field problem) is its own collapse."""
    if not V.component():
        imap = V.dofmap.index_map
        return V, np.arange((imap.size_local + imap.num_ghosts) * V.dofmap.index_map_bs, dtype=np.int32)
    return V.collapse()


def set_subfunction_constant(w, V_sub, value: float) -> None:
    _, dofs = V_sub.collapse()
    w.x.array[dofs] = value


class Interpolator:
    """Interpolates one UFL expression into one Function repeatedly (compiled once)."""

    def __init__(self, target, expr):
        self.target = target
        points = target.function_space.element.interpolation_points()
        self._expression = jit(target.function_space.mesh.comm, lambda: fem.Expression(expr, points))

    def __call__(self) -> None:
        self.target.interpolate(self._expression)
        self.target.x.scatter_forward()


class MeshMover:
    """Moves the mesh nodes by the increment of a displacement field (updated geometry)."""

    def __init__(self, domain, V_displacement):
        self._domain = domain
        gdim = domain.geometry.dim
        self._V = fem.functionspace(domain, ("Lagrange", domain.geometry.cmap.degree, (gdim,)))
        self._increment = fem.Function(V_displacement)
        self._nodal = fem.Function(self._V)
        nodes = np.asarray(domain.geometry.dofmap).reshape(-1)
        dofs = np.asarray(self._V.dofmap.list).reshape(-1)
        self._dof_of_node = np.empty(domain.geometry.x.shape[0], dtype=np.int64)
        self._dof_of_node[nodes] = dofs  # same reference node order: same element degree
        self._gdim = gdim

    def move(self, current: np.ndarray, previous: np.ndarray) -> None:
        """Add (current − previous) [m], given as arrays on V_displacement's dofs, to the nodes."""
        self._increment.x.array[:] = current - previous
        self._increment.x.scatter_forward()
        self._nodal.interpolate(self._increment)
        self._nodal.x.scatter_forward()
        values = self._nodal.x.array.reshape(-1, self._gdim)
        self._domain.geometry.x[:, : self._gdim] += values[self._dof_of_node]


# ----------------------------------------------------------------------------- boundary conditions
def facets_of(facet_tags, tag: int) -> np.ndarray:
    return facet_tags.find(tag)


def dirichlet(V_sub, domain, facets: np.ndarray, value_constant):
    """u = value on ``facets`` for the (sub)space ``V_sub``; value is a fem.Constant."""
    fdim = domain.topology.dim - 1
    dofs = fem.locate_dofs_topological(V_sub, fdim, facets)
    return fem.dirichletbc(value_constant, dofs, V_sub)


# ----------------------------------------------------------------------------- measures
def measures(domain, cell_tags, facet_tags, quadrature_degree: int):
    md = {"quadrature_degree": quadrature_degree}
    dx = ufl.Measure("dx", domain=domain, subdomain_data=cell_tags, metadata=md)
    ds = ufl.Measure("ds", domain=domain, subdomain_data=facet_tags, metadata=md)
    return dx, ds


def compile_form(form):
    return jit(_comm_of(form), lambda: fem.form(form))


def assemble_global(compiled, comm: MPI.Comm) -> float:
    """A scalar form assembled on each rank and summed over ranks."""
    return comm.allreduce(fem.assemble_scalar(compiled), op=MPI.SUM)


# ----------------------------------------------------------------------------- Newton (SNES)
_REASONS = {getattr(PETSc.SNES.ConvergedReason, n): n for n in dir(PETSc.SNES.ConvergedReason)
            if n.isupper() or n.startswith(("CONVERGED", "DIVERGED"))}


@dataclass(frozen=True)
class NewtonResult:
    converged: bool
    reason: str
    iterations: int
    linear_iterations: int
    residual_norm: float          # max over blocks of |F_i| / reference_i (scaled, -)
    block_norms: tuple[float, ...]  # |F_i| per block, in that equation's own units
    factorisations: int = 0       # preconditioner set-ups (e.g. LU factorisations) in this solve


@dataclass(frozen=True)
class Reuse:
    """When a Newton solver keeps its preconditioner (and, for ``jacobian``, its Jacobian).

    ``mode``: ``none`` (new Jacobian and preconditioner every iteration: the published solver),
    ``preconditioner`` (new Jacobian every iteration as the Krylov operator, preconditioner kept
    across iterations and steps), ``jacobian`` (Jacobian and its factorisation kept: the chord
    method). A kept preconditioner is rebuilt at the next iteration after a linear solve needed
    more than ``max_linear_iterations`` or failed, after a solve needed more than
    ``max_newton_iterations``, or when Δt changed by more than ``dt_ratio`` since it was built.
    """

    mode: str = "none"
    max_linear_iterations: int = 30
    max_newton_iterations: int = 4
    dt_ratio: float = 2.0


@dataclass(frozen=True)
class Split:
    """A block of unknowns for a fieldsplit preconditioner: its name (the PETSc options prefix
    ``fieldsplit_NAME_``), its dofs (local, of the whole space) and, for a displacement block,
    the coordinates [m] of its nodes (rigid-body near-nullspace for algebraic multigrid)."""

    name: str
    dofs: np.ndarray
    coordinates: np.ndarray | None = None   # (n_dofs, gdim): the node of each dof
    components: np.ndarray | None = None    # (n_dofs,): the vector component of each dof


_EVENTS = {"residual": "SNESFunctionEval", "jacobian": "SNESJacobianEval", "pc_setup": "PCSetUp",
           "linear_solve": "KSPSolve"}


def start_profiling() -> None:
    """Start PETSc's event log (cheap); :func:`profile` then reads the time per phase."""
    PETSc.Log.begin()


def profile() -> dict[str, float]:
    """Seconds spent so far on this rank in residual and Jacobian assembly, preconditioner
    set-up (LU factorisation, AMG hierarchy) and linear solves (Krylov iterations and
    triangular solves; PETSc's KSPSolve event does not include PCSetUp)."""
    return {k: PETSc.Log.Event(v).getPerfInfo()["time"] for k, v in _EVENTS.items()}


class NewtonSolver:
    """Newton's method through PETSc SNES on ``F(w) = 0`` with Dirichlet conditions ``bcs``.

    Convergence is judged per block of unknowns (one block per field), because the equations
    of a poromechanics problem differ by many orders of magnitude in SI units: a step has
    converged when, for every block i, |F_i| <= rtol·R_i + atol, where the reference R_i is the
    larger of the largest initial residual of block i seen so far in the run and
    max_j |(J P_j x)_i|, the size of the largest coupling term of that equation at the current
    iterate (P_j keeps block j of x); or when every block's Newton update is below stol relative
    to the block's solution. A residual that grows above ``divergence`` times its reference, or
    is not finite, stops the solve as diverged.
    ``options`` are PETSc options without prefix; each solver gets its own prefix so that runs
    in one process do not share options. ``reuse`` says when the preconditioner is rebuilt;
    ``splits`` define the blocks of a fieldsplit preconditioner (with ``pc_type = fieldsplit``).
    """

    def __init__(self, F, w, bcs: Sequence, options: Mapping[str, Any], blocks: Sequence[np.ndarray],
                 rtol: float, atol: float, stol: float, max_iterations: int,
                 force_iteration: bool = True, J=None, reuse: Reuse = Reuse(),
                 splits: Sequence[Split] = (), divergence: float = 1e10):
        comm = w.function_space.mesh.comm
        if J is None:
            J = ufl.derivative(F, w, ufl.TrialFunction(w.function_space))
        self._L, self._a = jit(comm, lambda: fem.form(F)), jit(comm, lambda: fem.form(J))
        self._bcs, self._w = list(bcs), w
        self._b = fem_petsc.create_vector(self._L)
        self._A = fem_petsc.create_matrix(self._a)
        self._x = w.x.petsc_vec.copy()
        self._x0 = self._x.duplicate()
        self._objects: list = []
        self._Ax, self._xj = self._x.duplicate(), self._x.duplicate()
        self._comm = comm
        owned = self._x.getLocalSize()
        self._blocks = [np.asarray(b, dtype=np.int64)[np.asarray(b) < owned] for b in blocks]
        self._reference = np.zeros(len(self._blocks))
        self._rtol, self._atol, self._stol, self._divergence = rtol, atol, stol, divergence
        self._max_it, self._force = max_iterations, force_iteration
        self._last = (np.zeros(len(self._blocks)), 0.0)
        self._reuse = reuse
        self._have_pc = False          # a preconditioner (factorisation) exists
        self._refresh = True           # rebuild it at the next Jacobian evaluation
        self._every_iteration = False  # plain Newton (the retry after a failed solve)
        self._pc_dt: float | None = None
        self._dt: float | None = None
        self._factorisations = 0
        self.prefix = f"poroframe{next(_solver_ids)}_"
        opts = PETSc.Options()
        for key, value in options.items():
            opts[self.prefix + key] = value
        snes = PETSc.SNES().create(comm)
        snes.setOptionsPrefix(self.prefix)
        snes.setFunction(self._residual, self._b)
        self._P = self._A
        if reuse.mode == "preconditioner":
            self._P = fem_petsc.create_matrix(self._a)
            self._objects.append(self._P)
        snes.setJacobian(self._jacobian, self._A, self._P)
        snes.setFromOptions()
        ksp = snes.getKSP()
        if splits:
            self._set_splits(ksp.getPC(), splits, owned)
        ksp.setFromOptions()
        snes.setConvergenceTest(self._converged)
        self.snes = snes

    def _set_splits(self, pc, splits: Sequence[Split], owned: int) -> None:
        start = self._x.getOwnershipRange()[0]
        pc.setType("fieldsplit")
        for split in splits:
            dofs = np.asarray(split.dofs, dtype=np.int64)
            order = np.argsort(dofs)                    # PETSc wants sorted splits
            keep = order[dofs[order] < owned]
            iset = PETSc.IS().createGeneral((start + dofs[keep]).astype(PETSc.IntType), comm=self._comm)
            if split.coordinates is not None:
                nsp = _rigid_body_modes(split.coordinates[keep], split.components[keep], self._comm)
                iset.compose("nearnullspace", nsp)
                self._objects.append(nsp)
            pc.setFieldSplitIS((split.name, iset))
            self._objects.append(iset)

    def set_dt(self, dt: float) -> None:
        """Tell the solver the step's Δt [s] (a kept preconditioner may be rebuilt)."""
        self._dt = dt
        if self._pc_dt is not None and self._reuse.mode != "none":
            ratio = max(dt / self._pc_dt, self._pc_dt / dt)
            if ratio > self._reuse.dt_ratio:
                self._refresh = True

    def refresh(self) -> None:
        """Rebuild the preconditioner at the next Jacobian evaluation (e.g. after a failure)."""
        self._refresh = True

    @property
    def convergence_reference(self) -> list[float]:
        """The run's largest initial residual per block so far (part of a checkpoint)."""
        return [float(v) for v in self._reference]

    def restore_convergence_reference(self, values: Sequence[float]) -> None:
        self._reference = np.asarray(values, dtype=float).copy()

    def block_norms(self, vec) -> np.ndarray:
        arr = vec.getArray(readonly=True)
        local = np.array([np.dot(arr[b], arr[b]) for b in self._blocks])
        return np.sqrt(self._comm.allreduce(local))

    def _term_sizes(self, x) -> np.ndarray:
        """Size of the largest coupling term in each equation: max_j |(J P_j x)_i|, where P_j
        keeps block j of x only (so terms that balance each other are not netted out)."""
        sizes = np.zeros(len(self._blocks))
        xa = x.getArray(readonly=True)
        for block in self._blocks:
            self._xj.set(0.0)
            self._xj.getArray()[block] = xa[block]
            self._A.mult(self._xj, self._Ax)
            sizes = np.maximum(sizes, self.block_norms(self._Ax))
        return sizes

    def _converged(self, snes, it, norms):
        Reason = PETSc.SNES.ConvergedReason
        f = self.block_norms(snes.getFunction()[0])
        if not np.all(np.isfinite(f)):
            return Reason.DIVERGED_FNORM_NAN
        if it == 0:
            self._reference = np.maximum(self._reference, f)
            reference = self._reference
        else:
            reference = np.maximum(self._reference, self._term_sizes(snes.getSolution()))
        scaled = np.where(reference > 0, f / np.where(reference > 0, reference, 1), 0.0)
        self._last = (f, float(scaled.max(initial=0.0)))
        if it == 0 and not np.any(f):
            return Reason.CONVERGED_FNORM_ABS          # an exact equilibrium: nothing to do
        if it > 0 and self._last[1] > self._divergence:
            return Reason.DIVERGED_DTOL
        if it == 0 and self._force:
            return Reason.ITERATING
        if np.all(f <= self._rtol * reference + self._atol):
            return Reason.CONVERGED_FNORM_RELATIVE
        if it > 0 and self._stol > 0:
            dx, x = self.block_norms(snes.getSolutionUpdate()), self.block_norms(snes.getSolution())
            if np.all(dx <= self._stol * x):
                return Reason.CONVERGED_SNORM_RELATIVE
        if it >= self._max_it:
            return Reason.DIVERGED_MAX_IT
        if it > 0 and self._reuse.mode != "none":
            ksp = snes.getKSP()
            if ksp.getIterationNumber() > self._reuse.max_linear_iterations:
                self._refresh = True       # the kept preconditioner has gone stale
        return Reason.ITERATING

    def _residual(self, snes, x, b) -> None:
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        x.copy(self._w.x.petsc_vec)
        self._w.x.scatter_forward()
        with b.localForm() as b_local:
            b_local.set(0.0)
        fem_petsc.assemble_vector(b, self._L)
        fem_petsc.apply_lifting(b, [self._a], bcs=[self._bcs], x0=[x], alpha=-1.0)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem_petsc.set_bc(b, self._bcs, x, -1.0)

    def _jacobian(self, snes, x, A, P) -> None:
        rebuild = self._reuse.mode == "none" or self._every_iteration or self._refresh or not self._have_pc
        # PETSc rebuilds a preconditioner only when its matrix P has changed: a kept one is a P
        # left untouched (chord: A is P and is not reassembled; lagged: A is a separate matrix)
        if self._reuse.mode == "jacobian" and not rebuild:
            return                          # the chord method: keep J and its factorisation
        A.zeroEntries()
        fem_petsc.assemble_matrix(A, self._a, bcs=self._bcs)
        A.assemble()
        if rebuild and self._P.handle != self._A.handle:
            self._P.zeroEntries()
            fem_petsc.assemble_matrix(self._P, self._a, bcs=self._bcs)
            self._P.assemble()
        if rebuild:
            self._have_pc, self._refresh, self._pc_dt = True, False, self._dt
            self._factorisations += 1

    def solve(self) -> NewtonResult:
        self._w.x.petsc_vec.copy(self._x)
        self._x.copy(self._x0)
        before = self._factorisations
        self.snes.solve(None, self._x)
        reason = self.snes.getConvergedReason()
        iterations = self.snes.getIterationNumber()
        linear = self.snes.getLinearSolveIterations()
        if reason <= 0 and self._reuse.mode != "none":
            # a kept preconditioner may have gone stale, or the chord method diverged: retry
            # once as plain Newton (fresh Jacobian and preconditioner at every iteration)
            self._every_iteration = True
            self._x0.copy(self._x)
            self.snes.solve(None, self._x)
            reason = self.snes.getConvergedReason()
            iterations += self.snes.getIterationNumber()
            linear += self.snes.getLinearSolveIterations()
            self._every_iteration, self._refresh = False, True
        if self._reuse.mode != "none":
            if reason <= 0 or iterations > self._reuse.max_newton_iterations:
                self._refresh = True
        self._x.copy(self._w.x.petsc_vec)
        self._w.x.scatter_forward()
        block_norms, scaled = self._last
        return NewtonResult(converged=reason > 0, reason=_REASONS.get(reason, str(reason)),
                            iterations=iterations, linear_iterations=linear,
                            residual_norm=scaled, block_norms=tuple(float(v) for v in block_norms),
                            factorisations=self._factorisations - before)

    def destroy(self) -> None:
        opts = PETSc.Options()
        for key in list(opts.getAll()):
            if key.startswith(self.prefix):
                opts.delValue(key)
        for obj in (self.snes, self._A, self._b, self._x, self._x0, self._Ax, self._xj, *self._objects):
            obj.destroy()


def _rigid_body_modes(coordinates: np.ndarray, components: np.ndarray, comm) -> PETSc.NullSpace:
    """The translations and rotations of a displacement block (its dofs' node coordinates and
    components), orthonormalised: the near-nullspace of elasticity for algebraic multigrid."""
    n, gdim = coordinates.shape[0], coordinates.shape[1]
    modes = []
    for c in range(gdim):
        modes.append((components == c).astype(float))
    x = coordinates
    rotations = [(0, 1)] if gdim == 2 else [(0, 1), (1, 2), (2, 0)]
    for i, j in rotations:          # rotation in the (i, j) plane: u_i = -x_j, u_j = x_i
        m = np.zeros(n)
        m[components == i] = -x[components == i, j]
        m[components == j] = x[components == j, i]
        modes.append(m)
    vecs = []
    for m in modes:                 # Gram-Schmidt, globally
        v = m.copy()
        for q in vecs:
            v -= comm.allreduce(float(np.dot(q, v))) * q
        v /= np.sqrt(comm.allreduce(float(np.dot(v, v))))
        vecs.append(v)
    petsc_vecs = []
    for v in vecs:
        pv = PETSc.Vec().createMPI((n, PETSc.DECIDE), comm=comm)
        pv.getArray()[:] = v
        petsc_vecs.append(pv)
    return PETSc.NullSpace().create(vectors=petsc_vecs, comm=comm)


def dof_coordinates(V_collapsed, gdim: int) -> tuple[np.ndarray, np.ndarray]:
    """(coordinates [m], component) of every local dof of a collapsed vector space, in its dof
    order (blocked: dof = node·bs + component)."""
    bs = V_collapsed.dofmap.index_map_bs
    nodes = V_collapsed.tabulate_dof_coordinates()[:, :gdim]
    return np.repeat(nodes, bs, axis=0), np.tile(np.arange(bs), nodes.shape[0])


# ----------------------------------------------------------------------------- output
class FieldWriter:
    """ParaView-readable VTX (ADIOS2 ``.bp``) files, one per output function, named
    ``NAME{suffix}.bp``."""

    def __init__(self, comm: MPI.Comm, directory: Path, functions: Sequence, suffix: str = ""):
        self._writers = [io.VTXWriter(comm, str(directory / f"{f.name}{suffix}.bp"), [f], engine="BP4")
                         for f in functions]

    def write(self, t: float) -> None:
        for writer in self._writers:
            writer.write(t)

    def close(self) -> None:
        for writer in self._writers:
            writer.close()


# ----------------------------------------------------------------------------- checkpoints
# adios4dolfinx stores the mesh (its current node coordinates), the mesh tags and each function
# with the global numbering of the writing mesh; reading them back redistributes over any number
# of ranks. Functions must live on a mesh read from the same file.
CELL_TAGS, FACET_TAGS = "cell_tags", "facet_tags"


def write_checkpoint(path: Path, mesh, cell_tags, facet_tags, functions: Mapping[str, Any]) -> None:
    """Write mesh, tags and ``functions`` (name -> Function on ``mesh``) to the BP4 file ``path``
    (collective)."""
    import adios4dolfinx

    adios4dolfinx.write_mesh(path, mesh, engine="BP4")
    adios4dolfinx.write_meshtags(path, mesh, cell_tags, engine="BP4", meshtag_name=CELL_TAGS)
    adios4dolfinx.write_meshtags(path, mesh, facet_tags, engine="BP4", meshtag_name=FACET_TAGS)
    for name, f in functions.items():
        adios4dolfinx.write_function(path, f, engine="BP4", name=name)


def read_checkpoint_mesh(path: Path, comm: MPI.Comm):
    """(mesh, cell_tags, facet_tags) of a checkpoint, distributed over ``comm`` (collective)."""
    import adios4dolfinx
    from dolfinx.mesh import GhostMode

    mesh = adios4dolfinx.read_mesh(path, comm, engine="BP4", ghost_mode=GhostMode.none)
    connect_facets(mesh)
    cell_tags = adios4dolfinx.read_meshtags(path, mesh, CELL_TAGS, engine="BP4")
    facet_tags = adios4dolfinx.read_meshtags(path, mesh, FACET_TAGS, engine="BP4")
    return mesh, cell_tags, facet_tags


def read_checkpoint_function(path: Path, f, name: str) -> None:
    """Fill ``f`` (on a mesh read by :func:`read_checkpoint_mesh`) with function ``name``."""
    import adios4dolfinx

    adios4dolfinx.read_function(path, f, engine="BP4", name=name)
    f.x.scatter_forward()


# ----------------------------------------------------------------------------- point evaluation
def bounding_box(domain) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) corners [m] of the (current) mesh, over all ranks."""
    x = domain.geometry.x
    comm = domain.comm
    return (np.array(comm.allreduce(x.min(axis=0), op=MPI.MIN)),
            np.array(comm.allreduce(x.max(axis=0), op=MPI.MAX)))


def evaluate_points(f, points: np.ndarray) -> np.ndarray | None:
    """Values of the scalar function ``f`` at ``points`` (N × 3) [m], NaN outside the mesh,
    gathered on rank 0 (None on the other ranks). Collective; works on a moved mesh."""
    from dolfinx import geometry

    domain = f.function_space.mesh
    tree = geometry.bb_tree(domain, domain.topology.dim)
    colliding = geometry.compute_colliding_cells(
        domain, geometry.compute_collisions_points(tree, points), points)
    found = [(i, colliding.links(i)[0]) for i in range(len(points)) if len(colliding.links(i))]
    values = np.full(len(points), np.nan)
    if found:
        index = np.array([i for i, _ in found])
        cells = np.array([c for _, c in found], dtype=np.int32)
        values[index] = f.eval(points[index], cells).reshape(len(index), -1)[:, 0]
    gathered = domain.comm.gather(values, root=0)
    if domain.comm.rank != 0:
        return None
    out = gathered[0]
    for v in gathered[1:]:
        fill = np.isnan(out) & ~np.isnan(v)
        out[fill] = v[fill]
    return out
