"""The space–time runs' files: states for resuming, the copy of a run's small outputs, loading the results.
(benchmarks/space_time/store.py, issue 18)"""

import json

import numpy as np
import pytest

from benchmarks.space_time import analysis, runs, store
from tests.helpers import good_checkpoint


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
    new, stopped, done = runs.Run(1, "L0", 1, "bdf2"), runs.Run(1, "L1", 1, "bdf2"), runs.Run(1, "L2", 1, "bdf2")
    _fake_run(store.run_dir(work, stopped), "interrupted", checkpoint_time=4.0)
    _fake_run(store.run_dir(work, done), "completed")
    assert [store.state_of(r, work, results) for r in (new, stopped, done)] == ["new", "resume", "collect"]
    assert store.done_until(stopped, work) == 4.0 and store.done_until(new, work) == 0.0
    damaged = runs.Run(1, "L3", 1, "bdf2")                # a checkpoint whose write was cut off
    (store.run_dir(work, damaged) / "checkpoints" / "step-00000002").mkdir(parents=True)
    assert store.state_of(damaged, work, results) == "damaged" and store.done_until(damaged, work) == 0.0
    newer = store.run_dir(work, stopped) / "checkpoints" / "step-00000005"      # newer, truncated
    good_checkpoint(newer, {"probes.csv": "time\n1\n"}, time=5.0)
    (newer / "probes.csv").write_text("time\n")
    assert store.state_of(stopped, work, results) == "resume" and store.done_until(stopped, work) == 4.0
    store.append_segment(store.run_dir(work, done), {"status": "interrupted",
                                                "statistics": {"wall_time_s": 2.5, "peak_memory_mb": 180.0}}, 2.6, 3)
    rec = store.collect(done, work, results, is_reference=False)
    assert store.state_of(done, work, results) == "done"
    assert rec["loop_s"] is None and rec["wall_time_s"] == 5.0
    assert rec["peak_memory_mb"] == 180.0 and rec["segments"] == 2
    assert rec["solver"] == {}                       # no scenario.toml in the fake run
    assert rec["solver_preset"] == "chord"           # the preset the run used (auto resolved by its mesh)
    (store.run_dir(work, done) / "scenario.toml").write_text('[solver]\nrtol = 1e-07\npreset = "auto"\n')
    rec = store.collect(done, work, results, is_reference=False)
    assert rec["solver"] == {"rtol": 1e-7, "preset": "auto"} and store.newton_rtol(rec) == 1e-7
    assert store.newton_rtol({"solver": {}}) == store.newton_rtol({}) == 1e-9        # the scenario default
    csv_path, json_path = store.result_paths(results, done)
    p = store.read_probes(csv_path)
    assert list(p) == ["time", "ldf_pct", "ldf_z_pct"] and p["ldf_pct"][-1] == 106.0
    assert json.loads(json_path.read_text())["status"] == "completed"
    _fake_run(store.run_dir(work, new), "failed")
    assert store.collect(new, work, results, False)["status"] == "failed"
    assert store.state_of(new, work, results) == "failed" and not store.result_paths(results, new)[0].exists()



def test_result_names_keep_the_decimal_point_of_dt(tmp_path):
    a, b = runs.Run(1, "L0", 0.5, "bdf2"), runs.Run(1, "L0", 0.5, "backward_euler")
    assert store.result_paths(tmp_path, a)[0].name == "L0_0.5_bdf2.csv"
    assert store.result_paths(tmp_path, a) != store.result_paths(tmp_path, b)



def test_a_reference_made_on_two_ranks_serves_as_the_reference(tmp_path):
    ref2, run = runs.Run(1, "L0", 0.5, "bdf2", 2), runs.Run(1, "L-3", 1.0, "backward_euler")
    for r, shift in ((ref2, 0.0), (run, 0.5)):
        csv_path, json_path = store.result_paths(tmp_path, r)
        csv_path.parent.mkdir(parents=True, exist_ok=True)
        t = np.arange(0.0, 10.01, 0.5 if r is ref2 else 1.0)
        csv_path.write_text("time,ldf_pct\n" + "".join(f"{v},{100 + v + shift}\n" for v in t))
        json_path.write_text(json.dumps({"set": 1, "rung": r.rung, "dt": r.dt, "scheme": r.scheme,
                                         "ranks": r.ranks, "name": r.name, "status": "completed",
                                         "wall_time_s": 1.0}))
    stats, probes = store.load_results(tmp_path)
    rows = {r["name"]: r for r in analysis.error_rows(stats, probes, {1: runs.reference_of(1, 0, 0.5, ref_scheme="bdf2")})}
    assert rows["L0_0.5_bdf2_r2"]["is_reference"] and rows["L-3_1_backward_euler"]["rmse"] == pytest.approx(0.5)


def test_newton_checks_are_found_by_set_and_run_name_with_their_recorded_options(tmp_path):
    t = np.arange(0.0, 10.01, 1.0)
    probes = {"time": t, "ldf_pct": 100 + t}
    for name in ("set2_L3_1_bdf2@0.05_r2_newton_1e-9", "set3_L3_1_bdf2+fp_r2_newton_1e-7", "notes_newton_1e-9"):
        store.write_probes(tmp_path / f"{name}.csv", probes)
    (tmp_path / "set2_L3_1_bdf2@0.05_r2_newton_1e-9.json").write_text(json.dumps(
        {"solver": {"rtol": 1e-9, "stol": 1e-8, "refactor_dt_ratio": 5.0}}))
    found = store.newton_checks(tmp_path)
    assert list(found) == [(2, "L3_1_bdf2@0.05")]              # the 1e-7 ladder and a stray file are not checks
    p, options = found[2, "L3_1_bdf2@0.05"]
    assert options == {"rtol": 1e-9, "stol": 1e-8} and np.allclose(p["ldf_pct"], 100 + t)
    assert store.newton_checks(tmp_path / "absent") == {}


def test_increment_checks_are_found_by_their_own_suffix_with_the_increment_tolerance(tmp_path):
    t = np.arange(0.0, 10.01, 1.0)
    for name in ("set2_L3_1_bdf2@0.05_r2_newton_1e-9", "set2_L3_1_bdf2@0.00625_r2_increment_1e-3"):
        store.write_probes(tmp_path / f"{name}.csv", {"time": t, "ldf_pct": 100 + t})
    (tmp_path / "set2_L3_1_bdf2@0.00625_r2_increment_1e-3.json").write_text(json.dumps(
        {"solver": {"rtol": 1e-7, "stol": 1e-7, "increment_rtol": 1e-3, "atol": 0.0}}))
    found = store.newton_checks(tmp_path, store.INCREMENT_CHECK)
    assert list(found) == [(2, "L3_1_bdf2@0.00625")]
    assert found[2, "L3_1_bdf2@0.00625"][1] == {"rtol": 1e-7, "stol": 1e-7, "increment_rtol": 1e-3}
    assert list(store.newton_checks(tmp_path)) == [(2, "L3_1_bdf2@0.05")]


def test_capped_checks_carry_their_cap_from_the_file_name(tmp_path):
    t = np.arange(0.0, 10.01, 1.0)
    for name in ("set3_L3_1_bdf2@0.00625+fp_r2_increment_1e-3_dt_max_0.5", "set3_L3_1_bdf2@0.00625+fp_r2_increment_1e-3",
                 "set3_L3_1_bdf2@0.05+fp_r2_increment_1e-3_dt_max_x"):
        store.write_probes(tmp_path / f"{name}.csv", {"time": t, "ldf_pct": 100 + t})
    found = store.capped_checks(tmp_path)
    assert list(found) == [(3, "L3_1_bdf2@0.00625+fp")]       # the uncapped check and a bad cap are not
    assert found[3, "L3_1_bdf2@0.00625+fp"][1] == {"dt_max": 0.5}
    assert list(store.newton_checks(tmp_path, store.INCREMENT_CHECK)) == [(3, "L3_1_bdf2@0.00625+fp")]
