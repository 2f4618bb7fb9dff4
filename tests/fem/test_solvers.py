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
