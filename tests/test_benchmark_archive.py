"""benchmarks/archive.py: a long study's small results survive a session and lay back for resume."""

from __future__ import annotations

import json

from benchmarks import archive


def _run(folder, status, columns=("time", "ldf_pct", "u_probe")):
    folder.mkdir(parents=True)
    (folder / "run.json").write_text(json.dumps({"status": status}))
    (folder / "probes.csv").write_text(",".join(columns) + "\n" + ",".join("1" for _ in columns) + "\n")
    (folder / "fields").mkdir()
    (folder / "fields" / "u.bp").write_text("big")


def test_save_keeps_finished_runs_and_restore_never_replaces(tmp_path):
    results, kept = tmp_path / "results", tmp_path / "kept"
    results.mkdir()
    (results / "calibration.json").write_text("{}")
    (results / "evals").mkdir()
    (results / "evals" / "00000.json").write_text('{"z": [0.5]}')
    _run(results / "evals" / "00000", "completed")
    _run(results / "evals" / "00001", "running")
    assert archive.save(results, kept, ["time", "ldf_pct"]) == 1
    assert (kept / "evals" / "00000" / "probes.csv").read_text().splitlines()[0] == "time,ldf_pct"
    assert not (kept / "evals" / "00001").exists()              # unfinished: rerun on resume
    assert not (kept / "evals" / "00000" / "fields").exists()
    fresh = tmp_path / "fresh"
    assert archive.restore(kept, fresh) == 4
    assert json.loads((fresh / "evals" / "00000" / "run.json").read_text())["status"] == "completed"
    (fresh / "calibration.json").write_text('{"mine": 1}')
    archive.restore(kept, fresh)
    assert json.loads((fresh / "calibration.json").read_text()) == {"mine": 1}   # not replaced
    assert archive.main(["restore", str(tmp_path / "nothing"), str(fresh)]) == 2
