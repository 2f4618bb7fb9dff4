"""The space–time runs' cost estimates and the budget's decisions.
(benchmarks/space_time/cost.py, issue 18)"""

import pytest

from benchmarks.space_time import cost, runs, store


def test_cost_estimate_scales_from_the_nearest_smaller_measured_rung():
    cells = {"L0": 1000, "L1": 2000, "L3": 8000, "refined": 35000}
    measured = {("L1", 1): 0.5}
    assert cost.s_per_step("L1", 1, measured, cells) == 0.5
    assert cost.s_per_step("L3", 1, measured, cells) == pytest.approx(0.5 * 4 ** cost.COST_EXPONENT)
    assert cost.s_per_step("L0", 1, measured, cells) == pytest.approx(0.5 * 0.5 ** cost.COST_EXPONENT)
    assert cost.s_per_step("L1", 2, measured, cells) == pytest.approx(0.5 / cost.RANK_SPEEDUP)
    prior = cost.s_per_step("L0", 1, {}, {"L0": 2 * cost.DEFAULT_CELLS})
    assert prior == pytest.approx(cost.DEFAULT_S_PER_STEP * 2 ** cost.COST_EXPONENT)
    stats = [{"status": "completed", "rung": "L1", "ranks": 1, "steps": 10, "wall_time_s": 4.0},
             {"status": "completed", "rung": "L1", "ranks": 1, "steps": 10, "wall_time_s": 6.0},
             {"status": "failed", "rung": "L3", "ranks": 1, "steps": 3, "wall_time_s": 100.0}]
    assert cost.measured_speeds(stats) == {("L1", 1): 0.5}
    assert cost.steps_of(0.25, 855.0) == 3420 and cost.steps_of(4.0, 855.0, 800.0) == 14



def test_a_runs_cost_estimate_prefers_the_runs_of_its_set_with_its_geometry():
    def rec(set_, scheme, loop_s, rung="refined"):
        return {"status": "completed", "set": set_, "rung": rung, "ranks": 2, "scheme": scheme, "steps": 1,
                "loop_s": loop_s, "wall_time_s": loop_s + 30.0}
    stats = [rec(1, "backward_euler", 3.2), rec(3, "backward_euler", 3.9), rec(1, "bdf2@0.05+fp", 6.4),
             rec(3, "bdf2@0.05+fp", 8.7), rec(3, "bdf2@0.05,0.005+fp", 8.7), rec(1, "bdf2@0.05+fp", 2.0, "L3")]
    assert cost.measured_speeds(stats)["refined", 2] == pytest.approx(6.4)        # the median over all of them
    assert cost.speeds_for(stats, runs.Run(3, "refined", 0.5, "bdf2+fp", 2))["refined", 2] == pytest.approx(8.7)
    assert cost.speeds_for(stats, runs.Run(3, "refined", 1.0, "backward_euler", 2))["refined", 2] == pytest.approx(3.9)
    lone = cost.speeds_for(stats, runs.Run(2, "refined", 1.0, "bdf2+fp", 2))    # none of Set2: all of them
    assert lone == cost.measured_speeds(stats)
    assert cost.speeds_for(stats, runs.Run(3, "L3", 1.0, "bdf2+fp", 2))["L3", 2] == pytest.approx(2.0)   # other sets'



def test_budget_runs_what_fits_and_optionally_starts_the_last_one():
    assert cost.budget_decision(50, 60, partial=False) == "run"
    assert cost.budget_decision(70, 60, partial=False) == "stop"
    assert cost.budget_decision(70, 60, partial=True) == "partial"
    assert cost.budget_decision(70, -1, partial=True) == "stop"
    a, b, c = runs.Run(1, "L0", 1, "bdf2"), runs.Run(1, "L1", 1, "bdf2"), runs.Run(2, "L0", 1, "bdf2")
    assert cost.order_by_cost([a, b, c], {a: 5.0, b: 1.0, c: 5.0}) == [b, a, c]



def test_loop_seconds_and_speeds_exclude_the_set_up(tmp_path):
    (tmp_path / "steps.csv").write_text("time,dt,newton,krylov,factorisations,error,rejected,wall_s\n"
                                        "1,1,3,3,1,,0,0.8\n2,1,3,3,1,,0,1.5\n")
    assert store.loop_seconds(tmp_path / "steps.csv") == 1.5 and store.loop_seconds(tmp_path / "none.csv") is None
    stats = [{"status": "completed", "rung": "L0", "ranks": 1, "steps": 2, "wall_time_s": 9.5, "loop_s": 1.5}]
    assert cost.measured_speeds(stats) == {("L0", 1): 0.75}



def test_affordable_keeps_the_references():
    a, b, ref = runs.Run(1, "L0", 1, "bdf2"), runs.Run(1, "L7", 1, "bdf2"), runs.Run(1, "L8", 0.25, "bdf2")
    est = {a: 600.0, b: 30_000.0, ref: 200_000.0}
    assert cost.affordable([a, b, ref], {ref}, est, 2.0) == [a, ref]
    assert cost.affordable([a, b, ref], {ref}, est, 0.0) == [a, b, ref]
