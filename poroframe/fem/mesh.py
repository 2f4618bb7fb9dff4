"""The mesh side of DOLFINx: gmsh model to distributed mesh, facet connectivity, the updated
geometry (moving nodes), the bounding box and point evaluation."""

from __future__ import annotations

from types import MappingProxyType

import numpy as np
from dolfinx import fem, geometry, io
from mpi4py import MPI

from poroframe.core.geometry import Geometry, Region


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
    """Create the facet-to-cell connectivity (needed for facet integrals and conditions)."""
    tdim = domain.topology.dim
    domain.topology.create_connectivity(tdim - 1, tdim)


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


def bounding_box(domain) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) corners [m] of the (current) mesh, over all ranks."""
    x = domain.geometry.x
    comm = domain.comm
    low, high = np.empty(x.shape[1]), np.empty(x.shape[1])   # buffers: the pickled allreduce of an
    comm.Allreduce(np.ascontiguousarray(x.min(axis=0)), low, op=MPI.MIN)   # array raised on 2 ranks
    comm.Allreduce(np.ascontiguousarray(x.max(axis=0)), high, op=MPI.MAX)
    return low, high


def evaluate_points(f, points: np.ndarray) -> np.ndarray | None:
    """Values of the scalar function ``f`` at ``points`` (N × 3) [m], NaN outside the mesh,
    gathered on rank 0 (None on the other ranks). Collective; works on a moved mesh."""
    domain = f.function_space.mesh
    gathered = domain.comm.gather(_evaluate_local(f, points), root=0)
    if domain.comm.rank != 0:
        return None
    return _merge(gathered)


def _evaluate_local(f, points: np.ndarray) -> np.ndarray:
    """Values of ``f`` at the points inside this rank's cells, NaN elsewhere."""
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
    return values


def _merge(gathered: list[np.ndarray]) -> np.ndarray:
    """Each point's value from the first rank that found it."""
    out = gathered[0]
    for v in gathered[1:]:
        fill = np.isnan(out) & ~np.isnan(v)
        out[fill] = v[fill]
    return out
