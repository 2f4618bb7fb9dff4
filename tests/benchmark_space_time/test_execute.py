"""Running the space–time runs: the commands of a new and a resumed run.
(benchmarks/space_time/execute.py, issue 18)"""

from benchmarks.space_time import execute, runs


def test_a_resumed_run_gets_only_the_solver_and_checkpoint_overrides(tmp_path):
    run = runs.Run(1, "L8", 1.0, "bdf2@0.05", 2)
    extra = ["solver.rtol=1e-7", "time.dt_max=5", "solver.petsc.fieldsplit_p_pc_hypre_boomeramg_max_iter=3",
             "checkpoint.keep=2"]
    new = execute.command(run, tmp_path / "s.toml", tmp_path / "d", False, 10, extra)
    resumed = execute.command(run, tmp_path / "s.toml", tmp_path / "d", True, 10, extra)
    assert new[:3] == ["mpirun", "-n", "2"] and "time.dt_max=5" in new
    sets = [resumed[i + 1] for i, a in enumerate(resumed) if a == "--set"]
    assert "--resume" in resumed and sets == [extra[0], extra[2], extra[3]]
