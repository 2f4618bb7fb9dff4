"""The geometry contract: named regions of a mesh, and the geometry kinds plugins register
(the DOLFINx side, building a mesh from a gmsh model, is :func:`poroframe.fem.from_gmsh_model`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Callable, Mapping

from poroframe.core.parameter import Parameter

if TYPE_CHECKING:                 # no MPI initialisation at import: the core is imported by
    from mpi4py import MPI        # processes that only start MPI runs


@dataclass(frozen=True)
class Region:
    """A named part of the mesh: ``dim`` is the topological dimension, ``tag`` the marker."""

    name: str
    dim: int
    tag: int


@dataclass(frozen=True)
class Geometry:
    """A distributed mesh with its cell and facet markers and their names; ``facts``: how a
    generator built it (e.g. the element sizes used [m], the refinement level), the same on
    every rank, recorded in run.json's ``mesh`` entry (empty for a mesh read from a file)."""

    mesh: Any
    cell_tags: Any
    facet_tags: Any
    regions: Mapping[str, Region]
    facts: Mapping[str, Any] = field(default_factory=dict)

    @property
    def dim(self) -> int:
        return self.mesh.geometry.dim


@dataclass(frozen=True)
class GeometryType:
    """What a plugin registers for ``[geometry] kind = NAME``.

    Attributes:
        parameters: the other keys of ``[geometry]``.
        regions: ``regions(parameters) -> {name: Region}`` without building the mesh (so that
            ``poroframe check`` can validate region names); may raise ScenarioError.
        build: ``build(comm, parameters) -> Geometry``, collective over ``comm``.
        dim: space dimension, or ``regions``-dependent (``None``).
    """

    name: str
    description: str
    parameters: tuple[Parameter, ...]
    regions: Callable[[Mapping[str, Any], str], Mapping[str, Region]]
    build: Callable[[MPI.Comm, Mapping[str, Any]], Geometry]
