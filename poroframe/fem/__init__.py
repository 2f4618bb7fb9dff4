"""Every DOLFINx-version-specific call of poroframe (written for DOLFINx 0.9).

The rest of the package talks to DOLFINx through the names re-exported here (``from poroframe
import fem; fem.X``), so that a move to another DOLFINx release touches this package only. The
modules, by concern: :mod:`.compilation` (JIT under a cache lock), :mod:`.mesh` (gmsh model to
mesh, moving nodes, point evaluation), :mod:`.spaces` (elements, spaces, functions, dof maps),
:mod:`.forms` (constants, measures, Dirichlet conditions, assembly), :mod:`.newton` (the Newton
solver) with :mod:`.convergence`, :mod:`.reuse` and :mod:`.fieldsplit`, :mod:`.profiling`
(solver phase times), :mod:`.io` (field output, checkpoints); :mod:`.problem` (the discrete
problem) and :mod:`.solvers` (solver presets) build on them.
"""

from __future__ import annotations

from poroframe.fem.compilation import jit
from poroframe.fem.fieldsplit import Split
from poroframe.fem.forms import (assemble_global, compile_form, constant, dirichlet, facets_of,
                                 measures)
from poroframe.fem.io import (CELL_TAGS, FACET_TAGS, FieldWriter, read_checkpoint_function,
                              read_checkpoint_mesh, write_checkpoint)
from poroframe.fem.mesh import (MeshMover, bounding_box, connect_facets, evaluate_points,
                                from_gmsh_model, mesh_from_gmsh_model)
from poroframe.fem.newton import NewtonResult, NewtonSolver
from poroframe.fem.profiling import profile, start_profiling
from poroframe.fem.reuse import Reuse
from poroframe.fem.spaces import (Interpolator, cell_dofs, collapse, dg_output_space, dg_space,
                                  dof_coordinates, element, function, mixed_space,
                                  set_subfunction_constant, split, subspace)

__all__ = [
    # compilation
    "jit",
    # mesh
    "mesh_from_gmsh_model", "from_gmsh_model", "connect_facets", "MeshMover", "bounding_box",
    "evaluate_points",
    # spaces
    "element", "mixed_space", "subspace", "split", "function", "dg_space", "dg_output_space",
    "cell_dofs", "collapse", "set_subfunction_constant", "dof_coordinates", "Interpolator",
    # forms
    "constant", "measures", "facets_of", "dirichlet", "compile_form", "assemble_global",
    # the Newton solver
    "NewtonResult", "NewtonSolver", "Reuse", "Split", "start_profiling", "profile",
    # files
    "FieldWriter", "CELL_TAGS", "FACET_TAGS", "write_checkpoint", "read_checkpoint_mesh",
    "read_checkpoint_function",
]
