"""Function spaces and functions: the elements of the fields, the mixed space and its
sub-spaces, output and internal-variable spaces, dof maps, and compiled interpolation."""

from __future__ import annotations

from typing import Sequence

import basix.ufl
import numpy as np
import ufl
from dolfinx import fem

from poroframe.core.phase import VECTOR, Field
from poroframe.fem.compilation import jit


def element(domain, f: Field):
    """The basix element of field ``f`` on the cells of ``domain``."""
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
    """The sub-space of field ``index`` of the mixed space (and of its ``component``)."""
    V = W if n_fields == 1 else W.sub(index)
    return V if component is None else V.sub(component)


def split(w, n_fields: int):
    """The fields of a function (or test function) of the mixed space, as a tuple."""
    return (w,) if n_fields == 1 else ufl.split(w)


def function(V, name: str | None = None):
    """A zero function on ``V``, named ``name`` (the name written to output files)."""
    f = fem.Function(V)
    if name:
        f.name = name
    return f


def dg_space(domain, degree: int):
    """Discontinuous scalar space of ``degree`` (internal variables)."""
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
    """Set the dofs of sub-space ``V_sub`` of ``w`` to ``value``."""
    _, dofs = V_sub.collapse()
    w.x.array[dofs] = value


def dof_coordinates(V_collapsed, gdim: int) -> tuple[np.ndarray, np.ndarray]:
    """(coordinates [m], component) of every local dof of a collapsed vector space, in its dof
    order (blocked: dof = node·bs + component)."""
    bs = V_collapsed.dofmap.index_map_bs
    nodes = V_collapsed.tabulate_dof_coordinates()[:, :gdim]
    return np.repeat(nodes, bs, axis=0), np.tile(np.arange(bs), nodes.shape[0])


class Interpolator:
    """Interpolates one UFL expression into one Function repeatedly (compiled once)."""

    def __init__(self, target, expr):
        self.target = target
        points = target.function_space.element.interpolation_points()
        self._expression = jit(target.function_space.mesh.comm, lambda: fem.Expression(expr, points))

    def __call__(self) -> None:
        self.target.interpolate(self._expression)
        self.target.x.scatter_forward()
