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
from poroframe.fem.problem import (GEOMETRY_STALL, Problem, geometry_failure, geometry_verdict,
                                  shorter_step_may_help)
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


# the misses [m] after each solve of step 209 of the phalanx R3 (Set3, fixed point, 2 ranks) at
# t = 394.264 s and then 394.132, 394.066 and 394.033 s, each with half the Δt of the one before;
# the floor was 1.67e-9 m (1e-7 of the diagonal) and the step was redone 13 times before the run failed
R3_FLOOR = 1.67e-9
R3_MISSES = [[1.01e-06, 1.41e-07, 5.03e-08, 1.04e-08, 4.88e-09, 2.00e-09],
             [5.05e-07, 7.52e-08, 2.35e-08, 6.28e-09, 2.04e-09, 1.74e-09],
             [2.54e-07, 4.55e-08, 1.28e-08, 6.38e-09, 2.58e-09, 1.90e-09],
             [1.29e-07, 3.18e-08, 1.10e-08, 6.41e-09, 2.80e-09, 1.93e-09]]


def verdicts(misses, floor):
    """The verdict after each solve, with the increment large enough that only the floor can converge."""
    return [geometry_verdict(misses[:k + 1], 1.0, 1e-30, floor) for k in range(len(misses))]


def test_a_geometry_miss_that_has_stalled_near_the_floor_is_accepted():
    """R3's step 209: the first attempt still contracts (2.0e-9 after 4.9e-9) and goes on; the next,
    which stalls at 1.74e-9 m, is accepted instead of being redone with ever shorter steps."""
    assert verdicts(R3_MISSES[0], R3_FLOOR) == ["again"] * 6
    assert verdicts(R3_MISSES[1], R3_FLOOR) == ["again"] * 5 + ["stalled"]
    assert all(verdicts(m, R3_FLOOR)[-1] == "stalled" for m in R3_MISSES[1:])
    # a stall far above the floor is not accepted, nor is a fast contraction that is still above it
    assert verdicts(R3_MISSES[1], R3_MISSES[1][-1] / (1.01 * GEOMETRY_STALL))[-1] == "again"
    assert geometry_verdict([1e-8, 2e-9], 1.0, 1e-30, R3_FLOOR) == "again"
    assert geometry_verdict([1e-8, 1.6e-9], 1.0, 1e-30, R3_FLOOR) == "converged"
    assert geometry_verdict([1e-6, 1e-8], 1e-5, 1e-2, R3_FLOOR) == "converged"   # the relative criterion


def test_a_geometry_stall_that_a_shorter_step_does_not_reduce_is_reported_at_once():
    """Above the accepted stall (the L8 reference's 0.7-4e-8 m at Δt from 6.7 s to 0.83 s, with the
    default floor): the first stalled attempt is retried; when the attempt with half the step stalls
    at more than half that miss, a still shorter step is not tried."""
    l8 = [[3.1e-7, 9.0e-8, 4.1e-8, 3.0e-8], [1.6e-7, 6.2e-8, 3.8e-8, 2.9e-8]]
    assert [verdicts(m, R3_FLOOR)[-1] for m in l8] == ["again", "again"]
    assert shorter_step_may_help(l8[0], None)                  # nothing to compare with yet
    assert not shorter_step_may_help(l8[1], l8[0][-1])
    assert shorter_step_may_help([1.6e-7, 6.2e-8, 1.2e-8], l8[0][-1])   # halved by the shorter step
    assert shorter_step_may_help([1.6e-7, 2e-8], l8[0][-1])    # still contracting: more re-solves may do
    message = geometry_failure(209, 394.0, l8[1], 1e-6, 1e-2, R3_FLOOR, l8[0][-1])
    assert "the attempt with the longer step stalled at 3.0e-08 m" in message and "geometry_atol" in message


def replay(problem, misses):
    """Make the problem measure the given misses [m] (increment 1 mm) while it really re-solves."""
    measured = iter([[m, 1e-3] for m in misses])
    problem._max_norms = lambda *arrays: next(measured)


def test_the_problem_accepts_a_stalled_geometry_and_stops_retrying_a_hopeless_one():
    """The fixed point's rules in a real solve, the misses replayed from the phalanx: R3's stall
    near the floor passes after its six solves; a stall above it is retried once, not again."""
    model, geometry, problem = build(['curves.load.points=[[0.0, 0.0], [1.0, 1500.0]]',
                                      'curves.load.interpolation="linear"', 'geometry.motion="updated"',
                                      "solver.geometry_iterations=5", "solver.geometry_rtol=1e-9",
                                      f"solver.geometry_atol={R3_FLOOR}"])
    problem.set_time(1.0, 1.0)
    problem.predict(1.0, False)
    replay(problem, R3_MISSES[1])
    single = problem.solver.solve
    calls = []
    problem.solver.solve = lambda: calls.append(1) or single()
    problem.solve(1, 1.0)
    assert len(calls) == 6
    hopeless = [[3.1e-7, 2.0e-7, 1.2e-7, 7.0e-8, 4.1e-8, 3.0e-8], [1.6e-7, 9.0e-8, 6.2e-8, 4.5e-8, 3.8e-8, 2.9e-8]]
    failures = []
    for misses in hopeless:
        replay(problem, misses)
        with pytest.raises(SolveError) as failure:
            problem.solve(2, 2.0)
        failures.append(failure.value)
    assert [f.retry for f in failures] == [True, False]
    assert "the longer step stalled at 3.0e-08 m" in str(failures[1]) and "longer step" not in str(failures[0])
    replay(problem, hopeless[1])
    with pytest.raises(SolveError) as failure:
        problem.solve(3, 3.0)          # another step: nothing to compare with, so it may be retried
    assert failure.value.retry
    problem.destroy()
