"""The plan of the space–time ladder: run names, schemes, overrides, the default ladder and the shipped runs.
(benchmarks/space_time/runs.py, issue 18)"""

import math
from pathlib import Path

import pytest

from benchmarks.space_time import cli, cost, runs, store
from poroframe.core import scenario as sc
from poroframe.core.plugin import load_registry
from tests.helpers import SCENARIOS


def test_plan_holds_the_ladder_and_one_reference_per_set_once():
    planned = runs.plan()
    assert len(planned) == 3 * (9 + 2) * 5 * 2 + 3        # the ladder and the (probe-controlled) references
    assert len(set(planned)) == len(planned)
    assert runs.Run(2, "L8", 0.25, "bdf2") in planned
    assert {runs.reference_of(s) for s in runs.SETS} <= set(planned)
    extra = runs.plan(sets=[1], rungs=[0], dts=[1], schemes=["bdf2"], ref_level=9, ref_dt=0.125, ref_scheme="bdf2")
    assert extra == [runs.Run(1, "L0", 1.0, "bdf2"), runs.Run(1, "L9", 0.125, "bdf2")]
    assert runs.plan(sets=[3], only_reference=True) == [runs.Run(3, "L8", 1.0, "bdf2@0.05+fp")]   # REF_SCHEMES
    assert runs.plan(sets=[3], only_reference=True, ref_scheme="bdf2@0.1") == [runs.Run(3, "L8", 1.0, "bdf2@0.1")]
    same = runs.plan(sets=[1], rungs=[8], dts=[1], schemes=["bdf2@0.05"])   # the ladder's own run
    assert same == [runs.Run(1, "L8", 1.0, "bdf2@0.05")]



def test_probe_controlled_schemes_their_overrides_steps_and_half_resolution():
    assert runs.scheme_parts("bdf2") == ("bdf2", None) and runs.scheme_parts("bdf2@0.05") == ("bdf2", 0.05)
    for bad in ("bdf3", "bdf2@", "bdf2@-1", "bdf2@x"):
        with pytest.raises(SystemExit, match="scheme"):
            runs.scheme_parts(bad)
    o = runs.run_overrides(runs.Run(1, "L8", 1.0, "bdf2@0.05"), 10)
    assert 'time.scheme="bdf2"' in o and "time.adaptive=true" in o and "time.probe_tolerance=0.05" in o
    assert 'time.error_probe="ldf_pct"' in o and "time.dt=1" in o and "time.dt_max=10" in o
    # the cap scales with Δt: at Δt/2 (and TOL/8) every step length of the controller is halved
    assert "time.dt_max=5" in runs.run_overrides(runs.Run(1, "L3", 0.5, "bdf2@0.00625"), 10)
    assert not any("adaptive" in x or "dt_max" in x for x in runs.run_overrides(runs.Run(1, "L0", 1.0, "bdf2"), 10))
    assert cost.steps_of(1.0, 855.0, 0.0, "bdf2@0.05") == 257
    assert cost.steps_of(1.0, 855.0, 0.0, "bdf2@0.4") == math.ceil(257 / 2 - 1e-9)      # 8^(1/3) = 2
    assert cost.steps_of(1.0, 855.0, 427.5, "bdf2@0.05") == 129
    assert runs.half_resolution(runs.Run(1, "L8", 1.0, "bdf2@0.05", 2)) == runs.Run(1, "L5", 1.0, "bdf2@0.4")
    assert runs.half_resolution(runs.Run(1, "L8", 0.25, "bdf2")) == runs.Run(1, "L5", 0.5, "bdf2")
    args = cli.parser().parse_args(["plan", "--schemes", "bdf2@0.2", "backward_euler"])
    assert args.schemes == ["bdf2@0.2", "backward_euler"] and args.ref_scheme is None
    with pytest.raises(SystemExit):
        cli.parser().parse_args(["plan", "--schemes", "rk4"])



def test_the_geometry_fixed_point_is_a_scheme_suffix_kept_by_every_derived_run():
    assert runs.scheme_parts("bdf2@0.05+fp") == ("bdf2", 0.05) and runs.scheme_parts("bdf2+fp") == ("bdf2", None)
    assert runs.fixed_point("bdf2@0.05+fp") == ("bdf2@0.05", True) and runs.fixed_point("bdf2@0.05") == ("bdf2@0.05", False)
    for bad in ("bdf2@+fp", "bdf2+f", "fp"):
        with pytest.raises(SystemExit, match="scheme"):
            runs.scheme_parts(bad)
    fp, lag = runs.Run(3, "L8", 1.0, "bdf2@0.05+fp", 2), runs.Run(3, "L8", 1.0, "bdf2@0.05", 2)
    assert fp.name == "L8_1_bdf2@0.05+fp_r2" != lag.name
    assert "solver.geometry_iterations=5" in runs.run_overrides(fp, 10)
    assert "solver.geometry_iterations=0" in runs.run_overrides(lag, 10)       # explicit: a default change
    assert "solver.geometry_iterations=0" in runs.run_overrides(runs.Run(1, "L0", 1.0, "backward_euler"), 10)
    assert runs.half_resolution(fp) == runs.Run(3, "L5", 1.0, "bdf2@0.4+fp")
    assert runs.coarser(fp, 1).scheme == "bdf2@0.1+fp" and runs.coarser(lag, 1).scheme == "bdf2@0.1"
    assert runs.with_tolerance("bdf2@0.05+fp", 0.00625) == "bdf2@0.00625+fp"
    assert runs.Run(3, "L4", 1.0, "bdf2@0.05+fp", 2) in runs.ladder([3])           # the defaults' candidates
    assert runs.Run(3, "refined", 1.0, "bdf2@0.05+fp", 2) in runs.ladder([3])      # the study's meshes too
    assert store.geometry_label({"solver": {"geometry_iterations": 5}}) == "fixed point (5)"
    assert store.geometry_label({"solver": {}}) == store.geometry_label({}) == "lagged"
    args = cli.parser().parse_args(["plan", "--schemes", "bdf2@0.05+fp"])
    assert args.schemes == ["bdf2@0.05+fp"]



def test_a_scheme_can_hold_the_fields_estimate_next_to_the_probes():
    both = "bdf2@0.05,5e-3+fp"
    assert runs.scheme_parts(both) == ("bdf2", 0.05) and runs.field_tolerance(both) == 0.005
    assert runs.field_tolerance("bdf2@0.05+fp") is None and runs.field_tolerance("bdf2") is None
    for bad in ("bdf2@0.05,", "bdf2@0.05,-1", "bdf2@0.05,x+fp", "bdf2,5e-3", "bdf2@,5e-3"):
        with pytest.raises(SystemExit, match="scheme"):
            runs.scheme_parts(bad)
    o = runs.run_overrides(runs.Run(3, "refined", 1.0, both, 2), 10)
    assert "time.error_tolerance=0.005" in o and "time.probe_tolerance=0.05" in o
    assert "solver.geometry_iterations=5" in o
    assert not any("error_tolerance" in x for x in runs.run_overrides(runs.Run(3, "L3", 1.0, "bdf2@0.05+fp"), 10))
    # every step halved: the probe's tolerance / 8 (local error ∝ Δt³), the fields' / 4 (∝ Δt²)
    assert runs.with_tolerance(both, 0.00625) == "bdf2@0.00625,0.00125+fp"
    assert runs.half_resolution(runs.Run(3, "L8", 1.0, both)).scheme == "bdf2@0.4,0.02+fp"
    assert runs.fixed_steps(both) == "bdf2+fp"
    assert runs.Run(3, "refined", 1.0, both, 2).name == "refined_1_bdf2@0.05,5e-3+fp_r2"
    assert cli.parser().parse_args(["plan", "--schemes", both]).schemes == [both]



def test_names_rungs_and_overrides():
    assert runs.Run(1, "L-3", 0.5, "bdf2").name == "L-3_0.5_bdf2"
    assert runs.Run(1, "refined", 1.0, "backward_euler", 2).name == "refined_1_backward_euler_r2"
    assert [runs.rung_name(g) for g in (3, "-3", "L5", "coarse")] == ["L3", "L-3", "L5", "coarse"]
    with pytest.raises(SystemExit, match="rung 'fine'"):
        runs.rung_name("fine")
    assert runs.rung_overrides("L4") == ["geometry.refinement=4", 'geometry.algorithm="hxt"']
    assert runs.rung_overrides("refined")[0].endswith('data/meshes/phalanx_refined.msh"')
    o = runs.run_overrides(runs.Run(1, "L0", 0.5, "bdf2"), 25)
    assert "time.dt=0.5" in o and 'time.scheme="bdf2"' in o and "checkpoint.every_steps=25" in o



def test_select_filters_each_dimension():
    planned = runs.plan()
    sel = runs.select(planned, sets=[2], rungs=["coarse", 3], dts=[1], schemes=["bdf2"])
    assert sorted(r.name for r in sel) == ["L3_1_bdf2", "coarse_1_bdf2"]
    assert all(r.set == 2 for r in sel)



def test_the_reference_runs_on_the_largest_rank_count():
    planned = runs.plan(sets=[1], rungs=[0], dts=[1], schemes=["bdf2"], ranks=[1, 2], ref_level=0, ref_dt=0.5,
                   ref_scheme="bdf2")
    assert planned[-1] == runs.Run(1, "L0", 0.5, "bdf2", 2) and len(planned) == 3



def test_coarser_refines_space_and_time_together_and_matches_half_resolution():
    ref = runs.Run(1, "L8", 1.0, "bdf2@0.05", 2)
    assert runs.coarser(ref, 3) == runs.half_resolution(ref) == runs.Run(1, "L5", 1.0, "bdf2@0.4")
    assert runs.coarser(ref, 1) == runs.Run(1, "L7", 1.0, "bdf2@0.1")
    assert runs.coarser(ref, 2) == runs.Run(1, "L6", 1.0, "bdf2@0.2")
    with pytest.raises(ValueError):
        runs.coarser(runs.Run(1, "L8", 1.0, "bdf2"), 1)
    with pytest.raises(ValueError):
        runs.coarser(runs.Run(1, "refined", 1.0, "bdf2@0.1"), 1)



def test_rim_refined_rungs_keep_their_family():
    assert runs.rung_name("R5") == "R5" and runs.rung_name("L5") == runs.rung_name(5) == "L5"
    assert runs.rung_level("R5") == 5 and runs.rung_level("refined") is None
    o = runs.rung_overrides("R5")
    assert "geometry.refinement=5" in o and f"geometry.size_edge={runs.RIM_EDGE_M:g}" in o
    assert not any("size_edge" in x for x in runs.rung_overrides("L5"))
    assert runs.half_resolution(runs.Run(1, "R8", 1.0, "bdf2@0.05")).rung == "R5"
    assert runs.coarser(runs.Run(1, "R8", 1.0, "bdf2@0.05"), 1).rung == "R7"
    assert cost.ladder_cells()["R5"] == 33740
    with pytest.raises(SystemExit, match="R<k>"):
        runs.rung_name("X5")



def test_the_default_ladder_holds_its_families_the_checks_and_the_reference_once():
    three = runs.ladder(sets=[3])                  # Set3's reference and its checks in its scheme
    assert three[-1] == runs.Run(3, "L8", 1.0, "bdf2@0.05+fp", 2)
    assert {runs.Run(3, "L5", 1.0, "bdf2@0.4+fp", 2), runs.Run(3, "L3", 1.0, "bdf2@0.00625+fp", 2),
            runs.Run(3, "L3", 0.25, "bdf2+fp", 2)} <= set(three)          # the fixed-step time ladder
    assert runs.Run(3, "L8", 1.0, "bdf2@0.05", 2) not in three
    planned = runs.ladder(sets=[1, 2])
    assert len(set(planned)) == len(planned)
    ref = runs.Run(2, "L8", 1.0, "bdf2@0.05", 2)
    assert planned[-1] == ref and runs.Run(1, "L8", 1.0, "bdf2@0.05", 2) in planned
    for check in (runs.Run(2, "L7", 1.0, "bdf2@0.1", 2), runs.Run(2, "L6", 1.0, "bdf2@0.2", 2),
                  runs.Run(2, "L5", 1.0, "bdf2@0.4", 2),                        # coarser(ref, 1..3)
                  runs.Run(2, "L3", 1.0, "bdf2@0.05", 2), runs.Run(2, "L3", 1.0, "bdf2@0.00625", 2),
                  runs.Run(2, "L5", 1.0, "bdf2@0.00625", 2)):                  # the time check
        assert check in planned
    assert runs.Run(1, "refined", 1.0, "backward_euler", 2) in planned               # the published configuration
    assert runs.Run(1, "shipped", 1.0, "backward_euler", 1) in planned               # the shipped one
    assert runs.Run(1, "L8", 0.25, "bdf2", 1) not in planned and runs.Run(1, "L4", 1.0, "bdf2", 2) not in planned
    per_set = [r for r in planned if r.set == 1]
    assert len(per_set) == len(planned) // 2
    # a reference without probe control has no coarser checks, only itself
    plain = runs.ladder(sets=[1], ref=runs.Run(1, "L6", 0.5, "bdf2", 2), families=())
    assert plain == [runs.Run(1, "L6", 0.5, "bdf2", 2)]



def test_the_shipped_rung_is_the_draft_scenario_as_it_is():
    assert runs.rung_name("shipped") == "shipped" and runs.rung_level("shipped") is None
    assert runs.rung_overrides("shipped") == []
    assert cost.ladder_cells()["shipped"] == cost.DEFAULT_CELLS



def _configuration(path, overrides=()):
    s = sc.load(path, load_registry(), overrides)
    geometry = dict(s.geometry.parameters)
    if geometry.get("mesh_file"):
        geometry["mesh_file"] = Path(geometry["mesh_file"]).resolve()
    return geometry, s.geometry.motion, dict(s.time), dict(s.solver), s.probes



@pytest.mark.parametrize("n", runs.SETS)
@pytest.mark.parametrize("variant, run", [("", runs.SHIPPED_RUN), ("_quick", runs.QUICK_RUN)])
def test_the_shipped_scenarios_are_the_ladder_runs_that_measured_them(n, variant, run):
    """phalanx_set{n}.toml (and its quick variant) is the configuration whose error the ladder measured:
    the draft base with the run's overrides and the solver options the runs were made with."""
    measured = runs.run_overrides(runs.Run(n, *run), checkpoint_steps=25)
    measured = [o for o in measured if not o.startswith(("output.", "checkpoint.", "probes.ldf="))]
    base = SCENARIOS / runs.BASE_SCENARIO.format(n=n)
    assert _configuration(SCENARIOS / f"phalanx_set{n}{variant}.toml") == \
        _configuration(base, [*measured, *runs.SHIPPED_SOLVER])
    assert _configuration(base) != _configuration(SCENARIOS / f"phalanx_set{n}.toml")
