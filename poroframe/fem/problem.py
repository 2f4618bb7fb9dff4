"""The discrete problem: one mixed space from the selected phases' fields, the residual as the
sum of their terms, Dirichlet and natural conditions, internal variables and probes.

The core never asks which phase it holds: it sums what the phases contribute.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np
import ufl
from mpi4py import MPI

from poroframe import fem
from poroframe.errors import PluginError, SolveError
from poroframe.core.geometry import Geometry
from poroframe.core.model import DOMAIN, Model
from poroframe.core.phase import COMPONENTS, VECTOR
from poroframe.fem import linear
from poroframe.fem.solvers import BLOCK, JACOBIAN_LAG, REUSE, resolve
from poroframe.core.state import State

GEOMETRY_FLOOR = 1e-7   # the geometry is converged within this fraction of the mesh's diagonal, whatever the step
GEOMETRY_STALL = 4.0    # a miss that a re-solve no longer halves is accepted within this factor of the floor

log = logging.getLogger("poroframe")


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


def stalled(misses: list[float]) -> bool:
    """Whether the last re-solve of a geometry fixed point failed to halve the miss [m]."""
    return len(misses) >= 2 and misses[-1] > 0.5 * misses[-2]


def geometry_verdict(misses: list[float], increment: float, rtol: float, floor: float) -> str:
    """What a geometry fixed point does after a solve whose misses [m] (distance of the mesh from the
    solution's configuration, after each solve) are ``misses``: ``"converged"`` (within ``rtol`` of
    the step's displacement increment [m], or within the floor [m]); ``"stalled"``: accepted, the
    last re-solve no longer halved a miss within GEOMETRY_STALL times the floor, so it is the
    re-solves' own noise, which neither more re-solves nor a shorter step reduce (measured on the
    phalanx R3, Set3 at t = 394 s: misses at 1.7-2.0e-9 m against a floor of 1.67e-9 m for Δt from
    0.13 s down to 1 ms); ``"again"``: not converged, re-solve if allowed."""
    last = misses[-1]
    if last <= rtol * increment or last <= floor:
        return "converged"
    if stalled(misses) and last <= GEOMETRY_STALL * floor:
        return "stalled"
    return "again"


def shorter_step_may_help(misses: list[float], previous_stall: float | None) -> bool:
    """After the last re-solve allowed: False when the fixed point stalled at a miss [m] that is not
    half of ``previous_stall``, the miss at which the attempt at the same step with a longer Δt stalled
    (None: it did not, or there was none): a still shorter step would not help either."""
    return not (stalled(misses) and previous_stall is not None and misses[-1] > 0.5 * previous_stall)


def geometry_failure(step: int, t: float, misses: list[float], increment: float, rtol: float,
                     floor: float, previous_stall: float | None = None) -> str:
    """What a geometry fixed point that did not converge says: the miss [m] after each solve and, when
    the last re-solve no longer halved it, that it has stalled (probably at the re-solves' own noise,
    which a shorter step does not reduce) and which key sets the floor; with ``previous_stall`` [m],
    the miss at which the attempt with the longer step stalled."""
    last = misses[-1]
    text = (f"step {step}, t = {t:g} s: the geometry did not converge in {len(misses) - 1} re-solves: the mesh is "
            f"{last:.3e} m from the solution's configuration, {last / max(increment, 1e-300):.2e} times the step's "
            f"displacement increment (geometry_rtol = {rtol:g}; floor {floor:.3g} m, stalls accepted up to "
            f"{GEOMETRY_STALL:g} times it); misses [m] after each solve: " + ", ".join(f"{m:.2e}" for m in misses))
    if stalled(misses):
        text += (f"; the last re-solve did not halve the miss: the fixed point has stalled near {last:.1e} m, "
                 "probably the re-solves' own noise, which a shorter step does not reduce")
        if previous_stall is not None:
            text += f" (the attempt with the longer step stalled at {previous_stall:.1e} m)"
        text += ": if that distance is negligible for the model, set [solver] geometry_atol above it"
    return text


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
                           tests=tests, measures=self.measures, history=self._history(previous_fields))
        self._stepwise = self._stepwise_state(fields, previous_fields, tests)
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
        if self.w_older is not None:  # BDF2's first step is backward Euler (b = 0): any finite state
            self.w_older.x.array[:] = self.w_prev.x.array
        # the displacement whose configuration the mesh is in (BDF2 on an updated geometry)
        self._mesh_u = self.w_prev.x.array[self._mover[1]].copy() if self._mover is not None else None
        self._scale = np.zeros(self._n)   # largest norm of each field so far (error estimate)
        solver = model.scenario.solver
        self._geometry_iterations = solver["geometry_iterations"] if self._mover is not None else 0
        self._geometry_rtol = solver["geometry_rtol"]
        self._geometry_stall: tuple[int, float | None] = (0, None)   # (step, miss [m]) of the last stalled failure
        # below the floor the miss is the re-solves' own noise (~4e-10 m on the phalanx's L3 with LU,
        # ~1e-8 m on L8 with fieldsplit); the mesh's diagonal only when geometry_atol is not given
        self._geometry_floor = solver["geometry_atol"]
        if self._geometry_iterations and not self._geometry_floor:
            low, high = fem.bounding_box(geometry.mesh)
            self._geometry_floor = GEOMETRY_FLOOR * float(np.linalg.norm(high - low))
        # the mesh is placed at w's configuration (at acceptance, undone at a restore): multistep
        # schemes and the geometry fixed point; else it is moved by each accepted step's increment
        self._mesh_tracks_w = self._mover is not None and (self._weights is not None or bool(self._geometry_iterations))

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
        self._step = time["dt"]      # Δt of the current step [s] (self.dt holds Δt_eff under BDF2)
        # a multistep scheme's previous level a·w_n + b·w_{n−1} and the true Δt for the
        # internal variables' updates (see set_time); None for backward Euler
        multistep = time.get("scheme", "backward_euler") == "bdf2"
        self._weights = (fem.constant(domain, 1.0), fem.constant(domain, 0.0)) if multistep else None
        self._step_dt = fem.constant(domain, time["dt"]) if multistep else None
        self.measures = Measures(domain, dx, ds, self.dt, self.time, ufl.SpatialCoordinate(domain),
                                 ufl.FacetNormal(domain), domain.geometry.dim, geometry.regions)

    def _make_spaces(self) -> tuple[dict, dict, dict]:
        """The mixed space ``W``, the current and previous states ``w``, ``w_prev``; returns the
        fields at both time levels and the test functions, by field name."""
        self.W = fem.mixed_space(self.geometry.mesh, self.model.fields)
        self.w, self.w_prev = fem.function(self.W, "state"), fem.function(self.W, "previous")
        self.w_older = fem.function(self.W, "older") if self._weights is not None else None
        names = [f.name for f in self.model.fields]
        current, previous = fem.split(self.w, self._n), fem.split(self.w_prev, self._n)
        self._older_fields = dict(zip(names, fem.split(self.w_older, self._n))) \
            if self.w_older is not None else None
        tests = fem.split(ufl.TestFunction(self.W), self._n)
        return dict(zip(names, current)), dict(zip(names, previous)), dict(zip(names, tests))

    def _history(self, previous_fields: dict):
        """The State's ``history`` (older fields, weights) under BDF2, else None; internal
        variables are the same object at every level."""
        if self._weights is None:
            return None
        internal = {var.name for _, var, _ in self.internal}
        older = dict(self._older_fields, **{n: previous_fields[n] for n in internal})
        return older, self._weights

    def _stepwise_state(self, fields: dict, previous_fields: dict, tests: dict) -> State:
        """What internal variables update with: the increment from t_n to t_{n+1} over the
        true Δt (the residual's state itself under backward Euler)."""
        if self._weights is None:
            return self.state
        return State(fields=fields, previous_fields=previous_fields, quantities=self.model.quantities,
                     tests=tests, measures=replace(self.measures, dt=self._step_dt))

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
            expr = var.update(self._stepwise.restricted(var.requires, f"internal variable {var.name!r}"))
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
        """The Newton solver of the ``[solver]`` table with the PETSc ``solver_options``; a block
        preset (:data:`~poroframe.fem.solvers.BLOCK`) solves the system with the phases' row
        combinations and preconditioner terms, in scaled unknowns, with an inexact Krylov
        tolerance."""
        s = self.model.scenario.solver
        cells = self.comm.allreduce(self.geometry.mesh.topology.index_map(self.geometry.mesh.topology.dim).size_local)
        self.preset = resolve(s["preset"], cells)
        reuse = fem.Reuse(REUSE[self.preset], s["max_linear_iterations"], s["refactor_newton"],
                          s["refactor_dt_ratio"], JACOBIAN_LAG.get(self.preset, 1))
        splits = self._splits() if solver_options.get("pc_type") == "fieldsplit" else ()
        F, J, P, block = self.residual, None, None, self.preset in BLOCK
        if block:
            F = linear.combine_rows(F, ufl.TestFunction(self.W), self.model.fields, self.measures.gdim,
                                    self._row_combinations())
            J, P = self._preconditioner_forms(F)
        return fem.NewtonSolver(F, self.w, self.bcs, solver_options, self._sub_dofs,
                                rtol=s["rtol"], atol=s["atol"], stol=s["stol"],
                                increment_rtol=s["increment_rtol"],
                                max_iterations=s["max_iterations"],
                                force_iteration=s["force_iteration"], reuse=reuse,
                                splits=splits, divergence=s["divergence"], J=J, P=P, scaling=block,
                                forcing=linear.ForcingTerm(s["linear_rtol"], target=s["rtol"]) if block else None)

    def _row_combinations(self) -> list:
        """The selected phases' row combinations, checked: both fields present with the same
        element, and the target fixed wherever the source is (a Dirichlet row of the source
        is not an equation that may be added to the target's)."""
        fields = {f.name: f for f in self.model.fields}
        fixed: dict[str, set] = {}
        for spec in self.model.dirichlet:
            fixed.setdefault(spec.field, set()).add(spec.region.name)
        combinations = []
        for phase in self.model.phases:
            for c in phase.row_combinations:
                who = f"phase {phase.name!r}: row combination {c.target} += {c.factor:g}·{c.source}"
                missing = [n for n in (c.source, c.target) if n not in fields]
                if missing:
                    raise PluginError(f"{who}: no field {missing[0]!r} in this run")
                a, b = fields[c.source], fields[c.target]
                if (a.shape, a.degree, a.family) != (b.shape, b.degree, b.family):
                    raise PluginError(f"{who}: the two fields need the same element "
                                      f"({a.family} {a.degree} and {b.family} {b.degree})")
                alone = sorted(fixed.get(c.source, set()) - fixed.get(c.target, set()))
                if alone:
                    raise PluginError(f"{who}: {c.source!r} is fixed on {', '.join(map(repr, alone))} where "
                                      f"{c.target!r} is not; fix both there, or use another [solver] preset "
                                      "(direct, lagged, chord)")
                combinations.append(c)
        return combinations

    def _preconditioner_forms(self, F):
        """(J, P): the Jacobian of ``F`` and the preconditioning form J + the phases'
        preconditioner terms (a term may build None: nothing to add)."""
        trial = ufl.TrialFunction(self.W)
        J = ufl.derivative(F, self.w, trial)
        names = [f.name for f in self.model.fields]
        state = self.state.with_trials(dict(zip(names, fem.split(trial, self._n))))
        P = J
        for phase in self.model.phases:
            for term in phase.preconditioner_terms:
                who = f"a preconditioner term of equation {term.equation!r} in phase {phase.name!r}"
                present = tuple(n for n in term.optional if n in self.model.quantities)
                form = term.build(state.restricted(term.requires + present, who))
                if form is not None:
                    P = P + form
        return J, P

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
    def set_time(self, t: float, dt: float, history: tuple[float, float, float] | None = None) -> None:
        """The step ending at ``t`` [s] of length ``dt`` [s]; ``history`` = (Δt_eff [s], a, b)
        of a multistep scheme: the residual's Δt is Δt_eff and its previous level
        a·w_n + b·w_{n−1} (None: backward Euler, (Δt, 1, 0))."""
        dt_eff, a, b = history if history is not None else (dt, 1.0, 0.0)
        self.time.value = t
        self.dt.value = dt_eff
        self._step = dt
        if self._weights is not None:
            self._step_dt.value = dt
            self._weights[0].value, self._weights[1].value = a, b
        for constant, value in self._values:
            constant.value = value(t)

    def predict(self, dt: float, linear: bool) -> None:
        """Set the initial guess of the step of length ``dt`` [s] and keep the linear
        extrapolation w_n + Δt/Δt_prev·(w_n − w_{n−1}) of the previous steps for the error
        estimate; the guess is that extrapolation if ``linear``, else w_n."""
        self.solver.set_dt(float(self.dt.value))    # what the Jacobian depends on (Δt_eff under BDF2)
        self.solver.begin_step(self.w_prev.x.petsc_vec)   # x_n of the increment test
        if self._w_older is None:
            self._predicted = None
            self.w.x.array[:] = self.w_prev.x.array
            return
        r = dt / self._dt_prev
        self._predicted = self.w_prev.x.array + r * (self.w_prev.x.array - self._w_older)
        self.w.x.array[:] = self._predicted if linear else self.w_prev.x.array
        if self._mover is not None and self._weights is not None and float(self._weights[1].value) != 0.0:
            # a BDF2 step on an updated geometry is solved on the mesh extrapolated to t_{n+1}
            # (the mesh of t_n would be a first-order lag of the geometry; its BE steps keep it)
            self._place_mesh(self._predicted[self._mover[1]])

    def _place_mesh(self, displacement: np.ndarray) -> None:
        """Move the mesh to the configuration of ``displacement`` (values at the displacement
        dofs); it is at that of ``self._mesh_u`` (multistep schemes on an updated geometry)."""
        mover, _ = self._mover
        mover.move(displacement, self._mesh_u)
        self._mesh_u = displacement.copy()

    @property
    def previous_dt(self) -> float | None:
        """Δt [s] of the last accepted step, None before the first (no older state yet)."""
        return self._dt_prev if self._w_older is not None else None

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
        if self._mesh_tracks_w:
            self._place_mesh(self.w_prev.x.array[self._mover[1]])
        self.solver.refresh()

    def solve(self, step: int, t: float):
        """Solve the step; with ``[solver] geometry_iterations`` on an updated geometry, solve it
        again on the mesh of its own solution until that mesh is within ``geometry_rtol`` of the
        step's displacement increment (a fixed point: the step's equilibrium on the configuration
        it ends in). Without it, a step is solved on the mesh of t_n (backward Euler) or the
        extrapolated one (BDF2), and moving the mesh at acceptance leaves the next step an
        equilibrium defect of the size of this step's motion whatever the next Δt (measured:
        benchmarks/results/space_time_findings.md, 2026-12-21 third try)."""
        result = self._solve_once(step, t)
        if not self._geometry_iterations:
            return result
        dofs = self._mover[1]
        misses = []
        previous_stall = self._geometry_stall[1] if self._geometry_stall[0] == step else None
        for k in range(self._geometry_iterations + 1):
            u = self.w.x.array[dofs]
            miss, increment = self._max_norms(u - self._mesh_u, u - self.w_prev.x.array[dofs])
            misses.append(miss)
            verdict = geometry_verdict(misses, increment, self._geometry_rtol, self._geometry_floor)
            if verdict == "stalled":
                log.info("step %d, t = %g s: the geometry's miss stalled at %.2e m (floor %.3g m) after %d "
                         "re-solves; accepted", step, t, miss, self._geometry_floor, k)
            if verdict != "again":
                return result
            if k == self._geometry_iterations:
                retry = shorter_step_may_help(misses, previous_stall)
                self._geometry_stall = (step, miss if stalled(misses) else None)
                raise SolveError(geometry_failure(step, t, misses, increment, self._geometry_rtol,
                                                  self._geometry_floor, None if retry else previous_stall),
                                 retry=retry)
            self._place_mesh(u)          # u: a copy already (fancy indexing)
            again = self._solve_once(step, t)
            result = replace(again, iterations=result.iterations + again.iterations,
                             linear_iterations=result.linear_iterations + again.linear_iterations,
                             factorisations=result.factorisations + again.factorisations)
        return result

    def _max_norms(self, *arrays: np.ndarray) -> list[float]:
        """The max norms over all ranks of arrays on the displacement dofs."""
        local = np.array([np.max(np.abs(a), initial=0.0) for a in arrays])
        total = np.empty_like(local)
        self.comm.Allreduce(local, total, op=MPI.MAX)       # one reduction for all of them
        return [float(v) for v in total]

    def _solve_once(self, step: int, t: float):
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
                             f"({', '.join(f'{k}: {v:.2e}' for k, v in norms.items())})"
                             + (f"; {result.stagnated}" if result.stagnated else "")
                             + self._increment_note(result))
        return result

    def _increment_note(self, result) -> str:
        """What held a solve back whose residual passed rtol: the increment test ("" otherwise)."""
        s = self.model.scenario.solver
        if not s["increment_rtol"] or result.residual_norm > s["rtol"]:
            return ""
        return (f"; the residual passed rtol = {s['rtol']:g}, but the Newton update stayed above increment_rtol = "
                f"{s['increment_rtol']:g} times the step's change (the chord method converges linearly: raise "
                "max_iterations or increment_rtol)")

    def accept(self) -> None:
        """Make the converged state the previous one; update internal variables."""
        for interpolate, scratch, target in self._updates:
            interpolate()
            target.x.array[:] = scratch.x.array
        if self._mesh_tracks_w:
            self._place_mesh(self.w.x.array[self._mover[1]])
        elif self._mover is not None:
            mover, dofs = self._mover
            mover.move(self.w.x.array[dofs], self.w_prev.x.array[dofs])
        self._w_older = self.w_prev.x.array.copy()
        if self.w_older is not None:
            self.w_older.x.array[:] = self.w_prev.x.array
        self._dt_prev = self._step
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
        if self.w_older is not None:
            self.w_older.x.array[:] = arrays[-1]
        if self._mover is not None:   # the checkpoint's mesh is that of the last accepted step
            self._mesh_u = self.w_prev.x.array[self._mover[1]].copy()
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
