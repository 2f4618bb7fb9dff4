"""The space–time report's lines on the reference's own error, in space and in time.
(benchmarks/space_time/convergence.py, issue 18)"""

import math

import numpy as np
import pytest

from benchmarks.space_time import analysis, convergence, metrics, runs, store
from poroframe.core import scenario as sc


def test_convergence_lines_give_the_order_from_the_coarser_runs():
    ref = runs.Run(1, "L8", 1.0, "bdf2@0.05", 2)
    t = np.linspace(0.0, 855.0, 200)
    shape = np.sin(t / 50.0)
    probes = {(1, ref.name): {"time": t, "ldf_pct": 100 + 0.1 * shape}}
    for k in (1, 2, 3):                                  # error 0.1·h^2 with h8 = 1
        probes[1, runs.coarser(ref, k).name] = {"time": t, "ldf_pct": 100 + 0.1 * 2.0 ** (2 * k / 3) * shape}
    lines = convergence.convergence_lines(probes, {1: ref})
    assert "does NOT meet" in lines[0]
    assert lines[1].count("p = 2.00") == 1 and lines[2].count("p = 2.00") == 1
    rms = 0.1 * np.sqrt(np.mean(shape[t >= metrics.T_STABILISATION] ** 2))   # the reference's own error
    assert f"own error {rms:.3f}" in lines[1]
    del probes[1, "L7_1_bdf2@0.1"]
    assert "needs L7_1_bdf2@0.1" in convergence.convergence_lines(probes, {1: ref})[2]



def test_split_convergence_separates_space_and_time():
    ref = runs.Run(1, "L8", 1.0, "bdf2@0.05", 2)
    t = np.linspace(0.0, 855.0, 300)
    shape = np.cos(t / 40.0)
    probes = {(1, ref.name): {"time": t, "ldf_pct": 100 + 0.05 * shape}}
    for k in (3, 2):                                 # space error 0.05·h with h8 = 1 (order 1)
        probes[1, f"L{8 - k}_1_bdf2@0.05"] = {"time": t, "ldf_pct": 100 + 0.05 * 2.0 ** (k / 3) * shape}
    probes[1, "L4_1_bdf2@0.05"] = {"time": t, "ldf_pct": 100 + 0.5 * shape}   # pre-asymptotic: not used
    lines = convergence.split_convergence_lines(probes, {1: ref})
    assert any("p = 1.00 (L5, L6)" in x for x in lines) and any("L4 at the reference's" in x for x in lines)
    assert any("needs a rung run at tolerances 0.05 and 0.00625" in x for x in lines)
    probes[1, "L3_1_bdf2@0.00625"] = {"time": t, "ldf_pct": 100 + 0.02 * np.sin(t / 30.0)}
    probes[1, "L3_1_bdf2@0.05"] = {"time": t, "ldf_pct": 100 + 0.02 * np.sin(t / 30.0) + 0.03}
    lines = convergence.split_convergence_lines(probes, {1: ref})
    keep = t >= metrics.T_STABILISATION
    space = 0.05 * np.sqrt(np.mean(shape[keep] ** 2)) * 0.5          # own error × (1 − 2^-1)
    last = next(x for x in lines if "halving both" in x)
    assert "0.030 (measured)" in lines[lines.index(last) - 1] and f"{space:.3f} + 0.030" in last and "meets" in last
    assert "time (fixed steps): needs L3_1_bdf2, L3_0.5_bdf2, L3_0.25_bdf2" in lines[-1]
    probes[1, "L5_1_bdf2@0.00625"] = dict(probes[1, "L5_1_bdf2@0.05"])      # no time error on L5
    lines = convergence.split_convergence_lines(probes, {1: ref})
    assert any("L3 against L5: RMSE 0.030" in x for x in lines)      # 0.03 shift on L3, none on L5
    assert "+ 0.000 =" in next(x for x in lines if "halving both" in x)   # the finest rung's change counts



def test_the_fixed_step_time_ladder_gives_the_order_and_each_controlled_runs_time_error():
    ref = runs.Run(3, "L8", 1.0, "bdf2@0.05+fp", 2)
    assert runs.fixed_steps(ref.scheme) == "bdf2+fp" and runs.fixed_steps("bdf2@0.05") == "bdf2"
    assert [r.name for r in runs.time_ladder(ref)] == ["L3_1_bdf2+fp_r2", "L3_0.5_bdf2+fp_r2", "L3_0.25_bdf2+fp_r2"]
    # its runs solve Newton tighter than a --set asks (the last override wins); every other run solves it
    # as the references did (1e-7), unless a --set asks otherwise
    extra = ["solver.rtol=1e-7", "time.end=6"]
    assert runs.extra_overrides(runs.time_ladder(ref)[2], extra) == [*extra, "solver.rtol=1e-9", "solver.stol=1e-9"]
    assert runs.extra_overrides(runs.Run(3, "L3", 1.0, "bdf2@0.05+fp", 2), extra) == [*runs.LADDER_SOLVER, *extra]
    assert runs.extra_overrides(runs.Run(3, "L4", 1.0, "bdf2+fp", 2), extra) == [*runs.LADDER_SOLVER, *extra]
    finer = runs.extra_overrides(runs.Run(1, "L9", 1.0, "bdf2@0.05", 2), [])
    assert {"solver.rtol=1e-7", "solver.stol=1e-7"} <= set(finer)
    t = np.linspace(0.0, 855.0, 400)
    exact = 100 + 50 * np.sin(t / 60.0)
    g = np.cos(t / 25.0)
    probes = {(3, ref.name): {"time": t, "ldf_pct": exact + 0.05 * g}}     # a first-order space error 0.05·h·g
    lines, e = convergence.time_ladder_lines(probes, 3, ref)
    assert math.isnan(e) and "needs L3_1_bdf2+fp, L3_0.5_bdf2+fp, L3_0.25_bdf2+fp" in lines[0]
    for dt in (1.0, 0.5, 0.25):                               # a second-order error 0.4·Δt²·g
        probes[3, runs.Run(3, "L3", dt, "bdf2+fp").name] = {"time": t, "ldf_pct": exact + 0.4 * dt ** 2 * g}
    probes[3, "L3_1_bdf2@0.05+fp"] = {"time": t, "ldf_pct": exact + 0.04}
    probes[3, "L3_1_bdf2@0.00625+fp"] = {"time": t, "ldf_pct": exact - 0.01}
    lines, e = convergence.time_ladder_lines(probes, 3, ref)
    keep = t >= metrics.T_STABILISATION
    rms_g = np.sqrt(np.mean(g[keep] ** 2))
    assert f"RMSE {0.4 * 0.75 * rms_g:.3f}" in lines[0] and f"RMSE {0.4 * 0.1875 * rms_g:.3f}" in lines[1]
    assert "p = 2.00" in lines[2] and f"own time error {0.4 * 0.0625 * rms_g:.3f}" in lines[2]
    assert e == pytest.approx(0.04, abs=1e-9)                 # the extrapolation removes the Δt² error
    assert "0.00625 against the extrapolated solution: RMSE 0.010" in lines[4]
    # with the space split, the reference's verdict takes that time error as the time part
    for k in (2, 1):
        probes[3, f"L{8 - k}_1_bdf2@0.05+fp"] = {"time": t, "ldf_pct": exact + 0.05 * 2.0 ** (k / 3) * g}
    lines = convergence.split_convergence_lines(probes, {3: ref})
    space = 0.05 * rms_g * 0.5
    assert f"the change on halving its sizes {space:.3f}" in "".join(lines)
    last = lines[-1]
    assert "fixed-step ladder" in last and "+ 0.040 =" in last
    # the time-corrected reference takes the ladder's estimate: ref + (extrapolated − L3 at 0.05)
    how, corrected = analysis.time_corrected(probes, 3, ref)
    assert "extrapolated fixed-step L3" in how
    assert np.allclose(corrected["ldf_pct"], exact + 0.05 * g - 0.04)
    # an order far above BDF2's 2 (here 3): extrapolated with 2, which overstates the finest run's error
    probes[3, "L3_0.25_bdf2+fp"] = {"time": t, "ldf_pct": exact + 0.4 * (0.5 ** 2 - 0.75 / 8) * g}
    lines, e = convergence.time_ladder_lines(probes, 3, ref)
    assert "p = 3.00, above the scheme's 2" in lines[2] and "extrapolated with 2" in lines[2]
    d2 = 0.4 * 0.75 / 8 * rms_g
    assert f"own time error {d2 / 3:.3f}" in lines[2]          # d_2/(2² − 1), not d_2/(2³ − 1)
    fine = exact + 0.4 * (0.5 ** 2 - 0.75 / 8) * g
    coarse = exact + 0.4 * 0.5 ** 2 * g
    assert e == pytest.approx(np.sqrt(np.mean((0.04 - (fine + (fine - coarse) / 3 - exact))[keep] ** 2)), rel=1e-9)
    # an order far below BDF2's 2 (here 1): outside the asymptotic range, no extrapolation
    probes[3, "L3_0.25_bdf2+fp"] = {"time": t, "ldf_pct": exact + 0.4 * (0.5 ** 2 - 0.75 / 2) * g}
    lines, e = convergence.time_ladder_lines(probes, 3, ref)
    assert math.isnan(e) and "p = 1.00, below the scheme's 2" in lines[2]
    assert "L3 at 0.00625 − L3 at 0.05" in analysis.time_corrected(probes, 3, ref)[0]    # the tolerance halving
    # differences that do not shrink: no order, no estimate
    probes[3, "L3_0.25_bdf2+fp"] = {"time": t, "ldf_pct": exact + 0.4 * 0.5 ** 2 * g + 0.4 * 0.75 * g}
    lines, e = convergence.time_ladder_lines(probes, 3, ref)
    assert math.isnan(e) and "no observed order" in lines[2]



def test_the_report_says_how_much_the_field_estimates_change_depends_on_the_mesh():
    ref = runs.Run(3, "L8", 1.0, "bdf2@0.05+fp")
    both = runs.with_fields(ref.scheme, runs.BOTH_FIELDS)
    assert both == "bdf2@0.05,0.005+fp" and runs.Run(3, "refined", 1.0, both, 2) in runs.ladder([3])
    t = np.linspace(0.0, 855.0, 400)
    base = 100.0 + 30.0 * np.sin(t / 40.0)
    probes = {(3, runs.Run(3, g, 1.0, sc).name): {"time": t, "ldf_pct": base + shift}
              for g, changes in (("L3", 0.1), ("refined", -0.2)) for sc, shift in ((ref.scheme, 0.0), (both, changes))}
    lines = convergence.both_estimates_lines(probes, 3, ref)
    assert len(lines) == 3
    assert lines[0].startswith("- Set3, time: L3 in bdf2@0.05,0.005+fp") and "RMSE 0.100" in lines[0]
    assert lines[1].startswith("- Set3, time: refined in") and "RMSE 0.200" in lines[1]
    assert "L3 against refined: RMSE 0.300" in lines[2]            # opposite changes: they differ by their sum
    del probes[3, runs.Run(3, "refined", 1.0, both).name]            # one rung: no comparison of the changes
    assert len(convergence.both_estimates_lines(probes, 3, ref)) == 1
    assert convergence.both_estimates_lines(probes, 3, runs.Run(3, "L8", 1.0, "bdf2+fp")) == []   # fixed steps: none



def test_the_report_compares_each_ladders_fixed_step_run_with_the_adaptive_run_on_its_rung():
    """One fixed-step run a rung is enough to see whether the time error depends on the mesh."""
    ref = runs.Run(3, "L8", 1.0, "bdf2@0.05+fp")
    t_fixed = np.arange(0.0, 856.0)                             # Δt = 1 s
    t_adapt = np.linspace(0.0, 855.0, 331)                       # adaptive output times, off that grid
    base = lambda t: 100.0 + 30.0 * np.sin(t / 40.0)            # noqa: E731
    probes = {(3, "L3_1_bdf2@0.05+fp"): {"time": t_adapt, "ldf_pct": base(t_adapt)},
              (3, "refined_1_bdf2@0.05+fp"): {"time": t_adapt, "ldf_pct": base(t_adapt) + 0.05},
              (3, "L3_1_bdf2+fp"): {"time": t_fixed, "ldf_pct": base(t_fixed) + 0.3},
              (3, "refined_1_bdf2+fp"): {"time": t_fixed, "ldf_pct": base(t_fixed) + 0.05 - 0.1}}
    lines = convergence.fixed_step_lines(probes, 3, ref)
    assert len(lines) == 3
    assert lines[0].startswith("- Set3, time: L3 at Δt = 1 s (bdf2+fp) against L3 in bdf2@0.05+fp")
    assert "RMSE 0.300" in lines[0] and "RMSE 0.100" in lines[1] and lines[1].startswith("- Set3, time: refined")
    assert "L3 against refined: RMSE 0.400" in lines[2]          # +0.3 and −0.1: they differ by 0.4
    set1 = {(1, name): pr for (_, name), pr in probes.items()}
    assert len(convergence.fixed_step_lines(set1, 1, runs.Run(1, "L8", 1.0, "bdf2@0.05+fp"))) == 1   # Set1's ladder: L3 alone
    del probes[3, "refined_1_bdf2+fp"]                            # the refined run not completed: L3's alone
    assert len(convergence.fixed_step_lines(probes, 3, ref)) == 1
    assert convergence.fixed_step_lines(probes, 3, runs.Run(3, "L8", 1.0, "bdf2+fp")) == []    # a fixed-step reference



def test_the_report_compares_the_fixed_step_halving_between_the_ladders():
    """With no step control in it: how much halving the fixed step changes each ladder's rung."""
    ref = runs.Run(3, "L8", 1.0, "bdf2@0.05+fp")
    t1, t05 = np.arange(0.0, 856.0), np.arange(0.0, 855.25, 0.5)
    base = lambda t: 100.0 + 30.0 * np.sin(t / 40.0)            # noqa: E731
    probes = {(3, "L3_1_bdf2+fp"): {"time": t1, "ldf_pct": base(t1) + 0.2},
              (3, "L3_0.5_bdf2+fp"): {"time": t05, "ldf_pct": base(t05) + 0.05},
              (3, "refined_1_bdf2+fp"): {"time": t1, "ldf_pct": base(t1) - 0.1},
              (3, "refined_0.5_bdf2+fp"): {"time": t05, "ldf_pct": base(t05)}}
    line, = convergence.fixed_step_halving_lines(probes, 3, ref)
    assert line.startswith("- Set3, time (fixed steps): the change from Δt = 1 to 0.5 s on L3 against the one from "
                           "1 to 0.5 s on refined (bdf2+fp)")
    assert "RMSE 0.250, max 0.250" in line                     # +0.15 and −0.1: they differ by 0.25
    set1 = {(1, name): pr for (_, name), pr in probes.items()}
    assert convergence.fixed_step_halving_lines(set1, 1, runs.Run(1, "L8", 1.0, "bdf2@0.05+fp")) == []   # Set1: L3's alone
    del probes[3, "refined_0.5_bdf2+fp"]
    assert convergence.fixed_step_halving_lines(probes, 3, ref) == []



def test_the_finer_rung_gives_the_space_change_measured_partial_then_complete(tmp_path):
    ref = runs.Run(2, "L8", 1.0, "bdf2@0.05", 2)
    t = np.linspace(0.0, 855.0, 400)
    shape = np.cos(t / 40.0)
    exact = 100 + 0.0 * t

    def level(k):                                  # space error 0.3·h^2 with h8 = 1 (order 2)
        return {"time": t, "ldf_pct": exact + 0.3 * 2.0 ** (2 * (8 - k) / 3) * shape}

    probes = {(2, ref.name): level(8), (2, "L5_1_bdf2@0.05"): level(5)}
    results = tmp_path / "results"
    (results / "set2").mkdir(parents=True)
    half = t <= 300.0
    store.write_probes(results / "set2" / "L9_1_bdf2@0.05_r2.partial.csv", {"time": t[half], "ldf_pct": level(9)["ldf_pct"][half]})
    (results / "set2" / "L8_1_bdf2@0.05_r2.partial.csv").write_text("time,ldf_pct\n0,100\n")   # the reference's: not a finer run
    (results / "setup").mkdir()
    (results / "setup" / "x.partial.csv").write_text("time,ldf_pct\n0,100\n")         # not a set's folder
    partials = store.partial_runs(results, {2: ref})
    assert list(partials) == [(2, "L9_1_bdf2@0.05")]
    lines = convergence.split_convergence_lines(probes, {2: ref}, partials=partials)
    window = (t >= metrics.T_STABILISATION) & half
    d98 = 0.3 * (1 - 2.0 ** (-2 / 3)) * np.sqrt(np.mean(shape[window] ** 2))
    finer = next(x for x in lines if "one rung finer" in x)
    assert "partial: it has reached t = 300 of 855 s" in finer and f"RMSE {d98:.3f}" in finer
    order = lines[lines.index(finer) + 1]
    assert "p = 2.00" in order and "over those times only" in order
    own = 0.3 * np.sqrt(np.mean(shape[window] ** 2))
    assert f"space error {own:.3f}" in order and f"halving its sizes {own * 0.75:.3f}" in order
    probes[2, "L3_1_bdf2@0.00625"] = {"time": t, "ldf_pct": exact + 0.01}
    probes[2, "L3_1_bdf2@0.05"] = {"time": t, "ldf_pct": exact}
    assert not any("halving both" in x for x in convergence.split_convergence_lines(probes, {2: ref}, partials=partials))
    probes[2, "L9_1_bdf2@0.05"] = level(9)         # completed: its projection is the space part
    lines = convergence.split_convergence_lines(probes, {2: ref})
    full = 0.3 * np.sqrt(np.mean(shape[t >= metrics.T_STABILISATION] ** 2)) * 0.75
    assert not any("partial" in x for x in lines)
    verdict = next(x for x in lines if "halving both" in x)
    assert f"at most {full:.3f} + 0.010 = {full + 0.01:.3f}" in verdict and "; meets the" in verdict
    probes[2, "L3_1_bdf2@0.00078125"] = {"time": t, "ldf_pct": exact + 0.014}     # halved again: 0.004 more
    lines = convergence.split_convergence_lines(probes, {2: ref})
    verdict = next(x for x in lines if "time-corrected reference by" in x)
    assert "(the halved steps halved again): RMSE 0.004" in lines[lines.index(verdict) - 1]
    assert f"time-corrected reference by at most {full:.3f} + 0.004 = {full + 0.004:.3f}" in verdict


def test_the_controlled_runs_solved_tighter_give_the_time_corrected_references_steps_change():
    ref = runs.Run(2, "L8", 1.0, "bdf2@0.05", 2)
    t = np.linspace(0.0, 855.0, 400)
    exact = 100 + 50 * np.sin(t / 60.0)
    g = np.cos(t / 25.0)
    keep = t >= metrics.T_STABILISATION
    rms_g = np.sqrt(np.mean(g[keep] ** 2))
    probes = {(2, ref.name): {"time": t, "ldf_pct": exact + 0.05 * g}}      # its own space error
    for k in (3, 2):                                           # a first-order space error 0.05·h·g
        probes[2, f"L{8 - k}_1_bdf2@0.05"] = {"time": t, "ldf_pct": exact + 0.05 * 2.0 ** (k / 3) * g}
    for dt in (1.0, 0.5, 0.25):                                # the fixed-step ladder, second order
        probes[2, runs.Run(2, "L3", dt, "bdf2").name] = {"time": t, "ldf_pct": exact + 0.4 * dt ** 2 * g}
    # at the reference's options the solves' error grows with the steps (0.01, 0.08, 0.64); solved tighter
    # each run is off the exact solution by its time error alone (0.04, 0.02, 0.01)
    newton = {}
    for k, (solve, time_error) in enumerate(((0.01, 0.04), (0.08, 0.02), (0.64, 0.01))):
        name = runs.Run(2, "L3", 1.0, f"bdf2@{0.05 / 8 ** k:g}").name
        probes[2, name] = {"time": t, "ldf_pct": exact + time_error + solve}
        newton[2, name] = ({"time": t, "ldf_pct": exact + time_error}, {"rtol": 1e-9, "stol": 1e-9})
    lines = convergence.split_convergence_lines(probes, {2: ref})
    assert not any("Newton" in x for x in lines)                 # no checks: no lines
    assert "0.550 (measured; the change on halving the time-corrected" in next(x for x in lines if "halved again" in x)
    lines = convergence.split_convergence_lines(probes, {2: ref}, newton=newton)
    tight = [x for x in lines if ", Newton: L3" in x]
    assert len(tight) == 3 and all("(rtol 1e-09, stol 1e-09)" in x for x in tight)
    assert "its run at the reference's options: RMSE 0.010" in tight[0] and "RMSE 0.640" in tight[2]
    assert "extrapolated solution: RMSE 0.040" in tight[0] and "extrapolated solution: RMSE 0.010" in tight[2]
    again = next(x for x in lines if "at those options: RMSE" in x)
    assert "RMSE 0.010 (measured" in again
    space = 0.05 * rms_g * 0.5
    verdict = lines[lines.index(again) + 1]
    assert "solved as tight as the fixed-step ladder" in verdict and f"{space:.3f} + 0.010 =" in verdict
    assert "meets" in verdict and "NOT" not in verdict
    del newton[2, "L3_1_bdf2@0.00078125"]                        # without /64: no change, no verdict
    lines = convergence.split_convergence_lines(probes, {2: ref}, newton=newton)
    assert sum(", Newton: L3" in x for x in lines) == 2 and not any("at those options" in x for x in lines)
    # the same runs solved with the increment test instead: their own lines, named so, and a verdict
    lines = convergence.split_convergence_lines(probes, {2: ref}, increment=newton)
    assert not any("solved tighter" in x for x in lines)
    named = [x for x in lines if convergence.INCREMENT_HOW in x and ", Newton: L3" in x]
    assert len(named) == 2 and "extrapolated solution: RMSE 0.040" in named[0]
    # capped: a verdict only where the cap is halved with the tolerance
    def capped(caps):
        return {(2, runs.Run(2, "L3", 1.0, f"bdf2@{tol:g}").name): ({"time": t, "ldf_pct": exact + e}, {"dt_max": cap})
                for tol, e, cap in zip((0.00625, 0.00078125), (0.02, 0.01), caps)}
    lines = convergence.split_convergence_lines(probes, {2: ref}, capped=capped((1.0, 0.5)))
    assert any(convergence.CAPPED_HOW in x and "halving both" in x for x in lines)
    lines = convergence.split_convergence_lines(probes, {2: ref}, capped=capped((0.5, 0.5)))
    assert not any(convergence.CAPPED_HOW in x and "halving both" in x for x in lines)
    assert any("the caps (0.5 s, 0.5 s) are not halved" in x for x in lines)
