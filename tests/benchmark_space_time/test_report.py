"""The space–time report: the cheapest configuration, the plots, the ladder and shipped tables.
(benchmarks/space_time/report.py, issue 18)"""

from benchmarks.space_time import analysis, report, runs
from poroframe.core import scenario as sc


def test_cheapest_configuration_within_one_point_for_all_sets():
    rows = []
    for s in (1, 2, 3):
        rows += [{"set": s, "rung": "L2", "dt": 1.0, "scheme": "bdf2", "ranks": 1, "rmse": 0.5, "wall_time_s": 100},
                 {"set": s, "rung": "L1", "dt": 1.0, "scheme": "bdf2", "ranks": 1,
                  "rmse": 0.9 if s < 3 else 1.2, "wall_time_s": 50},
                 {"set": s, "rung": "L3", "dt": 1.0, "scheme": "bdf2", "ranks": 1, "rmse": 0.1, "wall_time_s": 400}]
    rows.append({"set": 1, "rung": "L0", "dt": 1.0, "scheme": "bdf2", "ranks": 1, "rmse": 0.2,
                 "wall_time_s": 1})
    best, missing = analysis.cheapest_within(rows)
    assert (best["rung"], best["wall_time_s"]) == ("L2", 300) and missing == ["L0_1_bdf2"]
    faster = [dict(r, ranks=2, wall_time_s=60) for r in rows if r["rung"] == "L2"]
    assert analysis.cheapest_within(rows + faster)[0]["wall_time_s"] == 180      # the fastest rank count
    assert analysis.cheapest_within(rows[:3])[0] is None
    # the shipped defaults against it: a difference within the between-session spread stays unresolved
    shipped = ("L3", 1.0, "bdf2", 1)
    line, = report.defaults_against_cheapest(rows, best, shipped)
    assert "wall 1200 s over the three sets (+300.0%)" in line and "the defaults should move" in line
    near = [dict(r, rung="L4", wall_time_s=110) for r in rows if r["rung"] == "L2"]
    line, = report.defaults_against_cheapest(rows + near, best, ("L4", 1.0, "bdf2", 1))
    assert "(+10.0%)" in line and "not resolved without a side-by-side timing, so the defaults stay" in line
    assert "are this configuration" in report.defaults_against_cheapest(rows, best, ("L2", 1.0, "bdf2", 1))[0]
    assert report.defaults_against_cheapest(rows, best, ("L9", 1.0, "bdf2", 1)) == []       # the defaults not run
    assert report.defaults_against_cheapest(rows, None, shipped) == []



def test_the_cheapest_configuration_against_the_time_corrected_references_is_found_too():
    rows = []
    for s in (1, 2, 3):
        rows += [{"set": s, "rung": "L5", "dt": 1.0, "scheme": "bdf2", "ranks": 2, "wall_time_s": 100,
                  "rmse": 0.8, "rmse_time_corrected": 1.1 if s == 3 else 0.5},
                 {"set": s, "rung": "refined", "dt": 1.0, "scheme": "bdf2", "ranks": 2, "wall_time_s": 105,
                  "rmse": 0.6, "rmse_time_corrected": 0.9}]
    assert analysis.cheapest_within(rows)[0]["rung"] == "L5"
    best, _ = analysis.cheapest_within(rows, key="rmse_time_corrected")
    assert best["rung"] == "refined" and best["rmse"] == {1: 0.9, 2: 0.9, 3: 0.9}
    lines = report.corrected_cheapest_lines(rows)
    assert "refined, Δt = 1 s, bdf2: wall 315 s" in lines[0] and "Set3 0.900" in lines[0]
    assert len(lines) == 1                                                     # the defaults not run
    rung, dt, scheme, ranks = runs.SHIPPED_RUN
    shipped = [dict(r, rung=rung, dt=dt, scheme=scheme, ranks=ranks) for r in rows if r["rung"] == "refined"]
    lines = report.corrected_cheapest_lines([r for r in rows if r["rung"] != "refined"] + shipped)
    assert f"{rung}, Δt = {dt:g} s, {scheme}" in lines[0] and "are this configuration" in lines[-1]
    assert report.corrected_cheapest_lines([dict(r, rmse_time_corrected=5.0) for r in rows]) == [
        "Against the time-corrected references: no configuration has all three sets' errors within 1 %-point yet."]
    assert report.corrected_cheapest_lines([r for r in rows if r["set"] != 2]) == []   # a set without the correction



def test_the_plot_shows_every_run_once_fixed_point_and_controlled_runs_included():
    schemes = [("bdf2", 1.0), ("backward_euler", 1.0), ("bdf2+fp", 1.0), ("bdf2+fp", 0.5),
               ("bdf2@0.05+fp", 1.0), ("bdf2@0.05,0.005+fp", 1.0), ("bdf2@0.05", 1.0)]
    rows = [{"scheme": s, "dt": dt, "name": f"{s}_{dt}"} for s, dt in schemes]
    groups = report.plot_groups(rows)
    shown = [r["name"] for pts in groups.values() for r in pts]
    assert sorted(shown) == sorted(r["name"] for r in rows)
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
    assert [r["ranks"] for r in report.published_runs(rows)] == [2, 1]
    assert all(bool(report.published_runs([r])) == ((r["rung"], r["dt"], r["scheme"]) == runs.PUBLISHED_RUN) for r in rows)
    assert runs.Run(1, *runs.PUBLISHED_RUN, 2) in runs.ladder([1])



def test_the_ladder_table_says_how_each_run_moved_its_geometry():
    def row(scheme, solver, ref=False):
        return {"set": 3, "rung": "L3", "dt": 1.0, "scheme": scheme, "ranks": 2, "status": "completed",
                "is_reference": ref, "cells": 8803, "rmse": 1.0, "max_err": 2.0, "rmse_at5": 1.0,
                "wall_time_s": 100.0, "peak_memory_mb": 1000.0, "steps": 300, "newton_iterations": 900,
                "linear_iterations": 900, "solver_preset": "chord", "solver": solver}

    rows = [row("bdf2@0.05", {"rtol": 1e-7}), row("bdf2@0.05+fp", {"geometry_iterations": 5})]
    lines = report.ladder_md(rows, 3)
    assert lines[2].rstrip().endswith("| geometry |")
    assert lines[4].endswith("| lagged |") and lines[5].endswith("| fixed point (5) |")
    assert all(x.count("|") == lines[2].count("|") for x in lines[2:6])
    ref = runs.reference_of(3, ranks=2)
    md = report.report_md([row(ref.scheme, {"geometry_iterations": 5}, ref=True)], [], {3: ref}, None, [], [], [],
                      {}, [], "results")
    assert f"Set3: {ref.name} (geometry fixed point (5))" in md



def test_the_report_gives_each_shipped_configuration_its_errors_per_set():
    row = dict(set=2, rung="refined", dt=1.0, scheme="bdf2@0.05+fp", ranks=2, status="completed",
               rmse=0.512, max_err=1.234, wall_time_s=2999.6)
    other = dict(row, set=3, ranks=1)                  # another rank count: not the shipped run
    lines = report.shipped_md([row, other])
    shipped = next(line for line in lines if line.startswith("| `scenarios/phalanx_set{n}.toml`"))
    cells = [c.strip() for c in shipped.split("|")[1:-1]]
    assert cells[1] == "refined_1_bdf2@0.05+fp_r2"
    assert cells[2:] == ["not run", "", "0.51 (1.23)", "3000", "not run", ""]
    assert sum(line.count("not run") for line in lines) == 3 * len(report.SHIPPED_CONFIGURATIONS) - 1
