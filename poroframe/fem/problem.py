"""The discrete problem: one mixed space from the selected phases' fields, the residual as the
sum of their terms, Dirichlet and natural conditions, internal variables and probes.

The core never asks which phase it holds: it sums what the phases contribute.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import ufl

from poroframe import fem
from poroframe.errors import PluginError, SolveError
from poroframe.core.geometry import Geometry
from poroframe.core.model import DOMAIN, Model
from poroframe.core.phase import COMPONENTS, VECTOR
from poroframe.fem.solvers import REUSE
from poroframe.core.state import State


@dataclass(frozen=True)
class Measures:
    """What the build callables of phases integrate with.

    Attributes:
        dx: cell measure (all cells; ``dx(tag)`` for a tagged volume).
        dt: the time step Δt [s] of the current step, a constant.
        time: the time t_{n+1} [s] of the current step, a constant.
        x: spatial coordinate [m]; n: outward unit normal; gdim: space dimension.
    """

    mesh: Any
    dx: Any
    ds_measure: Any
    dt: Any
    time: Any
    x: Any
    n: Any
    gdim: int
    regions: Any

    def ds(self, region: str):
        return self.ds_measure(self.regions[region].tag)

    def dx_region(self, region: str):
        return self.dx if region == DOMAIN else self.dx(self.regions[region].tag)


class Problem:
    """Holds the DOLFINx objects of one run and advances them one step at a time."""

    def __init__(self, model: Model, geometry: Geometry, solver_options: dict):
        self.model, self.geometry = model, geometry
        self.comm = geometry.mesh.comm
        self._n = len(model.fields)
        self._check_regions()
        self._make_measures()
        fields, previous_fields, tests = self._make_spaces()
        self.internal = self._make_internal()
        for _, var, f in self.internal:      # identical at both time levels during a step
            fields[var.name] = previous_fields[var.name] = f
        self.state = State(fields=fields, previous_fields=previous_fields, quantities=model.quantities,
                           tests=tests, measures=self.measures)
        # time-dependent values: one constant per condition, updated by set_time
        self._values: list[tuple[Any, Callable[[float], float]]] = []
        self.residual = self._add_natural_conditions(self._phase_terms())
        self.bcs = self._dirichlet_conditions()
        self._set_initial_state()
        self._updates = self._internal_updates()
        self._collapsed = [fem.collapse(fem.subspace(self.W, self._n, i)) for i in range(self._n)]
        self._sub_dofs = [np.asarray(dofs) for _, dofs in self._collapsed]
        self._mover = self._make_mover()
        self.solver = self._make_solver(solver_options)
        self._w_older = None          # the state before the previous one (for extrapolation)
        self._dt_prev: float | None = None
        self._scale = np.zeros(self._n)   # largest norm of each field so far (error estimate)

    # ------------------------------------------------------------------ building
    def _check_regions(self) -> None:
        """Every region the model announces must be tagged in the mesh."""
        for name in self.model.regions:
            if name not in self.geometry.regions:
                raise PluginError(f"region {name!r} announced by the geometry is missing from its mesh")

    def _make_measures(self) -> None:
        """The measures, the step's Δt [s] and time t [s] as constants, and what phases
        integrate with (:class:`Measures`)."""
        geometry, time = self.geometry, self.model.scenario.time
        domain = geometry.mesh
        q = self.model.scenario.discretisation["quadrature_degree"]
        dx, ds = fem.measures(domain, geometry.cell_tags, geometry.facet_tags, q)
        self.dt = fem.constant(domain, time["dt"])
        self.time = fem.constant(domain, time["start"])
        self.measures = Measures(domain, dx, ds, self.dt, self.time, ufl.SpatialCoordinate(domain),
                                 ufl.FacetNormal(domain), domain.geometry.dim, geometry.regions)

    def _make_spaces(self) -> tuple[dict, dict, dict]:
        """The mixed space ``W``, the current and previous states ``w``, ``w_prev``; returns the
        fields at both time levels and the test functions, by field name."""
        self.W = fem.mixed_space(self.geometry.mesh, self.model.fields)
        self.w, self.w_prev = fem.function(self.W, "state"), fem.function(self.W, "previous")
        names = [f.name for f in self.model.fields]
        current, previous = fem.split(self.w, self._n), fem.split(self.w_prev, self._n)
        tests = fem.split(ufl.TestFunction(self.W), self._n)
        return dict(zip(names, current)), dict(zip(names, previous)), dict(zip(names, tests))

    def _make_internal(self) -> list:
        """(phase, variable, DG function) of each internal variable the run uses, set to its
        initial value; stored between steps."""
        internal = []
        for phase in self.model.phases:
            for var in phase.internal:
                if var.name not in self.model.active_internal:
                    continue
                f = fem.function(fem.dg_space(self.geometry.mesh, var.degree), var.name)
                f.x.array[:] = var.initial
                internal.append((phase, var, f))
        return internal

    def _phase_terms(self):
        """The sum of the terms of every phase (the residual without natural conditions)."""
        residual = 0
        for phase in self.model.phases:
            for term in phase.terms:
                who = f"a term of equation {term.equation!r} in phase {phase.name!r}"
                present = tuple(n for n in term.optional if n in self.model.quantities)
                residual += term.build(self.state.restricted(term.requires + present, who))
        return residual

    def _time_constant(self, value: Callable[[float], float]):
        """A constant holding ``value(t)``, set at the start time and updated by :meth:`set_time`."""
        g = fem.constant(self.geometry.mesh, value(self.model.scenario.time["start"]))
        self._values.append((g, value))
        return g

    def _add_natural_conditions(self, residual):
        """``residual`` plus the natural (Neumann) conditions' terms on their boundary regions."""
        for spec in self.model.natural:
            g = self._time_constant(spec.value)
            residual += spec.condition.build(self.state.restricted((), f"condition {spec.condition.name!r}"),
                                             g, self.measures.ds(spec.region.name))
        return residual

    def _dirichlet_conditions(self) -> list:
        """One Dirichlet condition per (field, component, region) the scenario fixes."""
        bcs = []
        for spec in self.model.dirichlet:
            g = self._time_constant(spec.value)
            V = fem.subspace(self.W, self._n, self.model.field_index(spec.field), spec.component)
            facets = fem.facets_of(self.geometry.facet_tags, spec.region.tag)
            bcs.append(fem.dirichlet(V, self.geometry.mesh, facets, g))
        return bcs

    def _set_initial_state(self) -> None:
        """Each field at its initial value (0 unless the scenario says otherwise), at both levels."""
        for i, f in enumerate(self.model.fields):
            value = self.model.initial.get(f.name, 0.0)
            if value:
                fem.set_subfunction_constant(self.w, fem.subspace(self.W, self._n, i), value)
        self.w.x.scatter_forward()
        self.w_prev.x.array[:] = self.w.x.array

    def _internal_updates(self) -> list:
        """(compiled interpolation, scratch function, target) of each internal variable's
        post-step update, through a scratch function."""
        updates = []
        for phase, var, f in self.internal:
            scratch = fem.function(f.function_space, var.name + "_new")
            expr = var.update(self.state.restricted(var.requires, f"internal variable {var.name!r}"))
            updates.append((fem.Interpolator(scratch, expr), scratch, f))
        return updates

    def _make_mover(self):
        """(mesh mover, displacement dofs) for an updated geometry, else None."""
        if self.model.scenario.geometry.motion != "updated":
            return None
        i = next(i for i, f in enumerate(self.model.fields) if f.moves_mesh)
        V_u, _ = fem.collapse(fem.subspace(self.W, self._n, i))
        return fem.MeshMover(self.geometry.mesh, V_u), self._sub_dofs[i]

    def _make_solver(self, solver_options: dict):
        """The Newton solver of the ``[solver]`` table with the PETSc ``solver_options``."""
        s = self.model.scenario.solver
        reuse = fem.Reuse(REUSE[s["preset"]], s["max_linear_iterations"], s["refactor_newton"],
                          s["refactor_dt_ratio"])
        splits = self._splits() if solver_options.get("pc_type") == "fieldsplit" else ()
        return fem.NewtonSolver(self.residual, self.w, self.bcs, solver_options, self._sub_dofs,
                                rtol=s["rtol"], atol=s["atol"], stol=s["stol"],
                                max_iterations=s["max_iterations"],
                                force_iteration=s["force_iteration"], reuse=reuse,
                                splits=splits, divergence=s["divergence"])

    def _splits(self) -> tuple:
        """Fieldsplit blocks: ``u`` = the vector fields (with the node coordinates of their
        dofs, for the rigid-body near-nullspace), ``p`` = the scalar fields."""
        gdim = self.measures.gdim
        vec, scal, coords, comps = [], [], [], []
        for i, f in enumerate(self.model.fields):
            if f.shape == VECTOR:
                V, _ = self.field_function(f.name)
                dofs = self._sub_dofs[i]
                x, c = fem.dof_coordinates(V, gdim)
                vec.append(dofs)
                coords.append(x[: len(dofs)])
                comps.append(c[: len(dofs)])
            else:
                scal.append(self._sub_dofs[i])
        if not vec or not scal:
            raise PluginError("the fieldsplit preset needs a vector field (displacement) and at least "
                              f"one scalar field; this model has {[f.name for f in self.model.fields]}")
        return (fem.Split("u", np.concatenate(vec), np.concatenate(coords), np.concatenate(comps)),
                fem.Split("p", np.sort(np.concatenate(scal))))

    # ------------------------------------------------------------------ quantities
    def output(self, name: str):
        """The phase :class:`Output` named ``name`` (None for a field or internal variable)."""
        return next((o for phase in self.model.phases for o in phase.outputs if o.name == name), None)

    def quantity(self, name: str):
        """UFL expression of a probe/output quantity at the current state."""
        out = self.output(name)
        if out is not None:
            return out.build(self.state.restricted(out.requires, f"output {name!r}"))
        for f in self.model.fields:
            if name == f.name:
                return self.state.field(name)
            if f.shape == VECTOR:
                for i, c in enumerate(COMPONENTS[: self.measures.gdim]):
                    if name == f"{f.name}_{c}":
                        return self.state.field(f.name)[i]
        return self.state.field(name)  # internal variable

    def field_function(self, name: str):
        """(collapsed space, dof map) of a field of the mixed space."""
        return self._collapsed[self.model.field_index(name)]

    # ------------------------------------------------------------------ stepping
    def set_time(self, t: float, dt: float) -> None:
        self.time.value = t
        self.dt.value = dt
        for constant, value in self._values:
            constant.value = value(t)

    def predict(self, dt: float, linear: bool) -> None:
        """Set the initial guess of the step of length ``dt`` [s] and keep the linear
        extrapolation w_n + Δt/Δt_prev·(w_n − w_{n−1}) of the previous steps for the error
        estimate; the guess is that extrapolation if ``linear``, else w_n."""
        self.solver.set_dt(dt)
        if self._w_older is None:
            self._predicted = None
            self.w.x.array[:] = self.w_prev.x.array
            return
        r = dt / self._dt_prev
        self._predicted = self.w_prev.x.array + r * (self.w_prev.x.array - self._w_older)
        self.w.x.array[:] = self._predicted if linear else self.w_prev.x.array

    def error_estimate(self) -> float | None:
        """max over fields of |w_i − w_pred_i| / max_run |w_i| (None on the first step)."""
        if self._predicted is None:
            return None
        a, p = self.w.x.array, self._predicted
        owned = self.W.dofmap.index_map.size_local * self.W.dofmap.index_map_bs
        local = np.array([[np.dot(a[d] - p[d], a[d] - p[d]), np.dot(a[d], a[d])]
                          for d in (d[d < owned] for d in self._sub_dofs)])
        total = self.comm.allreduce(local)
        self._scale = np.maximum(self._scale, np.sqrt(total[:, 1]))
        diff = np.sqrt(total[:, 0])
        ok = self._scale > 0
        return float(np.max(diff[ok] / self._scale[ok], initial=0.0))

    def restore(self) -> None:
        """Undo a failed or rejected step: back to the last accepted state."""
        self.w.x.array[:] = self.w_prev.x.array
        self.solver.refresh()

    def solve(self, step: int, t: float):
        result = self.solver.solve()
        bad = self._non_finite_fields()
        if bad:
            raise SolveError(f"step {step}, t = {t:g} s: non-finite values (NaN/inf) in field(s) "
                             f"{', '.join(bad)} after {result.iterations} Newton iterations")
        if not result.converged:
            norms = dict(zip((f.name for f in self.model.fields), result.block_norms))
            worst = max(norms, key=norms.get)
            raise SolveError(f"step {step}, t = {t:g} s: Newton did not converge ({result.reason}) "
                             f"after {result.iterations} iterations, residual {result.residual_norm:.3e}; "
                             f"largest residual in the equation of field {worst!r} "
                             f"({', '.join(f'{k}: {v:.2e}' for k, v in norms.items())})")
        return result

    def accept(self) -> None:
        """Make the converged state the previous one; update internal variables."""
        for interpolate, scratch, target in self._updates:
            interpolate()
            target.x.array[:] = scratch.x.array
        if self._mover is not None:
            mover, dofs = self._mover
            mover.move(self.w.x.array[dofs], self.w_prev.x.array[dofs])
        self._w_older = self.w_prev.x.array.copy()
        self._dt_prev = float(self.dt.value)
        self.w_prev.x.array[:] = self.w.x.array

    # ------------------------------------------------------------------ checkpoints
    OLDER = "@older"

    def snapshot(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """The state between two steps: (functions by name, JSON-able scalars).

        Functions: each field at the last accepted step, the same at the step before
        (``NAME@older``, for the extrapolation), the internal variables. With the mesh (moved,
        if the geometry is updated) they define the continuation exactly.
        """
        functions: dict[str, Any] = {}
        for f, (V, dofs) in zip(self.model.fields, self._collapsed):
            for suffix, values in (("", self.w_prev.x.array), (self.OLDER, self._w_older)):
                if values is not None:
                    g = fem.function(V, f.name + suffix)
                    g.x.array[:] = values[dofs]
                    functions[f.name + suffix] = g
        for _, var, g in self.internal:
            functions[var.name] = g
        scalars = {"dt_prev": self._dt_prev, "error_scale": [float(v) for v in self._scale],
                   "convergence_reference": self.solver.convergence_reference,
                   "older": self._w_older is not None}
        return functions, scalars

    def load(self, read, scalars: dict[str, Any]) -> None:
        """Set the state from a snapshot; ``read(function, name)`` fills one function."""
        arrays = [self.w_prev.x.array] + ([np.zeros_like(self.w_prev.x.array)] if scalars["older"] else [])
        for f, (V, dofs) in zip(self.model.fields, self._collapsed):
            g = fem.function(V)
            for suffix, target in zip(("", self.OLDER), arrays):
                read(g, f.name + suffix)
                target[dofs] = g.x.array
        for _, var, g in self.internal:
            read(g, var.name)
        self.w.x.array[:] = self.w_prev.x.array
        self._w_older = arrays[1] if scalars["older"] else None
        self._dt_prev = scalars["dt_prev"]
        self._scale = np.asarray(scalars["error_scale"], dtype=float)
        self.solver.restore_convergence_reference(scalars["convergence_reference"])

    def _non_finite_fields(self) -> list[str]:
        a = self.w.x.array
        local = [not np.all(np.isfinite(a[dofs])) for dofs in self._sub_dofs]
        flags = self.comm.allreduce(np.array(local, dtype=np.int32))
        return [f.name for f, flag in zip(self.model.fields, flags) if flag]

    def destroy(self) -> None:
        self.solver.destroy()
