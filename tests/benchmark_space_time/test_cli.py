"""The space–time command line: the selection, the reference filters, a report over a partial reference.
(benchmarks/space_time/cli.py, issue 18)"""

import json

import numpy as np
import pytest

from benchmarks.space_time import cli, runs, store


def test_without_reference_leaves_the_references_out(capsys):
    args = ["plan", "--sets", "1", "--levels", "3", "--dt", "1", "--schemes", "bdf2@0.05", "--ranks", "2",
            "--work", "/nonexistent-space-time"]
    cli.main(args)
    assert "L8_1_bdf2@0.05_r2" in capsys.readouterr().out
    cli.main(args + ["--without-reference"])
    out = capsys.readouterr().out
    assert "L8_1_bdf2@0.05" not in out and "L3_1_bdf2@0.05_r2" in out
    with pytest.raises(SystemExit, match="exclude"):
        cli.main(args + ["--without-reference", "--only-reference"])



def test_an_interrupted_reference_reports_over_its_span_and_is_replaced_when_complete(tmp_path):
    work, results = tmp_path / "work", tmp_path / "results"
    ref, run = runs.Run(1, "L8", 1.0, "bdf2@0.05", 2), runs.Run(1, "L5", 1.0, "bdf2@0.4", 2)
    d = store.run_dir(work, ref)
    d.mkdir(parents=True)
    t = np.arange(0.0, 370.0, 1.0)
    (d / "probes.csv").write_text("time,ldf_pct,ldf\n" + "".join(f"{v},{100 + 0.01 * v},{1 + v}\n" for v in t))
    assert store.keep_partial(ref, work, results) == pytest.approx(369.0)
    csv_path, json_path = store.result_paths(results, run)
    tr = np.arange(0.0, 855.1, 2.0)
    csv_path.write_text("time,ldf_pct\n" + "".join(f"{v},{100 + 0.01 * v + 0.3}\n" for v in tr))
    json_path.write_text(json.dumps({"set": 1, "rung": "L5", "dt": 1.0, "scheme": "bdf2@0.4", "ranks": 2,
                                     "name": run.name, "status": "completed", "wall_time_s": 10.0, "cells": 32015}))
    cli.main(["report", "--sets", "1", "--results", str(results), "--out", str(tmp_path / "out")])
    md = (tmp_path / "out" / "space_time.md").read_text()
    assert "partial: not completed, up to t = 369 s" in md and "not determined while a reference is partial" in md
    assert "L5_1_bdf2@0.4 against L8_1_bdf2@0.05: RMSE 0.300" in md
    # completed: the partial file goes
    (d / "run.json").write_text(json.dumps({"status": "completed", "statistics": {"wall_time_s": 5.0}}))
    store.collect(ref, work, results, True)
    assert not store.partial_path(results, ref).exists() and store.result_paths(results, ref)[0].exists()



def test_selection_filters_the_ladder_or_builds_the_grid():
    def sel(*argv):
        return cli.selection(cli.parser().parse_args(["plan", *argv]))

    planned, ranks = sel("--sets", "2", "--levels", "3", "5", "--dt", "1", "--schemes", "bdf2@0.05")
    assert ranks == runs.REF_RANKS
    assert {r.name for r in planned} == {"L3_1_bdf2@0.05_r2", "L5_1_bdf2@0.05_r2", "L8_1_bdf2@0.05_r2",
                                      "L3_1_bdf2@0.05"}            # L3 is in the 1-rank family too
    planned, _ = sel("--sets", "1", "--levels", "R5")                 # not in the ladder: only the reference
    assert [r.name for r in planned] == ["L8_1_bdf2@0.05_r2"]
    planned, _ = sel("--sets", "1", "--levels", "R3")                 # only in the fixed-point family
    assert {r.name for r in planned} == {"R3_1_bdf2@0.05+fp_r2", "L8_1_bdf2@0.05_r2"}
    planned, ranks = sel("--grid", "--sets", "1", "--levels", "R3", "--dt", "1", "--schemes", "bdf2@0.05",
                      "--ranks", "2")
    assert ranks == 2 and {r.name for r in planned} == {"R3_1_bdf2@0.05_r2", "L8_1_bdf2@0.05_r2"}
    assert sel("--grid")[0] == runs.plan()
    planned, _ = sel("--sets", "3", "--only-reference")
    assert planned == [runs.Run(3, "L8", 1.0, "bdf2@0.05+fp", 2)]
    planned, _ = sel("--sets", "1", "3", "--only-reference", "--ref-scheme", "bdf2@0.1")
    assert planned == [runs.Run(1, "L8", 1.0, "bdf2@0.1", 2), runs.Run(3, "L8", 1.0, "bdf2@0.1", 2)]
    planned, _ = sel("--sets", "3", "--levels", "3", "--schemes", "bdf2@0.00625+fp")   # Set3's time check
    assert {r.name for r in planned} == {"L3_1_bdf2@0.00625+fp_r2", "L8_1_bdf2@0.05+fp_r2"}
    planned, _ = sel("--sets", "1", "--ranks", "1", "--levels", "shipped")
    assert {r.name for r in planned} == {"shipped_1_bdf2@0.05", "shipped_1_backward_euler", "L8_1_bdf2@0.05_r2"}
