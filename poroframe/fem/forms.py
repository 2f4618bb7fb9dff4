"""The pieces of a variational form: constants, integration measures, Dirichlet conditions,
and the assembly of scalar forms over all ranks."""

from __future__ import annotations

import numpy as np
import ufl
from dolfinx import default_scalar_type, fem
from mpi4py import MPI

from poroframe.fem.compilation import jit


def constant(domain, value: float):
    """A constant on ``domain`` (its value may be changed between steps)."""
    return fem.Constant(domain, default_scalar_type(value))


def measures(domain, cell_tags, facet_tags, quadrature_degree: int):
    """(dx, ds): cell and exterior-facet measures over the tagged mesh, at one quadrature degree."""
    md = {"quadrature_degree": quadrature_degree}
    dx = ufl.Measure("dx", domain=domain, subdomain_data=cell_tags, metadata=md)
    ds = ufl.Measure("ds", domain=domain, subdomain_data=facet_tags, metadata=md)
    return dx, ds


def facets_of(facet_tags, tag: int) -> np.ndarray:
    """Local indices of the facets tagged ``tag``."""
    return facet_tags.find(tag)


def dirichlet(V_sub, domain, facets: np.ndarray, value_constant):
    """u = value on ``facets`` for the (sub)space ``V_sub``; value is a fem.Constant."""
    fdim = domain.topology.dim - 1
    dofs = fem.locate_dofs_topological(V_sub, fdim, facets)
    return fem.dirichletbc(value_constant, dofs, V_sub)


def compile_form(form):
    """The DOLFINx form of a UFL form, compiled under the cache lock."""
    return jit(_comm_of(form), lambda: fem.form(form))


def assemble_global(compiled, comm: MPI.Comm) -> float:
    """A scalar form assembled on each rank and summed over ranks."""
    return comm.allreduce(fem.assemble_scalar(compiled), op=MPI.SUM)


def _comm_of(form) -> MPI.Comm:
    """The communicator of the mesh a UFL form is defined on."""
    return form.ufl_domain().ufl_cargo().comm
