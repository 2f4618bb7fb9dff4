"""The pure parts of benchmarks/space_time.py (issue 18): the plan, the cost estimates, the budget,
the run states for resuming, the copy of a run's small outputs, and the error metrics."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from benchmarks import space_time as st
from poroframe.core import scenario as sc
from poroframe.core.plugin import load_registry
from tests.helpers import SCENARIOS, good_checkpoint


def test_plan_holds_the_ladder_and_one_reference_per_set_once():
    runs = st.plan()
    assert len(runs) == 3 * (9 + 2) * 5 * 2 + 3        # the ladder and the (probe-controlled) references
    assert len(set(runs)) == len(runs)
    assert st.Run(2, "L8", 0.25, "bdf2") in runs
    assert {st.reference_of(s) for s in st.SETS} <= set(runs)
    extra = st.plan(sets=[1], rungs=[0], dts=[1], schemes=["bdf2"], ref_level=9, ref_dt=0.125, ref_scheme="bdf2")
    assert extra == [st.Run(1, "L0", 1.0, "bdf2"), st.Run(1, "L9", 0.125, "bdf2")]
    assert st.plan(sets=[3], only_reference=True) == [st.Run(3, "L8", 1.0, "bdf2@0.05+fp")]   # REF_SCHEMES
    assert st.plan(sets=[3], only_reference=True, ref_scheme="bdf2@0.1") == [st.Run(3, "L8", 1.0, "bdf2@0.1")]
    same = st.plan(sets=[1], rungs=[8], dts=[1], schemes=["bdf2@0.05"])   # the ladder's own run
    assert same == [st.Run(1, "L8", 1.0, "bdf2@0.05")]


def test_probe_controlled_schemes_their_overrides_steps_and_half_resolution():
    assert st.scheme_parts("bdf2") == ("bdf2", None) and st.scheme_parts("bdf2@0.05") == ("bdf2", 0.05)
    for bad in ("bdf3", "bdf2@", "bdf2@-1", "bdf2@x"):
        with pytest.raises(SystemExit, match="scheme"):
            st.scheme_parts(bad)
    o = st.run_overrides(st.Run(1, "L8", 1.0, "bdf2@0.05"), 10)
    assert 'time.scheme="bdf2"' in o and "time.adaptive=true" in o and "time.probe_tolerance=0.05" in o
    assert 'time.error_probe="ldf_pct"' in o and "time.dt=1" in o and "time.dt_max=10" in o
    # the cap scales with Δt: at Δt/2 (and TOL/8) every step length of the controller is halved
    assert "time.dt_max=5" in st.run_overrides(st.Run(1, "L3", 0.5, "bdf2@0.00625"), 10)
    assert not any("adaptive" in x or "dt_max" in x for x in st.run_overrides(st.Run(1, "L0", 1.0, "bdf2"), 10))
    assert st.steps_of(1.0, 855.0, 0.0, "bdf2@0.05") == 257
    assert st.steps_of(1.0, 855.0, 0.0, "bdf2@0.4") == math.ceil(257 / 2 - 1e-9)      # 8^(1/3) = 2
    assert st.steps_of(1.0, 855.0, 427.5, "bdf2@0.05") == 129
    assert st.half_resolution(st.Run(1, "L8", 1.0, "bdf2@0.05", 2)) == st.Run(1, "L5", 1.0, "bdf2@0.4")
    assert st.half_resolution(st.Run(1, "L8", 0.25, "bdf2")) == st.Run(1, "L5", 0.5, "bdf2")
    args = st.parser().parse_args(["plan", "--schemes", "bdf2@0.2", "backward_euler"])
    assert args.schemes == ["bdf2@0.2", "backward_euler"] and args.ref_scheme is None
    with pytest.raises(SystemExit):
        st.parser().parse_args(["plan", "--schemes", "rk4"])


def test_the_geometry_fixed_point_is_a_scheme_suffix_kept_by_every_derived_run():
    assert st.scheme_parts("bdf2@0.05+fp") == ("bdf2", 0.05) and st.scheme_parts("bdf2+fp") == ("bdf2", None)
    assert st.fixed_point("bdf2@0.05+fp") == ("bdf2@0.05", True) and st.fixed_point("bdf2@0.05") == ("bdf2@0.05", False)
    for bad in ("bdf2@+fp", "bdf2+f", "fp"):
        with pytest.raises(SystemExit, match="scheme"):
            st.scheme_parts(bad)
    fp, lag = st.Run(3, "L8", 1.0, "bdf2@0.05+fp", 2), st.Run(3, "L8", 1.0, "bdf2@0.05", 2)
    assert fp.name == "L8_1_bdf2@0.05+fp_r2" != lag.name
    assert "solver.geometry_iterations=5" in st.run_overrides(fp, 10)
    assert "solver.geometry_iterations=0" in st.run_overrides(lag, 10)       # explicit: a default change
    assert "solver.geometry_iterations=0" in st.run_overrides(st.Run(1, "L0", 1.0, "backward_euler"), 10)
    assert st.half_resolution(fp) == st.Run(3, "L5", 1.0, "bdf2@0.4+fp")
    assert st.coarser(fp, 1).scheme == "bdf2@0.1+fp" and st.coarser(lag, 1).scheme == "bdf2@0.1"
    assert st.with_tolerance("bdf2@0.05+fp", 0.00625) == "bdf2@0.00625+fp"
    assert st.Run(3, "L4", 1.0, "bdf2@0.05+fp", 2) in st.ladder([3])           # the defaults' candidates
    assert st.Run(3, "refined", 1.0, "bdf2@0.05+fp", 2) in st.ladder([3])      # the study's meshes too
    assert st.geometry_label({"solver": {"geometry_iterations": 5}}) == "fixed point (5)"
    assert st.geometry_label({"solver": {}}) == st.geometry_label({}) == "lagged"
    args = st.parser().parse_args(["plan", "--schemes", "bdf2@0.05+fp"])
    assert args.schemes == ["bdf2@0.05+fp"]


def test_a_scheme_can_hold_the_fields_estimate_next_to_the_probes():
    both = "bdf2@0.05,5e-3+fp"
    assert st.scheme_parts(both) == ("bdf2", 0.05) and st.field_tolerance(both) == 0.005
    assert st.field_tolerance("bdf2@0.05+fp") is None and st.field_tolerance("bdf2") is None
    for bad in ("bdf2@0.05,", "bdf2@0.05,-1", "bdf2@0.05,x+fp", "bdf2,5e-3", "bdf2@,5e-3"):
        with pytest.raises(SystemExit, match="scheme"):
            st.scheme_parts(bad)
    o = st.run_overrides(st.Run(3, "refined", 1.0, both, 2), 10)
    assert "time.error_tolerance=0.005" in o and "time.probe_tolerance=0.05" in o
    assert "solver.geometry_iterations=5" in o
    assert not any("error_tolerance" in x for x in st.run_overrides(st.Run(3, "L3", 1.0, "bdf2@0.05+fp"), 10))
    # every step halved: the probe's tolerance / 8 (local error ∝ Δt³), the fields' / 4 (∝ Δt²)
    assert st.with_tolerance(both, 0.00625) == "bdf2@0.00625,0.00125+fp"
    assert st.half_resolution(st.Run(3, "L8", 1.0, both)).scheme == "bdf2@0.4,0.02+fp"
    assert st.fixed_steps(both) == "bdf2+fp"
    assert st.Run(3, "refined", 1.0, both, 2).name == "refined_1_bdf2@0.05,5e-3+fp_r2"
    assert st.parser().parse_args(["plan", "--schemes", both]).schemes == [both]


def test_names_rungs_and_overrides():
    assert st.Run(1, "L-3", 0.5, "bdf2").name == "L-3_0.5_bdf2"
    assert st.Run(1, "refined", 1.0, "backward_euler", 2).name == "refined_1_backward_euler_r2"
    assert [st.rung_name(g) for g in (3, "-3", "L5", "coarse")] == ["L3", "L-3", "L5", "coarse"]
    with pytest.raises(SystemExit, match="rung 'fine'"):
        st.rung_name("fine")
    assert st.rung_overrides("L4") == ["geometry.refinement=4", 'geometry.algorithm="hxt"']
    assert st.rung_overrides("refined")[0].endswith('data/meshes/phalanx_refined.msh"')
    o = st.run_overrides(st.Run(1, "L0", 0.5, "bdf2"), 25)
    assert "time.dt=0.5" in o and 'time.scheme="bdf2"' in o and "checkpoint.every_steps=25" in o


def test_select_filters_each_dimension():
    runs = st.plan()
    sel = st.select(runs, sets=[2], rungs=["coarse", 3], dts=[1], schemes=["bdf2"])
    assert sorted(r.name for r in sel) == ["L3_1_bdf2", "coarse_1_bdf2"]
    assert all(r.set == 2 for r in sel)


def test_cost_estimate_scales_from_the_nearest_smaller_measured_rung():
    cells = {"L0": 1000, "L1": 2000, "L3": 8000, "refined": 35000}
    measured = {("L1", 1): 0.5}
    assert st.s_per_step("L1", 1, measured, cells) == 0.5
    assert st.s_per_step("L3", 1, measured, cells) == pytest.approx(0.5 * 4 ** st.COST_EXPONENT)
    assert st.s_per_step("L0", 1, measured, cells) == pytest.approx(0.5 * 0.5 ** st.COST_EXPONENT)
    assert st.s_per_step("L1", 2, measured, cells) == pytest.approx(0.5 / st.RANK_SPEEDUP)
    prior = st.s_per_step("L0", 1, {}, {"L0": 2 * st.DEFAULT_CELLS})
    assert prior == pytest.approx(st.DEFAULT_S_PER_STEP * 2 ** st.COST_EXPONENT)
    stats = [{"status": "completed", "rung": "L1", "ranks": 1, "steps": 10, "wall_time_s": 4.0},
             {"status": "completed", "rung": "L1", "ranks": 1, "steps": 10, "wall_time_s": 6.0},
             {"status": "failed", "rung": "L3", "ranks": 1, "steps": 3, "wall_time_s": 100.0}]
    assert st.measured_speeds(stats) == {("L1", 1): 0.5}
    assert st.steps_of(0.25, 855.0) == 3420 and st.steps_of(4.0, 855.0, 800.0) == 14


def test_a_runs_cost_estimate_prefers_the_runs_of_its_set_with_its_geometry():
    def rec(set_, scheme, loop_s, rung="refined"):
        return {"status": "completed", "set": set_, "rung": rung, "ranks": 2, "scheme": scheme, "steps": 1,
                "loop_s": loop_s, "wall_time_s": loop_s + 30.0}
    stats = [rec(1, "backward_euler", 3.2), rec(3, "backward_euler", 3.9), rec(1, "bdf2@0.05+fp", 6.4),
             rec(3, "bdf2@0.05+fp", 8.7), rec(3, "bdf2@0.05,0.005+fp", 8.7), rec(1, "bdf2@0.05+fp", 2.0, "L3")]
    assert st.measured_speeds(stats)["refined", 2] == pytest.approx(6.4)        # the median over all of them
    assert st.speeds_for(stats, st.Run(3, "refined", 0.5, "bdf2+fp", 2))["refined", 2] == pytest.approx(8.7)
    assert st.speeds_for(stats, st.Run(3, "refined", 1.0, "backward_euler", 2))["refined", 2] == pytest.approx(3.9)
    lone = st.speeds_for(stats, st.Run(2, "refined", 1.0, "bdf2+fp", 2))    # none of Set2: all of them
    assert lone == st.measured_speeds(stats)
    assert st.speeds_for(stats, st.Run(3, "L3", 1.0, "bdf2+fp", 2))["L3", 2] == pytest.approx(2.0)   # other sets'


def test_budget_runs_what_fits_and_optionally_starts_the_last_one():
    assert st.budget_decision(50, 60, partial=False) == "run"
    assert st.budget_decision(70, 60, partial=False) == "stop"
    assert st.budget_decision(70, 60, partial=True) == "partial"
    assert st.budget_decision(70, -1, partial=True) == "stop"
    a, b, c = st.Run(1, "L0", 1, "bdf2"), st.Run(1, "L1", 1, "bdf2"), st.Run(2, "L0", 1, "bdf2")
    assert st.order_by_cost([a, b, c], {a: 5.0, b: 1.0, c: 5.0}) == [b, a, c]


def _fake_run(d, status, checkpoint_time=None, t_end=6.0):
    d.mkdir(parents=True)
    (d / "run.json").write_text(json.dumps({
        "status": status, "cells": 200, "dofs": 999, "host": "h", "segments": [{}, {}], "solver_preset": "chord",
        "statistics": {"steps": 6, "wall_time_s": 3.0, "wall_time_before_s": 2.0, "peak_memory_mb": 150.0,
                       "newton_iterations": 20, "linear_iterations": 20}}))
    t = np.arange(0.0, t_end + 0.5, 1.0)
    rows = ["time,ldf_pct,ldf_z_pct,u_probe"] + [f"{v},{100 + v},{100 - v},0" for v in t]
    (d / "probes.csv").write_text("\n".join(rows) + "\n")
    if checkpoint_time is not None:
        good_checkpoint(d / "checkpoints" / "step-00000004", {"probes.csv": "time\n"}, time=checkpoint_time)


def test_states_resume_and_collect(tmp_path):
    work, results = tmp_path / "work", tmp_path / "results"
    new, stopped, done = st.Run(1, "L0", 1, "bdf2"), st.Run(1, "L1", 1, "bdf2"), st.Run(1, "L2", 1, "bdf2")
    _fake_run(st.run_dir(work, stopped), "interrupted", checkpoint_time=4.0)
    _fake_run(st.run_dir(work, done), "completed")
    assert [st.state_of(r, work, results) for r in (new, stopped, done)] == ["new", "resume", "collect"]
    assert st.done_until(stopped, work) == 4.0 and st.done_until(new, work) == 0.0
    damaged = st.Run(1, "L3", 1, "bdf2")                # a checkpoint whose write was cut off
    (st.run_dir(work, damaged) / "checkpoints" / "step-00000002").mkdir(parents=True)
    assert st.state_of(damaged, work, results) == "damaged" and st.done_until(damaged, work) == 0.0
    newer = st.run_dir(work, stopped) / "checkpoints" / "step-00000005"      # newer, truncated
    good_checkpoint(newer, {"probes.csv": "time\n1\n"}, time=5.0)
    (newer / "probes.csv").write_text("time\n")
    assert st.state_of(stopped, work, results) == "resume" and st.done_until(stopped, work) == 4.0
    st.append_segment(st.run_dir(work, done), {"status": "interrupted",
                                                "statistics": {"wall_time_s": 2.5, "peak_memory_mb": 180.0}}, 2.6, 3)
    rec = st.collect(done, work, results, is_reference=False)
    assert st.state_of(done, work, results) == "done"
    assert rec["loop_s"] is None and rec["wall_time_s"] == 5.0
    assert rec["peak_memory_mb"] == 180.0 and rec["segments"] == 2
    assert rec["solver"] == {}                       # no scenario.toml in the fake run
    assert rec["solver_preset"] == "chord"           # the preset the run used (auto resolved by its mesh)
    (st.run_dir(work, done) / "scenario.toml").write_text('[solver]\nrtol = 1e-07\npreset = "auto"\n')
    rec = st.collect(done, work, results, is_reference=False)
    assert rec["solver"] == {"rtol": 1e-7, "preset": "auto"} and st.newton_rtol(rec) == 1e-7
    assert st.newton_rtol({"solver": {}}) == st.newton_rtol({}) == 1e-9        # the scenario default
    csv_path, json_path = st.result_paths(results, done)
    p = st.read_probes(csv_path)
    assert list(p) == ["time", "ldf_pct", "ldf_z_pct"] and p["ldf_pct"][-1] == 106.0
    assert json.loads(json_path.read_text())["status"] == "completed"
    _fake_run(st.run_dir(work, new), "failed")
    assert st.collect(new, work, results, False)["status"] == "failed"
    assert st.state_of(new, work, results) == "failed" and not st.result_paths(results, new)[0].exists()


def test_errors_interpolate_the_run_onto_the_reference_times():
    t = np.arange(0.0, 10.01, 0.5)
    ref = {"time": t, "ldf_pct": 100 + t}
    coarse_t = np.arange(0.0, 10.01, 2.0)
    run = {"time": coarse_t, "ldf_pct": 100 + coarse_t + 1.0}       # linear: interpolation exact
    rmse, emax, n = st.errors_against(ref, run)
    assert (rmse, emax, n) == (pytest.approx(1.0), pytest.approx(1.0), 11)   # t ≥ 5 s: 5, 5.5, …, 10
    bumped = {"time": t, "ldf_pct": 100 + t + np.where(t == 7.0, 3.0, 0.0)}
    rmse, emax, n = st.errors_against(ref, bumped)
    assert emax == pytest.approx(3.0) and rmse == pytest.approx(3.0 / math.sqrt(11))
    short = {"time": np.arange(0.0, 8.01, 1.0), "ldf_pct": 100 + np.arange(0.0, 8.01, 1.0)}
    assert math.isnan(st.errors_against(ref, short)[0])
    # the study's metric is the RMSE over the window, sampled every second as its outputs, over sqrt(N)
    assert st.study_rmse(ref, run, window=(5.0, 10.0)) == (pytest.approx(1.0 / math.sqrt(6)), pytest.approx(1.0), 6)
    assert math.isnan(st.study_rmse(ref, short, window=(5.0, 10.0))[0])


def test_cheapest_configuration_within_one_point_for_all_sets():
    rows = []
    for s in (1, 2, 3):
        rows += [{"set": s, "rung": "L2", "dt": 1.0, "scheme": "bdf2", "ranks": 1, "rmse": 0.5, "wall_time_s": 100},
                 {"set": s, "rung": "L1", "dt": 1.0, "scheme": "bdf2", "ranks": 1,
                  "rmse": 0.9 if s < 3 else 1.2, "wall_time_s": 50},
                 {"set": s, "rung": "L3", "dt": 1.0, "scheme": "bdf2", "ranks": 1, "rmse": 0.1, "wall_time_s": 400}]
    rows.append({"set": 1, "rung": "L0", "dt": 1.0, "scheme": "bdf2", "ranks": 1, "rmse": 0.2,
                 "wall_time_s": 1})
    best, missing = st.cheapest_within(rows)
    assert (best["rung"], best["wall_time_s"]) == ("L2", 300) and missing == ["L0_1_bdf2"]
    faster = [dict(r, ranks=2, wall_time_s=60) for r in rows if r["rung"] == "L2"]
    assert st.cheapest_within(rows + faster)[0]["wall_time_s"] == 180      # the fastest rank count
    assert st.cheapest_within(rows[:3])[0] is None
    # the shipped defaults against it: a difference within the between-session spread stays unresolved
    shipped = ("L3", 1.0, "bdf2", 1)
    line, = st.defaults_against_cheapest(rows, best, shipped)
    assert "wall 1200 s over the three sets (+300.0%)" in line and "the defaults should move" in line
    near = [dict(r, rung="L4", wall_time_s=110) for r in rows if r["rung"] == "L2"]
    line, = st.defaults_against_cheapest(rows + near, best, ("L4", 1.0, "bdf2", 1))
    assert "(+10.0%)" in line and "not resolved without a side-by-side timing, so the defaults stay" in line
    assert "are this configuration" in st.defaults_against_cheapest(rows, best, ("L2", 1.0, "bdf2", 1))[0]
    assert st.defaults_against_cheapest(rows, best, ("L9", 1.0, "bdf2", 1)) == []       # the defaults not run
    assert st.defaults_against_cheapest(rows, None, shipped) == []


def test_the_cheapest_configuration_against_the_time_corrected_references_is_found_too():
    rows = []
    for s in (1, 2, 3):
        rows += [{"set": s, "rung": "L5", "dt": 1.0, "scheme": "bdf2", "ranks": 2, "wall_time_s": 100,
                  "rmse": 0.8, "rmse_time_corrected": 1.1 if s == 3 else 0.5},
                 {"set": s, "rung": "refined", "dt": 1.0, "scheme": "bdf2", "ranks": 2, "wall_time_s": 105,
                  "rmse": 0.6, "rmse_time_corrected": 0.9}]
    assert st.cheapest_within(rows)[0]["rung"] == "L5"
    best, _ = st.cheapest_within(rows, key="rmse_time_corrected")
    assert best["rung"] == "refined" and best["rmse"] == {1: 0.9, 2: 0.9, 3: 0.9}
    lines = st.corrected_cheapest_lines(rows)
    assert "refined, Δt = 1 s, bdf2: wall 315 s" in lines[0] and "Set3 0.900" in lines[0]
    assert len(lines) == 1                                                     # the defaults not run
    rung, dt, scheme, ranks = st.SHIPPED_RUN
    shipped = [dict(r, rung=rung, dt=dt, scheme=scheme, ranks=ranks) for r in rows if r["rung"] == "refined"]
    lines = st.corrected_cheapest_lines([r for r in rows if r["rung"] != "refined"] + shipped)
    assert f"{rung}, Δt = {dt:g} s, {scheme}" in lines[0] and "are this configuration" in lines[-1]
    assert st.corrected_cheapest_lines([dict(r, rmse_time_corrected=5.0) for r in rows]) == [
        "Against the time-corrected references: no configuration has all three sets' errors within 1 %-point yet."]
    assert st.corrected_cheapest_lines([r for r in rows if r["set"] != 2]) == []   # a set without the correction


def test_missing_runs_are_listed():
    expected = st.plan(sets=[1], rungs=[0], dts=[1], schemes=["bdf2"], ref_level=0, ref_dt=1, ref_scheme="bdf2")
    failed_run = {"set": 1, "rung": "L0", "dt": 1.0, "scheme": "bdf2", "name": "L0_1_bdf2", "status": "failed"}
    missing, failed = st.missing_runs(expected, [failed_run])
    assert missing == [] and failed[0]["name"] == "L0_1_bdf2"
    assert st.missing_runs(expected, [])[0] == expected
    on_two = dict(failed_run, ranks=2, name="L0_1_bdf2_r2", status="completed")
    assert st.missing_runs(expected, [on_two]) == ([], [])          # a 1-rank run made on 2 ranks counts
    assert st.missing_runs([st.Run(1, "L0", 1.0, "bdf2", 2)], [dict(failed_run, status="completed")])[0] \
        == [st.Run(1, "L0", 1.0, "bdf2", 2)]


def test_renormalised_at_five_seconds_removes_a_late_normalisation():
    t = np.array([0.0, 2.0, 4.0, 6.0, 8.0])
    ldf = np.array([0.0, 1.0, 2.0, 3.0, 4.0])               # linear: ldf(5 s) = 2.5
    run = {"time": t, "ldf": ldf, "ldf_pct": 100 * ldf / 3.0}  # as reported: relative to 6 s
    r = st.renormalised(run)
    assert r["time"].tolist() == [5.0, 6.0, 8.0]
    assert r["ldf_pct"] == pytest.approx([100.0, 120.0, 160.0])


def test_result_names_keep_the_decimal_point_of_dt(tmp_path):
    a, b = st.Run(1, "L0", 0.5, "bdf2"), st.Run(1, "L0", 0.5, "backward_euler")
    assert st.result_paths(tmp_path, a)[0].name == "L0_0.5_bdf2.csv"
    assert st.result_paths(tmp_path, a) != st.result_paths(tmp_path, b)


def test_loop_seconds_and_speeds_exclude_the_set_up(tmp_path):
    (tmp_path / "steps.csv").write_text("time,dt,newton,krylov,factorisations,error,rejected,wall_s\n"
                                        "1,1,3,3,1,,0,0.8\n2,1,3,3,1,,0,1.5\n")
    assert st.loop_seconds(tmp_path / "steps.csv") == 1.5 and st.loop_seconds(tmp_path / "none.csv") is None
    stats = [{"status": "completed", "rung": "L0", "ranks": 1, "steps": 2, "wall_time_s": 9.5, "loop_s": 1.5}]
    assert st.measured_speeds(stats) == {("L0", 1): 0.75}


def test_affordable_keeps_the_references():
    a, b, ref = st.Run(1, "L0", 1, "bdf2"), st.Run(1, "L7", 1, "bdf2"), st.Run(1, "L8", 0.25, "bdf2")
    est = {a: 600.0, b: 30_000.0, ref: 200_000.0}
    assert st.affordable([a, b, ref], {ref}, est, 2.0) == [a, ref]
    assert st.affordable([a, b, ref], {ref}, est, 0.0) == [a, b, ref]


def test_a_reference_made_on_two_ranks_serves_as_the_reference(tmp_path):
    ref2, run = st.Run(1, "L0", 0.5, "bdf2", 2), st.Run(1, "L-3", 1.0, "backward_euler")
    for r, shift in ((ref2, 0.0), (run, 0.5)):
        csv_path, json_path = st.result_paths(tmp_path, r)
        csv_path.parent.mkdir(parents=True, exist_ok=True)
        t = np.arange(0.0, 10.01, 0.5 if r is ref2 else 1.0)
        csv_path.write_text("time,ldf_pct\n" + "".join(f"{v},{100 + v + shift}\n" for v in t))
        json_path.write_text(json.dumps({"set": 1, "rung": r.rung, "dt": r.dt, "scheme": r.scheme,
                                         "ranks": r.ranks, "name": r.name, "status": "completed",
                                         "wall_time_s": 1.0}))
    stats, probes = st.load_results(tmp_path)
    rows = {r["name"]: r for r in st.error_rows(stats, probes, {1: st.reference_of(1, 0, 0.5, ref_scheme="bdf2")})}
    assert rows["L0_0.5_bdf2_r2"]["is_reference"] and rows["L-3_1_backward_euler"]["rmse"] == pytest.approx(0.5)


def test_the_reference_runs_on_the_largest_rank_count():
    runs = st.plan(sets=[1], rungs=[0], dts=[1], schemes=["bdf2"], ranks=[1, 2], ref_level=0, ref_dt=0.5,
                   ref_scheme="bdf2")
    assert runs[-1] == st.Run(1, "L0", 0.5, "bdf2", 2) and len(runs) == 3


def test_pareto_front():
    pts = [(10.0, 1.0), (5.0, 2.0), (20.0, 1.5), (30.0, 0.1), (1.0, 3.0)]
    assert st.pareto_front(pts) == [(1.0, 3.0), (5.0, 2.0), (10.0, 1.0), (30.0, 0.1)]


def test_the_plot_shows_every_run_once_fixed_point_and_controlled_runs_included():
    schemes = [("bdf2", 1.0), ("backward_euler", 1.0), ("bdf2+fp", 1.0), ("bdf2+fp", 0.5),
               ("bdf2@0.05+fp", 1.0), ("bdf2@0.05,0.005+fp", 1.0), ("bdf2@0.05", 1.0)]
    runs = [{"scheme": s, "dt": dt, "name": f"{s}_{dt}"} for s, dt in schemes]
    groups = st.plot_groups(runs)
    shown = [r["name"] for pts in groups.values() for r in pts]
    assert sorted(shown) == sorted(r["name"] for r in runs)
    by_name = {r["name"]: key for key, pts in groups.items() for r in pts}
    assert by_name["bdf2+fp_1.0"][1] == "D" and by_name["bdf2+fp_1.0"] != by_name["bdf2+fp_0.5"]
    assert by_name["bdf2@0.05+fp_1.0"][1] == "^" and by_name["bdf2@0.05_1.0"] != by_name["bdf2@0.05+fp_1.0"]
    assert by_name["bdf2_1.0"][1:] == ("s", "C2", False) and by_name["backward_euler_1.0"][1] == "o"
    fixed_colours = {key[2] for key in groups if key[1] != "^"}
    assert not fixed_colours & {key[2] for key in groups if key[1] == "^"}


def test_the_published_configuration_is_found_at_any_rank_count():
    # the ladder runs the study's configuration on 2 ranks; the plot's star once looked for 1 rank only
    rows = [dict(rung=g, dt=d, scheme=sc, ranks=r) for g, d, sc, r in
            [("refined", 1.0, "backward_euler", 2), ("refined", 1.0, "backward_euler", 1),
             ("coarse", 1.0, "backward_euler", 2), ("refined", 2.0, "backward_euler", 2),
             ("refined", 1.0, "bdf2@0.05", 2)]]
    assert [r["ranks"] for r in st.published_runs(rows)] == [2, 1]
    assert all(bool(st.published_runs([r])) == ((r["rung"], r["dt"], r["scheme"]) == st.PUBLISHED_RUN) for r in rows)
    assert st.Run(1, *st.PUBLISHED_RUN, 2) in st.ladder([1])


def test_coarser_refines_space_and_time_together_and_matches_half_resolution():
    ref = st.Run(1, "L8", 1.0, "bdf2@0.05", 2)
    assert st.coarser(ref, 3) == st.half_resolution(ref) == st.Run(1, "L5", 1.0, "bdf2@0.4")
    assert st.coarser(ref, 1) == st.Run(1, "L7", 1.0, "bdf2@0.1")
    assert st.coarser(ref, 2) == st.Run(1, "L6", 1.0, "bdf2@0.2")
    with pytest.raises(ValueError):
        st.coarser(st.Run(1, "L8", 1.0, "bdf2"), 1)
    with pytest.raises(ValueError):
        st.coarser(st.Run(1, "refined", 1.0, "bdf2@0.1"), 1)


@pytest.mark.parametrize("p", [0.7, 1.0, 2.0, 3.0])
def test_observed_order_and_richardson_recover_a_power_law(p):
    h8, c = 1.0, 0.3
    err = {k: c * (h8 * 2.0 ** (k / 3)) ** p for k in (0, 2, 3)}      # k levels coarser than the finest
    d3, d2 = err[3] - err[0], err[2] - err[0]
    got = st.observed_order(d3, d2, 2.0, 2.0 ** (2 / 3))
    assert got == pytest.approx(p, rel=1e-6)
    assert st.richardson_error(d3, 2.0, got) == pytest.approx(err[0], rel=1e-5)
    assert math.isnan(st.observed_order(d3, d3 * 2, 2.0, 2.0 ** (2 / 3)))   # the nearer run further away
    assert math.isnan(st.observed_order(0.0, d2, 2.0, 1.5))


def test_convergence_lines_give_the_order_from_the_coarser_runs():
    ref = st.Run(1, "L8", 1.0, "bdf2@0.05", 2)
    t = np.linspace(0.0, 855.0, 200)
    shape = np.sin(t / 50.0)
    probes = {(1, ref.name): {"time": t, "ldf_pct": 100 + 0.1 * shape}}
    for k in (1, 2, 3):                                  # error 0.1·h^2 with h8 = 1
        probes[1, st.coarser(ref, k).name] = {"time": t, "ldf_pct": 100 + 0.1 * 2.0 ** (2 * k / 3) * shape}
    lines = st.convergence_lines(probes, {1: ref})
    assert "does NOT meet" in lines[0]
    assert lines[1].count("p = 2.00") == 1 and lines[2].count("p = 2.00") == 1
    rms = 0.1 * np.sqrt(np.mean(shape[t >= st.T_STABILISATION] ** 2))   # the reference's own error
    assert f"own error {rms:.3f}" in lines[1]
    del probes[1, "L7_1_bdf2@0.1"]
    assert "needs L7_1_bdf2@0.1" in st.convergence_lines(probes, {1: ref})[2]


def test_split_convergence_separates_space_and_time():
    ref = st.Run(1, "L8", 1.0, "bdf2@0.05", 2)
    t = np.linspace(0.0, 855.0, 300)
    shape = np.cos(t / 40.0)
    probes = {(1, ref.name): {"time": t, "ldf_pct": 100 + 0.05 * shape}}
    for k in (3, 2):                                 # space error 0.05·h with h8 = 1 (order 1)
        probes[1, f"L{8 - k}_1_bdf2@0.05"] = {"time": t, "ldf_pct": 100 + 0.05 * 2.0 ** (k / 3) * shape}
    probes[1, "L4_1_bdf2@0.05"] = {"time": t, "ldf_pct": 100 + 0.5 * shape}   # pre-asymptotic: not used
    lines = st.split_convergence_lines(probes, {1: ref})
    assert any("p = 1.00 (L5, L6)" in x for x in lines) and any("L4 at the reference's" in x for x in lines)
    assert any("needs a rung run at tolerances 0.05 and 0.00625" in x for x in lines)
    probes[1, "L3_1_bdf2@0.00625"] = {"time": t, "ldf_pct": 100 + 0.02 * np.sin(t / 30.0)}
    probes[1, "L3_1_bdf2@0.05"] = {"time": t, "ldf_pct": 100 + 0.02 * np.sin(t / 30.0) + 0.03}
    lines = st.split_convergence_lines(probes, {1: ref})
    keep = t >= st.T_STABILISATION
    space = 0.05 * np.sqrt(np.mean(shape[keep] ** 2)) * 0.5          # own error × (1 − 2^-1)
    last = next(x for x in lines if "halving both" in x)
    assert "0.030 (measured)" in lines[lines.index(last) - 1] and f"{space:.3f} + 0.030" in last and "meets" in last
    assert "time (fixed steps): needs L3_1_bdf2, L3_0.5_bdf2, L3_0.25_bdf2" in lines[-1]
    probes[1, "L5_1_bdf2@0.00625"] = dict(probes[1, "L5_1_bdf2@0.05"])      # no time error on L5
    lines = st.split_convergence_lines(probes, {1: ref})
    assert any("L3 against L5: RMSE 0.030" in x for x in lines)      # 0.03 shift on L3, none on L5
    assert "+ 0.000 =" in next(x for x in lines if "halving both" in x)   # the finest rung's change counts


def test_the_fixed_step_time_ladder_gives_the_order_and_each_controlled_runs_time_error():
    ref = st.Run(3, "L8", 1.0, "bdf2@0.05+fp", 2)
    assert st.fixed_steps(ref.scheme) == "bdf2+fp" and st.fixed_steps("bdf2@0.05") == "bdf2"
    assert [r.name for r in st.time_ladder(ref)] == ["L3_1_bdf2+fp_r2", "L3_0.5_bdf2+fp_r2", "L3_0.25_bdf2+fp_r2"]
    # its runs solve Newton tighter than a --set asks (the last override wins), other runs keep the --set
    extra = ["solver.rtol=1e-7", "time.end=6"]
    assert st.extra_overrides(st.time_ladder(ref)[2], extra) == [*extra, "solver.rtol=1e-9", "solver.stol=1e-9"]
    assert st.extra_overrides(st.Run(3, "L3", 1.0, "bdf2@0.05+fp", 2), extra) == extra
    assert st.extra_overrides(st.Run(3, "L4", 1.0, "bdf2+fp", 2), extra) == extra
    t = np.linspace(0.0, 855.0, 400)
    exact = 100 + 50 * np.sin(t / 60.0)
    g = np.cos(t / 25.0)
    probes = {(3, ref.name): {"time": t, "ldf_pct": exact + 0.05 * g}}     # a first-order space error 0.05·h·g
    lines, e = st.time_ladder_lines(probes, 3, ref)
    assert math.isnan(e) and "needs L3_1_bdf2+fp, L3_0.5_bdf2+fp, L3_0.25_bdf2+fp" in lines[0]
    for dt in (1.0, 0.5, 0.25):                               # a second-order error 0.4·Δt²·g
        probes[3, st.Run(3, "L3", dt, "bdf2+fp").name] = {"time": t, "ldf_pct": exact + 0.4 * dt ** 2 * g}
    probes[3, "L3_1_bdf2@0.05+fp"] = {"time": t, "ldf_pct": exact + 0.04}
    probes[3, "L3_1_bdf2@0.00625+fp"] = {"time": t, "ldf_pct": exact - 0.01}
    lines, e = st.time_ladder_lines(probes, 3, ref)
    keep = t >= st.T_STABILISATION
    rms_g = np.sqrt(np.mean(g[keep] ** 2))
    assert f"RMSE {0.4 * 0.75 * rms_g:.3f}" in lines[0] and f"RMSE {0.4 * 0.1875 * rms_g:.3f}" in lines[1]
    assert "p = 2.00" in lines[2] and f"own time error {0.4 * 0.0625 * rms_g:.3f}" in lines[2]
    assert e == pytest.approx(0.04, abs=1e-9)                 # the extrapolation removes the Δt² error
    assert "0.00625 against the extrapolated solution: RMSE 0.010" in lines[4]
    # with the space split, the reference's verdict takes that time error as the time part
    for k in (2, 1):
        probes[3, f"L{8 - k}_1_bdf2@0.05+fp"] = {"time": t, "ldf_pct": exact + 0.05 * 2.0 ** (k / 3) * g}
    lines = st.split_convergence_lines(probes, {3: ref})
    space = 0.05 * rms_g * 0.5
    assert f"the change on halving its sizes {space:.3f}" in "".join(lines)
    last = lines[-1]
    assert "fixed-step ladder" in last and "+ 0.040 =" in last
    # the time-corrected reference takes the ladder's estimate: ref + (extrapolated − L3 at 0.05)
    how, corrected = st.time_corrected(probes, 3, ref)
    assert "extrapolated fixed-step L3" in how
    assert np.allclose(corrected["ldf_pct"], exact + 0.05 * g - 0.04)
    # an order far above BDF2's 2 (here 3): extrapolated with 2, which overstates the finest run's error
    probes[3, "L3_0.25_bdf2+fp"] = {"time": t, "ldf_pct": exact + 0.4 * (0.5 ** 2 - 0.75 / 8) * g}
    lines, e = st.time_ladder_lines(probes, 3, ref)
    assert "p = 3.00, above the scheme's 2" in lines[2] and "extrapolated with 2" in lines[2]
    d2 = 0.4 * 0.75 / 8 * rms_g
    assert f"own time error {d2 / 3:.3f}" in lines[2]          # d_2/(2² − 1), not d_2/(2³ − 1)
    fine = exact + 0.4 * (0.5 ** 2 - 0.75 / 8) * g
    coarse = exact + 0.4 * 0.5 ** 2 * g
    assert e == pytest.approx(np.sqrt(np.mean((0.04 - (fine + (fine - coarse) / 3 - exact))[keep] ** 2)), rel=1e-9)
    # an order far below BDF2's 2 (here 1): outside the asymptotic range, no extrapolation
    probes[3, "L3_0.25_bdf2+fp"] = {"time": t, "ldf_pct": exact + 0.4 * (0.5 ** 2 - 0.75 / 2) * g}
    lines, e = st.time_ladder_lines(probes, 3, ref)
    assert math.isnan(e) and "p = 1.00, below the scheme's 2" in lines[2]
    assert "L3 at 0.00625 − L3 at 0.05" in st.time_corrected(probes, 3, ref)[0]    # the tolerance halving
    # differences that do not shrink: no order, no estimate
    probes[3, "L3_0.25_bdf2+fp"] = {"time": t, "ldf_pct": exact + 0.4 * 0.5 ** 2 * g + 0.4 * 0.75 * g}
    lines, e = st.time_ladder_lines(probes, 3, ref)
    assert math.isnan(e) and "no observed order" in lines[2]


def test_the_refined_meshs_two_run_ladder_extrapolates_with_l3s_order_and_corrects_the_reference_first():
    """Set3's time error on the refined mesh is not L3's (findings, seventeenth try): its own ladder
    (Δt = 1, 0.5 s) has no order of its own, takes L3's, and is the one the reference is corrected by."""
    ref = st.Run(3, "L8", 1.0, "bdf2@0.05+fp", 2)
    assert st.time_ladder_rungs(3) == ("L3", "refined") and st.time_ladder_rungs(1) == ("L3",)
    fine = st.Run(3, "refined", 0.5, "bdf2+fp", 2)
    assert [r.name for r in st.time_ladder(ref, "refined")] == ["refined_1_bdf2+fp_r2", fine.name]
    assert fine in st.ladder([3]) and st.Run(1, "refined", 0.5, "bdf2+fp", 2) not in st.ladder([1])
    assert st.extra_overrides(fine, ["time.end=6"]) == ["time.end=6", "solver.rtol=1e-9", "solver.stol=1e-9"]
    t = np.linspace(0.0, 855.0, 400)
    exact = 100 + 50 * np.sin(t / 60.0)
    g, h = np.cos(t / 25.0), np.sin(t / 35.0)
    probes = {(3, ref.name): {"time": t, "ldf_pct": exact + 0.02 * g}}
    for dt in (1.0, 0.5, 0.25):                               # L3: 0.4·Δt²·g; refined: 0.2·Δt²·h, its own shape
        probes[3, st.Run(3, "L3", dt, "bdf2+fp").name] = {"time": t, "ldf_pct": exact + 0.4 * dt ** 2 * g}
    probes[3, "L3_1_bdf2@0.05+fp"] = {"time": t, "ldf_pct": exact + 0.04}
    probes[3, "refined_1_bdf2@0.05+fp"] = {"time": t, "ldf_pct": exact + 0.03}
    probes[3, "refined_1_bdf2@0.05,0.005+fp"] = {"time": t, "ldf_pct": exact - 0.01}
    probes[3, "refined_1_bdf2+fp"] = {"time": t, "ldf_pct": exact + 0.2 * h}
    lines, extrapolated, order = st.ladder_extrapolation(probes, 3, ref, "refined")
    assert extrapolated is None and math.isnan(order) and "needs refined_0.5_bdf2+fp" in lines[0]
    probes[3, "refined_0.5_bdf2+fp"] = {"time": t, "ldf_pct": exact + 0.05 * h}
    lines, extrapolated, order = st.ladder_extrapolation(probes, 3, ref, "refined")
    assert extrapolated is None and len(lines) == 1            # two runs and no order given: no extrapolation
    lines, extrapolated, order = st.ladder_extrapolation(probes, 3, ref, "refined", 2.0)
    assert order == 2.0 and "extrapolated with L3's, p = 2.00" in lines[1]
    assert np.allclose(extrapolated["ldf_pct"], exact)
    lines, e = st.time_ladder_lines(probes, 3, ref)
    assert e == pytest.approx(0.03, abs=1e-9)                 # the refined mesh's own, not L3's 0.04
    assert any("refined at tolerance 0.05 against the extrapolated solution: RMSE 0.030" in x for x in lines)
    assert any("refined at bdf2@0.05,0.005+fp against the extrapolated solution: RMSE 0.010" in x for x in lines)
    how, corrected = st.time_corrected(probes, 3, ref)
    assert how.endswith("(the extrapolated fixed-step refined − refined at 0.05)")
    assert np.allclose(corrected["ldf_pct"], exact + 0.02 * g - 0.03)
    # L3's ladder outside the asymptotic range: no order to lend, so the refined one extrapolates neither
    probes[3, "L3_0.25_bdf2+fp"] = {"time": t, "ldf_pct": exact + 0.4 * (0.5 ** 2 - 0.75 / 2) * g}
    assert st.time_corrected(probes, 3, ref) is None          # nor has any rung both tolerances
    assert math.isnan(st.time_ladder_lines(probes, 3, ref)[1])


def test_the_report_says_how_much_the_field_estimates_change_depends_on_the_mesh():
    ref = st.Run(3, "L8", 1.0, "bdf2@0.05+fp")
    both = st.with_fields(ref.scheme, st.BOTH_FIELDS)
    assert both == "bdf2@0.05,0.005+fp" and st.Run(3, "refined", 1.0, both, 2) in st.ladder([3])
    t = np.linspace(0.0, 855.0, 400)
    base = 100.0 + 30.0 * np.sin(t / 40.0)
    probes = {(3, st.Run(3, g, 1.0, sc).name): {"time": t, "ldf_pct": base + shift}
              for g, changes in (("L3", 0.1), ("refined", -0.2)) for sc, shift in ((ref.scheme, 0.0), (both, changes))}
    lines = st.both_estimates_lines(probes, 3, ref)
    assert len(lines) == 3
    assert lines[0].startswith("- Set3, time: L3 in bdf2@0.05,0.005+fp") and "RMSE 0.100" in lines[0]
    assert lines[1].startswith("- Set3, time: refined in") and "RMSE 0.200" in lines[1]
    assert "L3 against refined: RMSE 0.300" in lines[2]            # opposite changes: they differ by their sum
    del probes[3, st.Run(3, "refined", 1.0, both).name]            # one rung: no comparison of the changes
    assert len(st.both_estimates_lines(probes, 3, ref)) == 1
    assert st.both_estimates_lines(probes, 3, st.Run(3, "L8", 1.0, "bdf2+fp")) == []   # fixed steps: none


def test_the_report_compares_each_ladders_fixed_step_run_with_the_adaptive_run_on_its_rung():
    """One fixed-step run a rung is enough to see whether the time error depends on the mesh."""
    ref = st.Run(3, "L8", 1.0, "bdf2@0.05+fp")
    t_fixed = np.arange(0.0, 856.0)                             # Δt = 1 s
    t_adapt = np.linspace(0.0, 855.0, 331)                       # adaptive output times, off that grid
    base = lambda t: 100.0 + 30.0 * np.sin(t / 40.0)            # noqa: E731
    probes = {(3, "L3_1_bdf2@0.05+fp"): {"time": t_adapt, "ldf_pct": base(t_adapt)},
              (3, "refined_1_bdf2@0.05+fp"): {"time": t_adapt, "ldf_pct": base(t_adapt) + 0.05},
              (3, "L3_1_bdf2+fp"): {"time": t_fixed, "ldf_pct": base(t_fixed) + 0.3},
              (3, "refined_1_bdf2+fp"): {"time": t_fixed, "ldf_pct": base(t_fixed) + 0.05 - 0.1}}
    lines = st.fixed_step_lines(probes, 3, ref)
    assert len(lines) == 3
    assert lines[0].startswith("- Set3, time: L3 at Δt = 1 s (bdf2+fp) against L3 in bdf2@0.05+fp")
    assert "RMSE 0.300" in lines[0] and "RMSE 0.100" in lines[1] and lines[1].startswith("- Set3, time: refined")
    assert "L3 against refined: RMSE 0.400" in lines[2]          # +0.3 and −0.1: they differ by 0.4
    set1 = {(1, name): pr for (_, name), pr in probes.items()}
    assert len(st.fixed_step_lines(set1, 1, st.Run(1, "L8", 1.0, "bdf2@0.05+fp"))) == 1   # Set1's ladder: L3 alone
    del probes[3, "refined_1_bdf2+fp"]                            # the refined run not completed: L3's alone
    assert len(st.fixed_step_lines(probes, 3, ref)) == 1
    assert st.fixed_step_lines(probes, 3, st.Run(3, "L8", 1.0, "bdf2+fp")) == []    # a fixed-step reference


def test_the_report_compares_the_fixed_step_halving_between_the_ladders():
    """With no step control in it: how much halving the fixed step changes each ladder's rung."""
    ref = st.Run(3, "L8", 1.0, "bdf2@0.05+fp")
    t1, t05 = np.arange(0.0, 856.0), np.arange(0.0, 855.25, 0.5)
    base = lambda t: 100.0 + 30.0 * np.sin(t / 40.0)            # noqa: E731
    probes = {(3, "L3_1_bdf2+fp"): {"time": t1, "ldf_pct": base(t1) + 0.2},
              (3, "L3_0.5_bdf2+fp"): {"time": t05, "ldf_pct": base(t05) + 0.05},
              (3, "refined_1_bdf2+fp"): {"time": t1, "ldf_pct": base(t1) - 0.1},
              (3, "refined_0.5_bdf2+fp"): {"time": t05, "ldf_pct": base(t05)}}
    line, = st.fixed_step_halving_lines(probes, 3, ref)
    assert line.startswith("- Set3, time (fixed steps): the change from Δt = 1 to 0.5 s on L3 against the one from "
                           "1 to 0.5 s on refined (bdf2+fp)")
    assert "RMSE 0.250, max 0.250" in line                     # +0.15 and −0.1: they differ by 0.25
    set1 = {(1, name): pr for (_, name), pr in probes.items()}
    assert st.fixed_step_halving_lines(set1, 1, st.Run(1, "L8", 1.0, "bdf2@0.05+fp")) == []   # Set1: L3's alone
    del probes[3, "refined_0.5_bdf2+fp"]
    assert st.fixed_step_halving_lines(probes, 3, ref) == []


def test_the_time_ladder_compares_each_pair_at_the_coarser_runs_step_times():
    """Not on the reference's output times: interpolating a curved probe between 1 s samples errs by
    about Δt²/8·|u''| (0.7 here), an O(Δt²) error of its own on top of BDF2's."""
    ref = st.Run(1, "L8", 1.0, "bdf2@0.05", 2)
    t_ref = np.linspace(0.0, 855.0, 331)                     # adaptive output times, off the ladder's grid
    probes = {(1, ref.name): {"time": t_ref, "ldf_pct": 100.0 + 0.0 * t_ref}}

    def u(t):
        return 100.0 + 50.0 * np.sin(t / 3.0)

    def g(t):
        return np.cos(t / 25.0)

    for dt in (1.0, 0.5, 0.25):                               # each run at its own steps, a 0.4·Δt²·g error
        t = np.arange(0.0, 855.0 + 1e-9, dt)
        probes[1, st.Run(1, "L3", dt, "bdf2").name] = {"time": t, "ldf_pct": u(t) + 0.4 * dt ** 2 * g(t)}
    lines, extrapolated, order = st.ladder_extrapolation(probes, 1, ref)
    assert order == pytest.approx(2.0, abs=0.01)
    t1 = np.arange(5.0, 855.0 + 1e-9, 1.0)
    assert f"RMSE {0.4 * 0.75 * np.sqrt(np.mean(g(t1) ** 2)):.3f}," in lines[0]
    assert "p = 2.00;" in lines[2]
    assert np.array_equal(extrapolated["time"], t_ref)        # the extrapolation is on the reference's times


def test_the_finer_rung_gives_the_space_change_measured_partial_then_complete(tmp_path):
    ref = st.Run(2, "L8", 1.0, "bdf2@0.05", 2)
    t = np.linspace(0.0, 855.0, 400)
    shape = np.cos(t / 40.0)
    exact = 100 + 0.0 * t

    def level(k):                                  # space error 0.3·h^2 with h8 = 1 (order 2)
        return {"time": t, "ldf_pct": exact + 0.3 * 2.0 ** (2 * (8 - k) / 3) * shape}

    probes = {(2, ref.name): level(8), (2, "L5_1_bdf2@0.05"): level(5)}
    results = tmp_path / "results"
    (results / "set2").mkdir(parents=True)
    half = t <= 300.0
    st.write_probes(results / "set2" / "L9_1_bdf2@0.05_r2.partial.csv", {"time": t[half], "ldf_pct": level(9)["ldf_pct"][half]})
    (results / "set2" / "L8_1_bdf2@0.05_r2.partial.csv").write_text("time,ldf_pct\n0,100\n")   # the reference's: not a finer run
    (results / "setup").mkdir()
    (results / "setup" / "x.partial.csv").write_text("time,ldf_pct\n0,100\n")         # not a set's folder
    partials = st.partial_runs(results, {2: ref})
    assert list(partials) == [(2, "L9_1_bdf2@0.05")]
    lines = st.split_convergence_lines(probes, {2: ref}, partials=partials)
    window = (t >= st.T_STABILISATION) & half
    d98 = 0.3 * (1 - 2.0 ** (-2 / 3)) * np.sqrt(np.mean(shape[window] ** 2))
    finer = next(x for x in lines if "one rung finer" in x)
    assert "partial: it has reached t = 300 of 855 s" in finer and f"RMSE {d98:.3f}" in finer
    order = lines[lines.index(finer) + 1]
    assert "p = 2.00" in order and "over those times only" in order
    own = 0.3 * np.sqrt(np.mean(shape[window] ** 2))
    assert f"space error {own:.3f}" in order and f"halving its sizes {own * 0.75:.3f}" in order
    probes[2, "L3_1_bdf2@0.00625"] = {"time": t, "ldf_pct": exact + 0.01}
    probes[2, "L3_1_bdf2@0.05"] = {"time": t, "ldf_pct": exact}
    assert not any("halving both" in x for x in st.split_convergence_lines(probes, {2: ref}, partials=partials))
    probes[2, "L9_1_bdf2@0.05"] = level(9)         # completed: its projection is the space part
    lines = st.split_convergence_lines(probes, {2: ref})
    full = 0.3 * np.sqrt(np.mean(shape[t >= st.T_STABILISATION] ** 2)) * 0.75
    assert not any("partial" in x for x in lines)
    verdict = next(x for x in lines if "halving both" in x)
    assert f"at most {full:.3f} + 0.010 = {full + 0.01:.3f}" in verdict and "; meets the" in verdict
    probes[2, "L3_1_bdf2@0.00078125"] = {"time": t, "ldf_pct": exact + 0.014}     # halved again: 0.004 more
    lines = st.split_convergence_lines(probes, {2: ref})
    verdict = next(x for x in lines if "time-corrected reference by" in x)
    assert "(the halved steps halved again): RMSE 0.004" in lines[lines.index(verdict) - 1]
    assert f"time-corrected reference by at most {full:.3f} + 0.004 = {full + 0.004:.3f}" in verdict


def test_without_reference_leaves_the_references_out(capsys):
    args = ["plan", "--sets", "1", "--levels", "3", "--dt", "1", "--schemes", "bdf2@0.05", "--ranks", "2",
            "--work", "/nonexistent-space-time"]
    st.main(args)
    assert "L8_1_bdf2@0.05_r2" in capsys.readouterr().out
    st.main(args + ["--without-reference"])
    out = capsys.readouterr().out
    assert "L8_1_bdf2@0.05" not in out and "L3_1_bdf2@0.05_r2" in out
    with pytest.raises(SystemExit, match="exclude"):
        st.main(args + ["--without-reference", "--only-reference"])


def test_an_interrupted_reference_reports_over_its_span_and_is_replaced_when_complete(tmp_path):
    work, results = tmp_path / "work", tmp_path / "results"
    ref, run = st.Run(1, "L8", 1.0, "bdf2@0.05", 2), st.Run(1, "L5", 1.0, "bdf2@0.4", 2)
    d = st.run_dir(work, ref)
    d.mkdir(parents=True)
    t = np.arange(0.0, 370.0, 1.0)
    (d / "probes.csv").write_text("time,ldf_pct,ldf\n" + "".join(f"{v},{100 + 0.01 * v},{1 + v}\n" for v in t))
    assert st.keep_partial(ref, work, results) == pytest.approx(369.0)
    csv_path, json_path = st.result_paths(results, run)
    tr = np.arange(0.0, 855.1, 2.0)
    csv_path.write_text("time,ldf_pct\n" + "".join(f"{v},{100 + 0.01 * v + 0.3}\n" for v in tr))
    json_path.write_text(json.dumps({"set": 1, "rung": "L5", "dt": 1.0, "scheme": "bdf2@0.4", "ranks": 2,
                                     "name": run.name, "status": "completed", "wall_time_s": 10.0, "cells": 32015}))
    st.main(["report", "--sets", "1", "--results", str(results), "--out", str(tmp_path / "out")])
    md = (tmp_path / "out" / "space_time.md").read_text()
    assert "partial: not completed, up to t = 369 s" in md and "not determined while a reference is partial" in md
    assert "L5_1_bdf2@0.4 against L8_1_bdf2@0.05: RMSE 0.300" in md
    # completed: the partial file goes
    (d / "run.json").write_text(json.dumps({"status": "completed", "statistics": {"wall_time_s": 5.0}}))
    st.collect(ref, work, results, True)
    assert not st.partial_path(results, ref).exists() and st.result_paths(results, ref)[0].exists()


def test_mesh_table_against_the_finest_rung_or_a_given_reference():
    t = np.arange(0.0, 200.0, 1.0)
    stats, probes = [], {}
    for rung, cells, shift in (("coarse", 17127, 2.0), ("L5", 32015, 1.0), ("L7", 120000, 0.0)):
        for scheme, extra in (("backward_euler", 0.0), ("bdf2@0.05", 0.5)):
            r = st.Run(1, rung, 1.0, scheme)
            stats.append({"set": 1, "rung": rung, "dt": 1.0, "scheme": scheme, "ranks": 1, "name": r.name,
                          "status": "completed", "cells": cells})
            probes[1, r.name] = {"time": t, "ldf_pct": np.full_like(t, 100 + shift + extra)}
    rows = st.mesh_table(stats, probes, 1)
    assert [r["rung"] for r in rows] == ["coarse", "L5"] and rows[-1]["against"] == "L7"
    assert rows[-1]["rmse"] == pytest.approx(1.0)
    assert rows[0]["rmse"] == pytest.approx(2.0) and rows[0]["n"] == 151 and rows[0]["paper"] == 5.5
    assert rows[0]["study_rmse"] == pytest.approx(2.0 / math.sqrt(151))
    ref = {"time": np.arange(0.0, 200.0, 3.7), "ldf_pct": np.full(55, 100.0)}      # other output times
    rows = st.mesh_table(stats, probes, 1, 1.0, "bdf2@0.05", ("L8_1_bdf2@0.05", ref))
    assert [round(r["rmse"], 9) for r in rows] == [2.5, 1.5, 0.5] and rows[0]["against"] == "L8_1_bdf2@0.05"
    lone = [s for s in stats if s["rung"] == "coarse"]          # one rung only: nothing to compare
    assert st.mesh_table(lone, probes, 1) == []
    r8 = st.Run(1, "L8", 1.0, "bdf2@0.05")                      # the reference among the rungs: no row
    stats.append({"set": 1, "rung": "L8", "dt": 1.0, "scheme": "bdf2@0.05", "ranks": 2, "name": r8.name,
                  "status": "completed", "cells": 236803})
    probes[1, r8.name] = ref
    rows = st.mesh_table(stats, probes, 1, 1.0, "bdf2@0.05", (r8.name, ref))
    assert [r["rung"] for r in rows] == ["coarse", "L5", "L7"]


def test_rim_refined_rungs_keep_their_family():
    assert st.rung_name("R5") == "R5" and st.rung_name("L5") == st.rung_name(5) == "L5"
    assert st.rung_level("R5") == 5 and st.rung_level("refined") is None
    o = st.rung_overrides("R5")
    assert "geometry.refinement=5" in o and f"geometry.size_edge={st.RIM_EDGE_M:g}" in o
    assert not any("size_edge" in x for x in st.rung_overrides("L5"))
    assert st.half_resolution(st.Run(1, "R8", 1.0, "bdf2@0.05")).rung == "R5"
    assert st.coarser(st.Run(1, "R8", 1.0, "bdf2@0.05"), 1).rung == "R7"
    assert st.ladder_cells()["R5"] == 33740
    with pytest.raises(SystemExit, match="R<k>"):
        st.rung_name("X5")


def test_time_corrected_reference_adds_the_change_of_halved_steps_on_a_coarser_rung():
    ref = st.Run(1, "L8", 1.0, "bdf2@0.05")
    t = np.arange(0.0, 100.0, 1.0)
    probes = {(1, ref.name): {"time": t, "ldf_pct": 100 + 0 * t}}
    assert st.time_corrected(probes, 1, ref) is None
    probes[1, "L3_1_bdf2@0.05"] = {"time": t, "ldf_pct": 100 + 0.1 * t}
    probes[1, "L3_1_bdf2@0.00625"] = {"time": t, "ldf_pct": 100 + 0.1 * t - 0.2}
    probes[1, "L5_1_bdf2@0.05"] = {"time": t, "ldf_pct": 101 + 0 * t}
    probes[1, "L5_1_bdf2@0.00625"] = {"time": t, "ldf_pct": 100.7 + 0 * t}      # the finest pair: −0.3
    how, p = st.time_corrected(probes, 1, ref)
    assert "L5 at 0.00625" in how and np.allclose(p["ldf_pct"], 99.7)
    stats = [{"set": 1, "rung": "L5", "dt": 1.0, "scheme": "bdf2@0.05", "ranks": 1, "name": "L5_1_bdf2@0.05",
              "status": "completed"}]
    row = st.error_rows(stats, probes, {1: ref})[0]
    assert row["rmse"] == pytest.approx(1.0) and row["rmse_time_corrected"] == pytest.approx(1.3)


def test_a_resumed_run_gets_only_the_solver_and_checkpoint_overrides(tmp_path):
    run = st.Run(1, "L8", 1.0, "bdf2@0.05", 2)
    extra = ["solver.rtol=1e-7", "time.dt_max=5", "solver.petsc.fieldsplit_p_pc_hypre_boomeramg_max_iter=3",
             "checkpoint.keep=2"]
    new = st.command(run, tmp_path / "s.toml", tmp_path / "d", False, 10, extra)
    resumed = st.command(run, tmp_path / "s.toml", tmp_path / "d", True, 10, extra)
    assert new[:3] == ["mpirun", "-n", "2"] and "time.dt_max=5" in new
    sets = [resumed[i + 1] for i, a in enumerate(resumed) if a == "--set"]
    assert "--resume" in resumed and sets == [extra[0], extra[2], extra[3]]


def test_the_default_ladder_holds_its_families_the_checks_and_the_reference_once():
    three = st.ladder(sets=[3])                  # Set3's reference and its checks in its scheme
    assert three[-1] == st.Run(3, "L8", 1.0, "bdf2@0.05+fp", 2)
    assert {st.Run(3, "L5", 1.0, "bdf2@0.4+fp", 2), st.Run(3, "L3", 1.0, "bdf2@0.00625+fp", 2),
            st.Run(3, "L3", 0.25, "bdf2+fp", 2)} <= set(three)          # the fixed-step time ladder
    assert st.Run(3, "L8", 1.0, "bdf2@0.05", 2) not in three
    runs = st.ladder(sets=[1, 2])
    assert len(set(runs)) == len(runs)
    ref = st.Run(2, "L8", 1.0, "bdf2@0.05", 2)
    assert runs[-1] == ref and st.Run(1, "L8", 1.0, "bdf2@0.05", 2) in runs
    for check in (st.Run(2, "L7", 1.0, "bdf2@0.1", 2), st.Run(2, "L6", 1.0, "bdf2@0.2", 2),
                  st.Run(2, "L5", 1.0, "bdf2@0.4", 2),                        # coarser(ref, 1..3)
                  st.Run(2, "L3", 1.0, "bdf2@0.05", 2), st.Run(2, "L3", 1.0, "bdf2@0.00625", 2),
                  st.Run(2, "L5", 1.0, "bdf2@0.00625", 2)):                  # the time check
        assert check in runs
    assert st.Run(1, "refined", 1.0, "backward_euler", 2) in runs               # the published configuration
    assert st.Run(1, "shipped", 1.0, "backward_euler", 1) in runs               # the shipped one
    assert st.Run(1, "L8", 0.25, "bdf2", 1) not in runs and st.Run(1, "L4", 1.0, "bdf2", 2) not in runs
    per_set = [r for r in runs if r.set == 1]
    assert len(per_set) == len(runs) // 2
    # a reference without probe control has no coarser checks, only itself
    plain = st.ladder(sets=[1], ref=st.Run(1, "L6", 0.5, "bdf2", 2), families=())
    assert plain == [st.Run(1, "L6", 0.5, "bdf2", 2)]


def test_the_shipped_rung_is_the_draft_scenario_as_it_is():
    assert st.rung_name("shipped") == "shipped" and st.rung_level("shipped") is None
    assert st.rung_overrides("shipped") == []
    assert st.ladder_cells()["shipped"] == st.DEFAULT_CELLS


def _configuration(path, overrides=()):
    s = sc.load(path, load_registry(), overrides)
    geometry = dict(s.geometry.parameters)
    if geometry.get("mesh_file"):
        geometry["mesh_file"] = Path(geometry["mesh_file"]).resolve()
    return geometry, s.geometry.motion, dict(s.time), dict(s.solver), s.probes


@pytest.mark.parametrize("n", st.SETS)
@pytest.mark.parametrize("variant, run", [("", st.SHIPPED_RUN), ("_quick", st.QUICK_RUN)])
def test_the_shipped_scenarios_are_the_ladder_runs_that_measured_them(n, variant, run):
    """phalanx_set{n}.toml (and its quick variant) is the configuration whose error the ladder measured:
    the draft base with the run's overrides and the solver options the runs were made with."""
    measured = st.run_overrides(st.Run(n, *run), checkpoint_steps=25)
    measured = [o for o in measured if not o.startswith(("output.", "checkpoint.", "probes.ldf="))]
    base = SCENARIOS / st.BASE_SCENARIO.format(n=n)
    assert _configuration(SCENARIOS / f"phalanx_set{n}{variant}.toml") == \
        _configuration(base, [*measured, *st.SHIPPED_SOLVER])
    assert _configuration(base) != _configuration(SCENARIOS / f"phalanx_set{n}.toml")


def test_selection_filters_the_ladder_or_builds_the_grid():
    def sel(*argv):
        return st.selection(st.parser().parse_args(["plan", *argv]))

    runs, ranks = sel("--sets", "2", "--levels", "3", "5", "--dt", "1", "--schemes", "bdf2@0.05")
    assert ranks == st.REF_RANKS
    assert {r.name for r in runs} == {"L3_1_bdf2@0.05_r2", "L5_1_bdf2@0.05_r2", "L8_1_bdf2@0.05_r2",
                                      "L3_1_bdf2@0.05"}            # L3 is in the 1-rank family too
    runs, _ = sel("--sets", "1", "--levels", "R5")                 # not in the ladder: only the reference
    assert [r.name for r in runs] == ["L8_1_bdf2@0.05_r2"]
    runs, _ = sel("--sets", "1", "--levels", "R3")                 # only in the fixed-point family
    assert {r.name for r in runs} == {"R3_1_bdf2@0.05+fp_r2", "L8_1_bdf2@0.05_r2"}
    runs, ranks = sel("--grid", "--sets", "1", "--levels", "R3", "--dt", "1", "--schemes", "bdf2@0.05",
                      "--ranks", "2")
    assert ranks == 2 and {r.name for r in runs} == {"R3_1_bdf2@0.05_r2", "L8_1_bdf2@0.05_r2"}
    assert sel("--grid")[0] == st.plan()
    runs, _ = sel("--sets", "3", "--only-reference")
    assert runs == [st.Run(3, "L8", 1.0, "bdf2@0.05+fp", 2)]
    runs, _ = sel("--sets", "1", "3", "--only-reference", "--ref-scheme", "bdf2@0.1")
    assert runs == [st.Run(1, "L8", 1.0, "bdf2@0.1", 2), st.Run(3, "L8", 1.0, "bdf2@0.1", 2)]
    runs, _ = sel("--sets", "3", "--levels", "3", "--schemes", "bdf2@0.00625+fp")   # Set3's time check
    assert {r.name for r in runs} == {"L3_1_bdf2@0.00625+fp_r2", "L8_1_bdf2@0.05+fp_r2"}
    runs, _ = sel("--sets", "1", "--ranks", "1", "--levels", "shipped")
    assert {r.name for r in runs} == {"shipped_1_bdf2@0.05", "shipped_1_backward_euler", "L8_1_bdf2@0.05_r2"}


def test_the_ladder_table_says_how_each_run_moved_its_geometry():
    def row(scheme, solver, ref=False):
        return {"set": 3, "rung": "L3", "dt": 1.0, "scheme": scheme, "ranks": 2, "status": "completed",
                "is_reference": ref, "cells": 8803, "rmse": 1.0, "max_err": 2.0, "rmse_at5": 1.0,
                "wall_time_s": 100.0, "peak_memory_mb": 1000.0, "steps": 300, "newton_iterations": 900,
                "linear_iterations": 900, "solver_preset": "chord", "solver": solver}

    rows = [row("bdf2@0.05", {"rtol": 1e-7}), row("bdf2@0.05+fp", {"geometry_iterations": 5})]
    lines = st.ladder_md(rows, 3)
    assert lines[2].rstrip().endswith("| geometry |")
    assert lines[4].endswith("| lagged |") and lines[5].endswith("| fixed point (5) |")
    assert all(x.count("|") == lines[2].count("|") for x in lines[2:6])
    ref = st.reference_of(3, ranks=2)
    md = st.report_md([row(ref.scheme, {"geometry_iterations": 5}, ref=True)], [], {3: ref}, None, [], [], [],
                      {}, [], "results")
    assert f"Set3: {ref.name} (geometry fixed point (5))" in md


def test_the_report_gives_each_shipped_configuration_its_errors_per_set():
    row = dict(set=2, rung="refined", dt=1.0, scheme="bdf2@0.05+fp", ranks=2, status="completed",
               rmse=0.512, max_err=1.234, wall_time_s=2999.6)
    other = dict(row, set=3, ranks=1)                  # another rank count: not the shipped run
    lines = st.shipped_md([row, other])
    shipped = next(line for line in lines if line.startswith("| `scenarios/phalanx_set{n}.toml`"))
    cells = [c.strip() for c in shipped.split("|")[1:-1]]
    assert cells[1] == "refined_1_bdf2@0.05+fp_r2"
    assert cells[2:] == ["not run", "", "0.51 (1.23)", "3000", "not run", ""]
    assert sum(line.count("not run") for line in lines) == 3 * len(st.SHIPPED_CONFIGURATIONS) - 1
