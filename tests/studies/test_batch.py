"""poroframe.studies.batch: a point that is refused or fails is recorded, never raised; one that ended is
not run again; one killed half-way (no final status) is."""

import json

from poroframe.studies.batch import message_of, run_point, status_of
from tests.helpers import SCENARIOS

SCENARIO = SCENARIOS / "terzaghi_column.toml"


def test_refused_values_are_recorded_as_failed_in_process_and_as_subprocess(tmp_path):
    for in_process in (True, False):
        run_dir = tmp_path / f"p{in_process}"
        assert run_point(SCENARIO, ["phases.solid.nu=0.7"], run_dir, in_process=in_process) == "failed"
        assert status_of(run_dir) == "failed" and "nu" in message_of(run_dir)


def test_ended_points_are_kept_and_killed_ones_run_again(tmp_path):
    run_dir = tmp_path / "p"
    run_dir.mkdir()
    (run_dir / "run.json").write_text(json.dumps({"status": "completed"}))
    assert run_point(SCENARIO, ["phases.solid.nu=0.7"], run_dir, in_process=True) == "completed"
    (run_dir / "run.json").write_text(json.dumps({"status": "running"}))     # killed half-way
    (run_dir / "stale.txt").write_text("left by the killed run")
    assert run_point(SCENARIO, ["phases.solid.nu=0.7"], run_dir, in_process=True) == "failed"
    assert not (run_dir / "stale.txt").exists()
