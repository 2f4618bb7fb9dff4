"""The space–time report's numbers: time-corrected references, the study's table, missing runs.
(benchmarks/space_time/analysis.py, issue 18)"""

import math

import numpy as np
import pytest

from benchmarks.space_time import analysis, convergence, runs


def test_missing_runs_are_listed():
    expected = runs.plan(sets=[1], rungs=[0], dts=[1], schemes=["bdf2"], ref_level=0, ref_dt=1, ref_scheme="bdf2")
    failed_run = {"set": 1, "rung": "L0", "dt": 1.0, "scheme": "bdf2", "name": "L0_1_bdf2", "status": "failed"}
    missing, failed = analysis.missing_runs(expected, [failed_run])
    assert missing == [] and failed[0]["name"] == "L0_1_bdf2"
    assert analysis.missing_runs(expected, [])[0] == expected
    on_two = dict(failed_run, ranks=2, name="L0_1_bdf2_r2", status="completed")
    assert analysis.missing_runs(expected, [on_two]) == ([], [])          # a 1-rank run made on 2 ranks counts
    assert analysis.missing_runs([runs.Run(1, "L0", 1.0, "bdf2", 2)], [dict(failed_run, status="completed")])[0] \
        == [runs.Run(1, "L0", 1.0, "bdf2", 2)]



def test_the_refined_meshs_two_run_ladder_extrapolates_with_l3s_order_and_corrects_the_reference_first():
    """Set3's time error on the refined mesh is not L3's (findings, seventeenth try): its own ladder
    (Δt = 1, 0.5 s) has no order of its own, takes L3's, and is the one the reference is corrected by."""
    ref = runs.Run(3, "L8", 1.0, "bdf2@0.05+fp", 2)
    assert runs.time_ladder_rungs(3) == ("L3", "refined") and runs.time_ladder_rungs(1) == ("L3",)
    fine = runs.Run(3, "refined", 0.5, "bdf2+fp", 2)
    assert [r.name for r in runs.time_ladder(ref, "refined")] == ["refined_1_bdf2+fp_r2", fine.name]
    assert fine in runs.ladder([3]) and runs.Run(1, "refined", 0.5, "bdf2+fp", 2) not in runs.ladder([1])
    assert runs.extra_overrides(fine, ["time.end=6"]) == ["time.end=6", "solver.rtol=1e-9", "solver.stol=1e-9"]
    t = np.linspace(0.0, 855.0, 400)
    exact = 100 + 50 * np.sin(t / 60.0)
    g, h = np.cos(t / 25.0), np.sin(t / 35.0)
    probes = {(3, ref.name): {"time": t, "ldf_pct": exact + 0.02 * g}}
    for dt in (1.0, 0.5, 0.25):                               # L3: 0.4·Δt²·g; refined: 0.2·Δt²·h, its own shape
        probes[3, runs.Run(3, "L3", dt, "bdf2+fp").name] = {"time": t, "ldf_pct": exact + 0.4 * dt ** 2 * g}
    probes[3, "L3_1_bdf2@0.05+fp"] = {"time": t, "ldf_pct": exact + 0.04}
    probes[3, "refined_1_bdf2@0.05+fp"] = {"time": t, "ldf_pct": exact + 0.03}
    probes[3, "refined_1_bdf2@0.05,0.005+fp"] = {"time": t, "ldf_pct": exact - 0.01}
    probes[3, "refined_1_bdf2+fp"] = {"time": t, "ldf_pct": exact + 0.2 * h}
    lines, extrapolated, order = analysis.ladder_extrapolation(probes, 3, ref, "refined")
    assert extrapolated is None and math.isnan(order) and "needs refined_0.5_bdf2+fp" in lines[0]
    probes[3, "refined_0.5_bdf2+fp"] = {"time": t, "ldf_pct": exact + 0.05 * h}
    lines, extrapolated, order = analysis.ladder_extrapolation(probes, 3, ref, "refined")
    assert extrapolated is None and len(lines) == 1            # two runs and no order given: no extrapolation
    lines, extrapolated, order = analysis.ladder_extrapolation(probes, 3, ref, "refined", 2.0)
    assert order == 2.0 and "extrapolated with L3's, p = 2.00" in lines[1]
    assert np.allclose(extrapolated["ldf_pct"], exact)
    lines, e = convergence.time_ladder_lines(probes, 3, ref)
    assert e == pytest.approx(0.03, abs=1e-9)                 # the refined mesh's own, not L3's 0.04
    assert any("refined at tolerance 0.05 against the extrapolated solution: RMSE 0.030" in x for x in lines)
    assert any("refined at bdf2@0.05,0.005+fp against the extrapolated solution: RMSE 0.010" in x for x in lines)
    how, corrected = analysis.time_corrected(probes, 3, ref)
    assert how.endswith("(the extrapolated fixed-step refined − refined at 0.05)")
    assert np.allclose(corrected["ldf_pct"], exact + 0.02 * g - 0.03)
    # L3's ladder outside the asymptotic range: no order to lend, so the refined one extrapolates neither
    probes[3, "L3_0.25_bdf2+fp"] = {"time": t, "ldf_pct": exact + 0.4 * (0.5 ** 2 - 0.75 / 2) * g}
    assert analysis.time_corrected(probes, 3, ref) is None          # nor has any rung both tolerances
    assert math.isnan(convergence.time_ladder_lines(probes, 3, ref)[1])



def test_the_time_ladder_compares_each_pair_at_the_coarser_runs_step_times():
    """Not on the reference's output times: interpolating a curved probe between 1 s samples errs by
    about Δt²/8·|u''| (0.7 here), an O(Δt²) error of its own on top of BDF2's."""
    ref = runs.Run(1, "L8", 1.0, "bdf2@0.05", 2)
    t_ref = np.linspace(0.0, 855.0, 331)                     # adaptive output times, off the ladder's grid
    probes = {(1, ref.name): {"time": t_ref, "ldf_pct": 100.0 + 0.0 * t_ref}}

    def u(t):
        return 100.0 + 50.0 * np.sin(t / 3.0)

    def g(t):
        return np.cos(t / 25.0)

    for dt in (1.0, 0.5, 0.25):                               # each run at its own steps, a 0.4·Δt²·g error
        t = np.arange(0.0, 855.0 + 1e-9, dt)
        probes[1, runs.Run(1, "L3", dt, "bdf2").name] = {"time": t, "ldf_pct": u(t) + 0.4 * dt ** 2 * g(t)}
    lines, extrapolated, order = analysis.ladder_extrapolation(probes, 1, ref)
    assert order == pytest.approx(2.0, abs=0.01)
    t1 = np.arange(5.0, 855.0 + 1e-9, 1.0)
    assert f"RMSE {0.4 * 0.75 * np.sqrt(np.mean(g(t1) ** 2)):.3f}," in lines[0]
    assert "p = 2.00;" in lines[2]
    assert np.array_equal(extrapolated["time"], t_ref)        # the extrapolation is on the reference's times



def test_mesh_table_against_the_finest_rung_or_a_given_reference():
    t = np.arange(0.0, 200.0, 1.0)
    stats, probes = [], {}
    for rung, cells, shift in (("coarse", 17127, 2.0), ("L5", 32015, 1.0), ("L7", 120000, 0.0)):
        for scheme, extra in (("backward_euler", 0.0), ("bdf2@0.05", 0.5)):
            r = runs.Run(1, rung, 1.0, scheme)
            stats.append({"set": 1, "rung": rung, "dt": 1.0, "scheme": scheme, "ranks": 1, "name": r.name,
                          "status": "completed", "cells": cells})
            probes[1, r.name] = {"time": t, "ldf_pct": np.full_like(t, 100 + shift + extra)}
    rows = analysis.mesh_table(stats, probes, 1)
    assert [r["rung"] for r in rows] == ["coarse", "L5"] and rows[-1]["against"] == "L7"
    assert rows[-1]["rmse"] == pytest.approx(1.0)
    assert rows[0]["rmse"] == pytest.approx(2.0) and rows[0]["n"] == 151 and rows[0]["paper"] == 5.5
    assert rows[0]["study_rmse"] == pytest.approx(2.0 / math.sqrt(151))
    ref = {"time": np.arange(0.0, 200.0, 3.7), "ldf_pct": np.full(55, 100.0)}      # other output times
    rows = analysis.mesh_table(stats, probes, 1, 1.0, "bdf2@0.05", ("L8_1_bdf2@0.05", ref))
    assert [round(r["rmse"], 9) for r in rows] == [2.5, 1.5, 0.5] and rows[0]["against"] == "L8_1_bdf2@0.05"
    lone = [s for s in stats if s["rung"] == "coarse"]          # one rung only: nothing to compare
    assert analysis.mesh_table(lone, probes, 1) == []
    r8 = runs.Run(1, "L8", 1.0, "bdf2@0.05")                      # the reference among the rungs: no row
    stats.append({"set": 1, "rung": "L8", "dt": 1.0, "scheme": "bdf2@0.05", "ranks": 2, "name": r8.name,
                  "status": "completed", "cells": 236803})
    probes[1, r8.name] = ref
    rows = analysis.mesh_table(stats, probes, 1, 1.0, "bdf2@0.05", (r8.name, ref))
    assert [r["rung"] for r in rows] == ["coarse", "L5", "L7"]



def test_time_corrected_reference_adds_the_change_of_halved_steps_on_a_coarser_rung():
    ref = runs.Run(1, "L8", 1.0, "bdf2@0.05")
    t = np.arange(0.0, 100.0, 1.0)
    probes = {(1, ref.name): {"time": t, "ldf_pct": 100 + 0 * t}}
    assert analysis.time_corrected(probes, 1, ref) is None
    probes[1, "L3_1_bdf2@0.05"] = {"time": t, "ldf_pct": 100 + 0.1 * t}
    probes[1, "L3_1_bdf2@0.00625"] = {"time": t, "ldf_pct": 100 + 0.1 * t - 0.2}
    probes[1, "L5_1_bdf2@0.05"] = {"time": t, "ldf_pct": 101 + 0 * t}
    probes[1, "L5_1_bdf2@0.00625"] = {"time": t, "ldf_pct": 100.7 + 0 * t}      # the finest pair: −0.3
    how, p = analysis.time_corrected(probes, 1, ref)
    assert "L5 at 0.00625" in how and np.allclose(p["ldf_pct"], 99.7)
    stats = [{"set": 1, "rung": "L5", "dt": 1.0, "scheme": "bdf2@0.05", "ranks": 1, "name": "L5_1_bdf2@0.05",
              "status": "completed"}]
    row = analysis.error_rows(stats, probes, {1: ref})[0]
    assert row["rmse"] == pytest.approx(1.0) and row["rmse_time_corrected"] == pytest.approx(1.3)
