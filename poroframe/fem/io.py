"""Files of a run: field output for ParaView (VTX) and checkpoints (adios4dolfinx) that can be
read back on any number of ranks."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

from dolfinx import io
from mpi4py import MPI

from poroframe.fem.mesh import connect_facets

# adios4dolfinx stores the mesh (its current node coordinates), the mesh tags and each function
# with the global numbering of the writing mesh; reading them back redistributes over any number
# of ranks. Functions must live on a mesh read from the same file.
CELL_TAGS, FACET_TAGS = "cell_tags", "facet_tags"


def stored_name(name: str) -> str:
    """The name a function is stored under in a checkpoint. adios4dolfinx 0.9 finds a stored
    function by splitting its variable names at ``"_time"``, so a function named e.g.
    ``hypoxia_time`` is written but never found again; underscores (and, to keep the map one to one,
    dashes) are escaped: ``-`` -> ``-m``, ``_`` -> ``-u``."""
    return name.replace("-", "-m").replace("_", "-u")


class FieldWriter:
    """ParaView-readable VTX (ADIOS2 ``.bp``) files, one per output function, named
    ``NAME{suffix}.bp``."""

    def __init__(self, comm: MPI.Comm, directory: Path, functions: Sequence, suffix: str = ""):
        self._writers = [io.VTXWriter(comm, str(directory / f"{f.name}{suffix}.bp"), [f], engine="BP4")
                         for f in functions]

    def write(self, t: float) -> None:
        """Write every function at time ``t`` [s]."""
        for writer in self._writers:
            writer.write(t)

    def close(self) -> None:
        for writer in self._writers:
            writer.close()


def write_checkpoint(path: Path, mesh, cell_tags, facet_tags, functions: Mapping[str, Any]) -> None:
    """Write mesh, tags and ``functions`` (name -> Function on ``mesh``) to the BP4 file ``path``
    (collective)."""
    import adios4dolfinx

    adios4dolfinx.write_mesh(path, mesh, engine="BP4")
    adios4dolfinx.write_meshtags(path, mesh, cell_tags, engine="BP4", meshtag_name=CELL_TAGS)
    adios4dolfinx.write_meshtags(path, mesh, facet_tags, engine="BP4", meshtag_name=FACET_TAGS)
    for name, f in functions.items():
        adios4dolfinx.write_function(path, f, engine="BP4", name=stored_name(name))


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

    adios4dolfinx.read_function(path, f, engine="BP4", name=stored_name(name))
    f.x.scatter_forward()
