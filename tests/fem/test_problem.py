"""The discrete problem (poroframe.fem.problem): updated geometry, internal variables made on demand,
a stagnated linear solve named in the failure."""

import numpy as np
import pytest
from dolfinx import fem
from mpi4py import MPI

from poroframe.core import scenario as sc
from poroframe.core.model import prepare
from poroframe.core.plugin import load_registry
from poroframe.errors import SolveError
from poroframe.fem.problem import Problem, geometry_failure
from poroframe.run import petsc_options
from tests.helpers import SCENARIOS

MONO = SCENARIOS / "column_monophasic.toml"


def build(sets):
    registry = load_registry()
    s = sc.load(MONO, registry, ["geometry.cells_y=4"] + sets)
    model = prepare(s, registry)
    geometry = registry.geometries["column"].build(MPI.COMM_WORLD, s.geometry.parameters)
    return model, geometry, Problem(model, geometry, petsc_options(s))


@pytest.mark.parametrize("motion", ["updated", "fixed"])
def test_mesh_moves_by_the_displacement_increment_only_when_updated(motion):
    model, geometry, problem = build([f'geometry.motion="{motion}"'])
    x0 = geometry.mesh.geometry.x.copy()
    V, dofs = problem.field_function("u")
    f = fem.Function(V)
    f.interpolate(lambda x: np.vstack([1e-7 * x[1] / 1e-4, 2e-7 * x[0] / 2e-5]))  # linear: exact at nodes
    problem.w.x.array[dofs] = f.x.array
    problem.accept()
    expected = x0.copy()
    if motion == "updated":
        expected[:, 0] += 1e-7 * x0[:, 1] / 1e-4
        expected[:, 1] += 2e-7 * x0[:, 0] / 2e-5
    np.testing.assert_allclose(geometry.mesh.geometry.x, expected, rtol=0, atol=1e-18)
    problem.accept()  # no new increment: no further motion
    np.testing.assert_allclose(geometry.mesh.geometry.x, expected, rtol=0, atol=1e-18)
    problem.destroy()


def test_porosity_exists_only_when_the_run_uses_it():
    model, _, problem = build(["output.fields=[\"u\"]", "probes.eps_l_bottom.quantity=\"p_l\""])
    assert "eps" not in model.active_internal and problem.internal == []
    problem.destroy()
    model, _, problem = build([])       # eps_l_bottom probes ε^l = (1 − S_c)·ε
    assert model.active_internal == {"eps"} and [v.name for _, v, _ in problem.internal] == ["eps"]
    problem.destroy()


def test_a_stagnated_krylov_solve_fails_the_step_and_is_named():
    _, _, problem = build(['solver.preset="fieldsplit"'])
    assert problem.solver.stagnation.stopped == 0
    problem.solver.stagnation.window, problem.solver.stagnation.ratio = 1, 1e-30   # every solve "stagnates"
    V, dofs = problem.field_function("u")
    problem.w.x.array[dofs] = 1e-9 * np.random.default_rng(0).random(len(dofs))    # off equilibrium
    problem.w.x.scatter_forward()
    with pytest.raises(SolveError, match=r"DIVERGED_LINEAR_SOLVE.*stopped as stagnated, the last after 1 "):
        problem.solve(1, 0.5)
    assert problem.solver.stagnation.stopped >= 1
    problem.destroy()


def _long_then_short(sets):
    """The displacement change [m] (max norm) over a step of 0.01 s that follows one of 1 s (backward
    Euler), on the column compressed by 30 % of E within the first second and then held."""
    model, geometry, problem = build(['curves.load.points=[[0.0, 0.0], [1.0, 1500.0]]',
                                      'curves.load.interpolation="linear"', 'solver.preset="direct"', *sets])
    _, dofs = problem.field_function("u")
    changes = []
    for step, (t, dt) in enumerate([(1.0, 1.0), (1.01, 0.01)], start=1):
        before = problem.w_prev.x.array[dofs].copy()
        problem.set_time(t, dt)
        problem.predict(dt, False)
        problem.solve(step, t)
        changes.append(float(np.max(np.abs(problem.w.x.array[dofs] - before))))
        problem.accept()
    problem.destroy()
    return changes


def test_an_updated_geometry_solved_on_its_own_configuration_has_no_jump_after_a_long_step():
    """On an updated geometry a step solved on the mesh of t_n leaves, once the mesh is moved, an
    equilibrium defect of the size of that step's motion: the next step, however short, jumps.
    With ``solver.geometry_iterations`` each step is solved on the configuration it ends in, and a
    short step changes the state by about what the same short step does on a fixed mesh."""
    fixed = _long_then_short(['geometry.motion="fixed"'])
    lagged = _long_then_short(['geometry.motion="updated"'])
    iterated = _long_then_short(['geometry.motion="updated"', "solver.geometry_iterations=10"])
    print(f"\nlong / short step changes [m]: fixed {fixed}, lagged {lagged}, iterated {iterated}")
    assert lagged[1] > 5 * fixed[1]                     # the defect, measured, not assumed
    assert 0.5 * fixed[1] < iterated[1] < 2 * fixed[1]
    assert 0.5 * fixed[0] < iterated[0] < 2 * fixed[0]  # the same deformation (3.6 % strain)


def test_a_geometry_that_does_not_converge_fails_the_step_and_says_so():
    model, geometry, problem = build(['curves.load.points=[[0.0, 0.0], [1.0, 1500.0]]',
                                      'curves.load.interpolation="linear"', 'geometry.motion="updated"',
                                      "solver.geometry_iterations=1", "solver.geometry_rtol=1e-9"])
    problem.set_time(1.0, 1.0)
    problem.predict(1.0, False)
    with pytest.raises(SolveError, match=r"step 1, t = 1 s: the geometry did not converge in 1 re-solves.*"
                       r"misses \[m\] after each solve: \S+, \S+$"):
        problem.solve(1, 1.0)
    problem.destroy()


def test_geometry_atol_is_the_floor_below_which_the_geometry_has_converged():
    sets = ['curves.load.points=[[0.0, 0.0], [1.0, 1500.0]]', 'curves.load.interpolation="linear"',
            'geometry.motion="updated"', "solver.geometry_iterations=1", "solver.geometry_rtol=1e-9"]
    misses = []
    for atol in (1e-30, 1.0):     # metres: far below the re-solve's miss, far above the whole motion
        model, geometry, problem = build([*sets, f"solver.geometry_atol={atol}"])
        problem.set_time(1.0, 1.0)
        problem.predict(1.0, False)
        try:
            problem.solve(1, 1.0)
            misses.append(None)
        except SolveError as e:
            misses.append(str(e))
        problem.destroy()
    assert misses[0] is not None and "floor 1e-30 m" in misses[0] and misses[1] is None


def test_the_geometry_failure_says_when_a_shorter_step_will_not_help():
    contracting = geometry_failure(3, 2.5, [1e-6, 1e-7], 1e-5, 1e-3, 1e-9)
    stagnating = geometry_failure(3, 2.5, [1e-6, 2e-8, 1.5e-8], 1e-6, 1e-3, 1e-9)
    assert "2 re-solves" in stagnating and "1.50e-02 times" in stagnating and "1.00e-06, 2.00e-08, 1.50e-08" in stagnating
    assert "geometry_atol" in stagnating and "geometry_atol" not in contracting
