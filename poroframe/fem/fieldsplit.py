"""The blocks of a fieldsplit preconditioner, with the rigid-body near-nullspace of the
displacement block for algebraic multigrid."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc


@dataclass(frozen=True)
class Split:
    """A block of unknowns for a fieldsplit preconditioner: its name (the PETSc options prefix
    ``fieldsplit_NAME_``), its dofs (local, of the whole space) and, for a displacement block,
    the coordinates [m] of its nodes (rigid-body near-nullspace for algebraic multigrid)."""

    name: str
    dofs: np.ndarray
    coordinates: np.ndarray | None = None   # (n_dofs, gdim): the node of each dof
    components: np.ndarray | None = None    # (n_dofs,): the vector component of each dof


def set_splits(pc, splits: Sequence[Split], start: int, owned: int, comm) -> list:
    """Make ``pc`` a fieldsplit preconditioner on ``splits`` (owned dofs ``0..owned-1`` of this
    rank, global numbering from ``start``); returns the PETSc objects made, to destroy later."""
    objects: list = []
    pc.setType("fieldsplit")
    for split in splits:
        dofs = np.asarray(split.dofs, dtype=np.int64)
        order = np.argsort(dofs)                    # PETSc wants sorted splits
        keep = order[dofs[order] < owned]
        iset = PETSc.IS().createGeneral((start + dofs[keep]).astype(PETSc.IntType), comm=comm)
        if split.coordinates is not None:
            components = split.components[keep]
            nsp = rigid_body_modes(split.coordinates[keep], components, comm)
            iset.compose("nearnullspace", nsp)
            objects.append(nsp)
            gdim = split.coordinates.shape[1]
            if _interleaved(components, gdim, comm):
                iset.setBlockSize(gdim)         # nodal blocks: AMG aggregates nodes, not scalar dofs
        pc.setFieldSplitIS((split.name, iset))
        objects.append(iset)
    return objects


def _interleaved(components: np.ndarray, gdim: int, comm) -> bool:
    """Whether the (sorted) dofs come in nodal groups x, y(, z) on every rank."""
    n = len(components)
    local = n % gdim == 0 and bool(np.all(components == np.tile(np.arange(gdim), n // gdim)))
    return bool(comm.allreduce(int(local), op=MPI.MIN))


def rigid_body_modes(coordinates: np.ndarray, components: np.ndarray, comm) -> PETSc.NullSpace:
    """The translations and rotations of a displacement block (its dofs' node coordinates [m]
    and components), orthonormalised: the near-nullspace of elasticity for algebraic multigrid."""
    n = coordinates.shape[0]
    vectors = []
    for v in _orthonormalise(_modes(coordinates, components), comm):
        pv = PETSc.Vec().createMPI((n, PETSc.DECIDE), comm=comm)
        pv.getArray()[:] = v
        vectors.append(pv)
    return PETSc.NullSpace().create(vectors=vectors, comm=comm)


def _modes(x: np.ndarray, components: np.ndarray) -> list[np.ndarray]:
    """The gdim translations and the in-plane rotations, on this rank's dofs."""
    n, gdim = x.shape[0], x.shape[1]
    modes = [(components == c).astype(float) for c in range(gdim)]
    rotations = [(0, 1)] if gdim == 2 else [(0, 1), (1, 2), (2, 0)]
    for i, j in rotations:          # rotation in the (i, j) plane: u_i = -x_j, u_j = x_i
        m = np.zeros(n)
        m[components == i] = -x[components == i, j]
        m[components == j] = x[components == j, i]
        modes.append(m)
    return modes


def _orthonormalise(modes: list[np.ndarray], comm) -> list[np.ndarray]:
    """Gram-Schmidt with inner products over all ranks."""
    vecs: list[np.ndarray] = []
    for m in modes:
        v = m.copy()
        for q in vecs:
            v -= comm.allreduce(float(np.dot(q, v))) * q
        v /= np.sqrt(comm.allreduce(float(np.dot(v, v))))
        vecs.append(v)
    return vecs
