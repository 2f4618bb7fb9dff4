"""The pure parts of benchmarks/preconditioner_variants.py: variants, the steps of a resumed copy,
the table."""

import pytest

from benchmarks import preconditioner_variants as pv
from tests.helpers import good_checkpoint


def test_a_variant_is_a_name_and_raw_petsc_options():
    assert pv.parse_variant("baseline") == pv.Variant("baseline")
    v = pv.parse_variant('lu=fieldsplit_p_pc_type="lu", fieldsplit_p_pc_factor_mat_solver_type="mumps"')
    assert v.name == "lu" and v.overrides() == ['solver.petsc.fieldsplit_p_pc_type="lu"',
                                                'solver.petsc.fieldsplit_p_pc_factor_mat_solver_type="mumps"']
    for bad in ("=x=1", "p3=max_iter"):
        with pytest.raises(SystemExit, match="expected NAME"):
            pv.parse_variant(bad)


def _row(t, krylov, wall):
    return {"time": str(t), "dt": "1.0", "newton": "2", "krylov": str(krylov), "factorisations": "0", "wall_s": str(wall)}


def test_new_steps_take_each_steps_own_wall_time_from_the_cumulative_column():
    rows = [_row(1, 10, 100.0), _row(2, 20, 150.0), _row(3, 30, 230.0), _row(4, 40, 250.0)]
    new = pv.new_steps(rows, 2)
    assert [r["krylov"] for r in new] == [30, 40]
    assert [r["step_wall_s"] for r in new] == pytest.approx([80.0, 20.0])
    assert pv.new_steps(rows[:1], 0)[0]["step_wall_s"] == 100.0


def test_table_puts_the_variants_side_by_side_with_totals(tmp_path):
    a = pv.new_steps([_row(1, 40, 60.0), _row(2, 60, 127.0)], 0)
    b = pv.new_steps([_row(1, 20, 50.0), _row(2, 40, 100.0)], 0)
    text = pv.table({"base": a, "p3": b}, [pv.Variant("base"), pv.Variant("p3", ("x=3",))], tmp_path / "L8", 2)
    assert "| 1 | 1.00 | 1 | 40 | 60.0 | 20 | 50.0 |" in text
    assert "| p3 | 60 | 100.0 | 0.79 |" in text and "`x=3`" in text
    pv.write_csv({"base": a}, tmp_path / "o.csv")
    assert (tmp_path / "o.csv").read_text().splitlines()[1].startswith("base,1,1.0,1.0,2,40,0,")


def test_the_source_is_never_the_work_folder(tmp_path):
    (tmp_path / "run" / "checkpoints").mkdir(parents=True)
    with pytest.raises(SystemExit, match="--work must not"):
        pv.main([str(tmp_path / "run"), "--variant", "a", "--work", str(tmp_path / "run" / "w"),
                 "--out", str(tmp_path / "o")])
    with pytest.raises(SystemExit, match="no checkpoints"):
        pv.main([str(tmp_path), "--variant", "a", "--work", str(tmp_path / "w"), "--out", str(tmp_path / "o")])


def test_a_resume_starts_at_the_newest_checkpoints_steps_not_the_runs(tmp_path):
    header = "time,dt,newton,krylov,factorisations,error,rejected,wall_s\n"
    row = "1.0,1.0,2,10,1,,0,5.0\n"
    (tmp_path / "steps.csv").write_text(header + row * 5)          # two steps past the checkpoint
    assert pv.checkpoint_steps(tmp_path) == 5                      # no checkpoint: the run's own
    for step, n in (("step-00000002", 2), ("step-00000003", 3)):
        good_checkpoint(tmp_path / "checkpoints" / step, {"steps.csv": header + row * n})
    damaged = tmp_path / "checkpoints" / "step-00000004"        # newer, cut off before its manifest
    damaged.mkdir()
    (damaged / "steps.csv").write_text(header + row * 4)
    assert pv.checkpoint_steps(tmp_path) == 3                   # the one the resume takes
    assert len(pv.step_rows(tmp_path / "steps.csv")) == 3       # the copy's history as the resume starts it
    for step in ("step-00000002", "step-00000003"):
        (tmp_path / "checkpoints" / step / "steps.csv").write_text(header)     # truncated
    with pytest.raises(SystemExit, match="no good checkpoint.*step-00000004: no checkpoint.json"):
        pv.checkpoint_steps(tmp_path)

