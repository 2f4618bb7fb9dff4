"""Solver presets (poroframe.fem.solvers, fem.NewtonSolver): every preset reaches the solution of the
published direct solver; the kept-preconditioner presets factorise far less; adaptive steps
agree with fixed ones; the same on 2 ranks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.helpers import SCENARIOS, read_probes, run_cli, run_inprocess

COLUMN = SCENARIOS / "column_monophasic.toml"       # solid + IF + vascular: nonlinear laws
SHORT = ["time.end=17.0", "output.every=0", "output.plot=false"]


@pytest.fixture(scope="module")
def direct(tmp_path_factory):
    return run_inprocess(COLUMN, tmp_path_factory.mktemp("direct") / "r", SHORT + ['solver.preset="direct"'])


@pytest.mark.parametrize("preset", ["lagged", "chord", "fieldsplit"])
def test_presets_reach_the_direct_solution(tmp_path, direct, preset):
    info_d, ref = direct
    info, probes = run_inprocess(COLUMN, tmp_path / "r", SHORT + [f'solver.preset="{preset}"',
                                                                  "solver.max_iterations=40"])
    assert info["status"] == "completed"
    for name in ("p_l_bottom", "p_b_bottom", "u_top"):
        scale = np.max(np.abs(ref[name]))
        assert np.max(np.abs(probes[name] - ref[name])) <= 1e-6 * scale, name
    s, sd = info["statistics"], info_d["statistics"]
    assert sd["factorisations"] == sd["newton_iterations"]          # the published solver
    if preset in ("lagged", "chord"):
        assert s["factorisations"] <= sd["factorisations"] / 3
    if preset != "chord":
        assert s["linear_iterations"] > s["newton_iterations"]       # Krylov iterations counted
    assert set(s["profile_s"]) == {"residual", "jacobian", "pc_setup", "linear_solve"}


def test_adaptive_steps_land_on_the_load_curve_and_agree(tmp_path, direct):
    _, ref = direct
    info, probes = run_inprocess(COLUMN, tmp_path / "r", SHORT + [
        "time.adaptive=true", 'time.predictor="linear"', "time.error_tolerance=3e-2",
        'solver.preset="chord"', "solver.max_iterations=40", "time.end=25.0"])
    t = probes["time"]
    assert 10.0 in t and 15.0 in t and t[-1] == 25.0       # stabilisation end and ramp end
    assert info["statistics"]["steps"] < 40                   # fixed: 50 steps of 0.5 s
    steps = np.genfromtxt(tmp_path / "r" / "steps.csv", delimiter=",", names=True)
    assert len(steps) == info["statistics"]["steps"]
    v = np.interp(ref["time"], t, probes["p_l_bottom"])
    assert np.max(np.abs(v - ref["p_l_bottom"])) < 0.05 * np.max(np.abs(ref["p_l_bottom"]))


def test_a_failed_step_is_retried_with_a_shorter_step(tmp_path):
    """max_iterations = 2 with the chord method fails the first loaded steps: the adaptive run
    cuts Δt back and still completes; a fixed run stops with the step, time and field named."""
    sets = SHORT + ['solver.preset="chord"', "solver.max_iterations=2", "solver.refactor_newton=1"]
    info, _ = run_inprocess(COLUMN, tmp_path / "a", sets + ["time.adaptive=true", "time.dt_min=1e-3"])
    assert info["status"] == "completed" and info["statistics"]["rejected_steps"] > 0
    with pytest.raises(Exception) as e:
        run_inprocess(COLUMN, tmp_path / "f", sets)
    assert "Newton did not converge" in str(e.value) and "t = " in str(e.value)
    failed = json.loads((tmp_path / "f" / "run.json").read_text())
    assert failed["status"] == "failed" and "field" in failed["message"]
    assert len(read_probes(tmp_path / "f")["time"]) >= 1       # what was computed is kept


@pytest.mark.mpi
@pytest.mark.parametrize("preset", ["chord", "fieldsplit"])
def test_presets_on_two_ranks(tmp_path, direct, preset):
    _, ref = direct
    sets = SHORT + [f'solver.preset="{preset}"', "solver.max_iterations=40"]
    args = ["run", COLUMN, "--quiet", "--out", tmp_path / "r2"]
    for s in sets:
        args += ["--set", s]
    proc = run_cli(args, ranks=2)
    assert proc.returncode == 0, proc.stderr[-2000:]
    probes = read_probes(tmp_path / "r2")
    for name in ("p_l_bottom", "p_b_bottom", "u_top"):
        scale = np.max(np.abs(ref[name]))
        assert np.max(np.abs(probes[name] - ref[name])) <= 1e-6 * scale, name


def _solve_errors(tmp_path, dt, variants):
    """The largest error of the column's probes (each relative to its largest value) over t = 0-40 s
    at fixed BDF2 steps of ``dt`` [s] with the chord method, for each of the Newton options
    ``variants`` {name: sets}, against the same steps solved to rtol = 1e-12: the error of stopping
    each solve, without the time error."""
    base = ["output.every=0", "output.plot=false", 'solver.preset="chord"', "solver.stol=0",
            'time.scheme="bdf2"', 'time.predictor="linear"', "time.end=40", f"time.dt={dt}"]
    _, tight = run_inprocess(COLUMN, tmp_path / f"tight{dt}", [*base, "solver.rtol=1e-12"])
    errors = {}
    for name, sets in variants.items():
        _, loose = run_inprocess(COLUMN, tmp_path / f"{name}{dt}", [*base, *sets])
        errors[name] = max(np.max(np.abs(loose[k] - tight[k])) / np.max(np.abs(tight[k]))
                           for k in ("p_l_bottom", "p_b_bottom", "u_top"))
    return errors


def test_the_increment_test_keeps_the_solves_error_from_adding_up_over_the_steps(tmp_path):
    """rtol is relative to the run's largest residual, so four times the steps accept four times the
    stopped solves' error (measured: 4.0e-7 at Δt = 0.5 s, 1.1e-5 at 0.125 s); with increment_rtol
    each solve stops relative to its step's own change and the error does not grow (1.9e-5, 9.4e-6)."""
    variants = {"plain": ["solver.rtol=1e-6"], "increment": ["solver.rtol=1e-4", "solver.increment_rtol=1e-3"]}
    long, short = (_solve_errors(tmp_path, dt, variants) for dt in (0.5, 0.125))
    errors = {name: [long[name], short[name]] for name in variants}
    print(f"\nthe solves' error at Δt = 0.5 and 0.125 s: {errors}")
    assert errors["plain"][1] > 5 * errors["plain"][0]
    assert errors["increment"][1] < 2 * errors["increment"][0]
    assert max(errors["increment"]) < 1e-4


def test_a_step_the_increment_test_holds_back_fails_and_says_why(tmp_path):
    sets = SHORT + ['solver.preset="chord"', "solver.max_iterations=2", "solver.rtol=1e-3", "solver.stol=0",
                    "solver.increment_rtol=1e-9"]
    with pytest.raises(Exception) as e:
        run_inprocess(COLUMN, tmp_path / "f", sets)
    assert "the residual passed rtol = 0.001, but the Newton update stayed above increment_rtol = 1e-09" in str(e.value)
    # with the iterations the chord method needs, the same test passes every step
    info, _ = run_inprocess(COLUMN, tmp_path / "ok", [*sets, "solver.max_iterations=10"])
    assert info["status"] == "completed"


@pytest.mark.mpi
def test_the_increment_test_on_two_ranks_with_an_inexact_solver(tmp_path, direct):
    """increment_rtol with the fieldsplit preset (Krylov solves to a forcing tolerance) on 2 ranks:
    the step's change and the updates are summed over the ranks, and the run reaches the direct
    solution."""
    _, ref = direct
    args = ["run", COLUMN, "--quiet", "--out", tmp_path / "r2"]
    for s in SHORT + ['solver.preset="fieldsplit"', "solver.max_iterations=40", "solver.increment_rtol=1e-4"]:
        args += ["--set", s]
    proc = run_cli(args, ranks=2)
    assert proc.returncode == 0, proc.stderr[-2000:]
    probes = read_probes(tmp_path / "r2")
    for name in ("p_l_bottom", "p_b_bottom", "u_top"):
        scale = np.max(np.abs(ref[name]))
        assert np.max(np.abs(probes[name] - ref[name])) <= 1e-6 * scale, name


PHALANX = SCENARIOS / "phalanx_set1_draft.toml"
SMALL_PHALANX = ["geometry.size_probe=1.0e-3", "geometry.size_inlet=2.0e-3", "geometry.size_far=3.0e-3",
                 "output.every=0", "output.plot=false", "time.end=8.0"]


def test_fieldsplit_on_the_phalanx_reaches_the_chord_solution(tmp_path):
    """The block preset on the phalanx (the case the former fieldsplit preset could not solve:
    the blood flux made the p_l block indefinite): same probes as chord to the Newton
    tolerance, a bounded Krylov count, and the preset recorded in run.json."""
    _, ref = run_inprocess(PHALANX, tmp_path / "c", SMALL_PHALANX + ['solver.preset="chord"'])
    info, probes = run_inprocess(PHALANX, tmp_path / "f", SMALL_PHALANX + ['solver.preset="fieldsplit"'])
    assert info["status"] == "completed" and info["solver_preset"] == "fieldsplit"
    for name in ("ldf_pct", "u_probe", "eps_b_ldf"):
        ok = np.isfinite(ref[name])
        scale = np.max(np.abs(ref[name][ok]))
        assert np.max(np.abs(probes[name][ok] - ref[name][ok])) <= 1e-5 * scale, name
    s = info["statistics"]
    assert s["linear_iterations"] / s["newton_iterations"] < 40
    assert s["factorisations"] < s["newton_iterations"] / 2       # hierarchies kept


def test_the_lagged_jacobian_saves_assemblies_not_accuracy(tmp_path, monkeypatch):
    """fieldsplit's Jacobian lag (JACOBIAN_LAG): fewer Jacobian assemblies than Newton
    iterations, and the same probes as without the lag to the Newton tolerance."""
    from poroframe.fem import newton, solvers

    assemblies = []
    assemble = newton.NewtonSolver._assemble_jacobian
    monkeypatch.setattr(newton.NewtonSolver, "_assemble_jacobian",
                        lambda self, M, form: (assemblies.append(M.handle == self._A.handle), assemble(self, M, form)))
    sets = SMALL_PHALANX + ['solver.preset="fieldsplit"']
    lagged, p_lag = run_inprocess(PHALANX, tmp_path / "lag", sets)
    j_lag, assemblies[:] = sum(assemblies), []
    monkeypatch.setitem(solvers.JACOBIAN_LAG, "fieldsplit", 1)
    every, p_every = run_inprocess(PHALANX, tmp_path / "every", sets)
    j_every = sum(assemblies)
    n_lag, n_every = (i["statistics"]["newton_iterations"] for i in (lagged, every))
    assert lagged["status"] == every["status"] == "completed"
    assert j_every == n_every                      # without the lag: one Jacobian per iteration
    assert j_lag < n_lag                           # with it: fewer
    for name in ("ldf_pct", "u_probe"):
        ok = np.isfinite(p_every[name])
        scale = np.max(np.abs(p_every[name][ok]))
        assert np.max(np.abs(p_lag[name][ok] - p_every[name][ok])) <= 1e-5 * scale, name


def test_auto_takes_chord_on_small_meshes_and_fieldsplit_on_big_ones():
    from poroframe.fem.solvers import AUTO_CELLS, petsc_options, resolve

    assert resolve("auto", AUTO_CELLS - 1) == "chord" and resolve("auto", AUTO_CELLS) == "fieldsplit"
    assert resolve("direct", 10**9) == "direct"
    base = {"preset": "auto", "line_search": "basic", "max_iterations": 10, "linear_solver": "mumps",
            "linear_rtol": 1e-8}
    assert petsc_options(base, cells=100)["ksp_type"] == "preonly"
    assert petsc_options(base, cells=10**6)["pc_type"] == "fieldsplit"


def test_a_row_combination_with_a_lone_dirichlet_source_is_refused(tmp_path):
    """p_b fixed on a face where p_l is not: adding the blood equation to the p_l row there would
    add the blood's reaction flux; the block preset refuses with the phase, rows and region."""
    from poroframe.errors import PluginError

    sets = SHORT + ['solver.preset="fieldsplit"', 'boundary.bottom.p_b=0.0']
    with pytest.raises(PluginError) as e:
        run_inprocess(COLUMN, tmp_path / "r", sets)
    message = str(e.value)
    assert "vascular" in message and "'p_b' is fixed on 'bottom'" in message and "chord" in message
