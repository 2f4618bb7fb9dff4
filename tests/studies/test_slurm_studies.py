"""Studies and calibrations with ``[scheduler] kind = "slurm"`` on a real one-node Slurm
(tests/slurm_cluster.py; skipped with the daemon's reason where it cannot start): a Terzaghi
study through one array equals the same study run here; an element cancelled with scancel is
resubmitted and the study completes; samples stopped by the wall-time warning (USR1) checkpoint
and resume in their next attempt, bit for bit; a calibration of the analytic "wave" phase (one
array per optimiser step) gives the fit it gives here. The scheduler table's validation needs
no cluster."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from poroframe.errors import ScenarioError
from poroframe.studies import calibration, scheduler, sensitivity, slurm
from tests.helpers import SCENARIOS
from tests.slurm_cluster import slurm_cluster  # noqa: F401  (the fixture)
from tests.studies.models import one_cell_scenario, write_recordings
from tests.studies.wave_plugin import install, wave_plugin

FAST = 'poll_s = 1\nretries = 2\nsignal_s = 0\ntime = "5"\n'
QUICK = ["time.end=20.0", "output.every=0", "output.plot=false", "checkpoint.every_steps=0"]


def write_study(tmp_path, name: str, sets, slurm_table: str = "", params=("E", "permeability")) -> Path:
    keys = {"E": ("phases.solid.E", 3000.0, 8000.0, "false"),
            "permeability": ("phases.interstitial_fluid.permeability", 5e-15, 5e-14, "true")}
    body = "".join(f"[parameters.{p}]\nkey = \"{keys[p][0]}\"\nminimum = {keys[p][1]!r}\nmaximum = {keys[p][2]!r}\n"
                   f"log = {keys[p][3]}\n" for p in params)
    path = tmp_path / f"{name}.toml"
    path.write_text(f"[study]\nname = \"{name}\"\nscenario = \"{SCENARIOS / 'terzaghi_column.toml'}\"\n"
                    f"method = \"study\"\nsamples = 1\npair_samples = 0\njobs = 0\n"
                    f"set = [{', '.join(repr(s).replace(chr(39), chr(34)) for s in sets)}]\n{body}"
                    "[quantities.settlement]\nprobe = \"u_top\"\nreduce = \"final\"\n"
                    + (f"[scheduler]\nkind = \"slurm\"\n{slurm_table}" if slurm_table else ""))
    return path


def _logs(out) -> str:
    return "\n".join(f"--- {p.name}\n{p.read_text()}" for p in sorted((out / "slurm" / "logs").glob("*")))


def _records(out) -> list[dict]:
    return json.loads((out / "slurm" / "submissions.json").read_text())


# ---------------------------------------------------------------- the table (no cluster)

def test_the_scheduler_table_is_validated_before_anything_runs(tmp_path):
    assert sensitivity.load(write_study(tmp_path, "local", QUICK)).scheduler == scheduler.Scheduler()
    study = sensitivity.load(write_study(tmp_path, "s", QUICK, 'throttle = 4\ntime = "00:30:00"\nsignal_s = 120\n'
                                         'sbatch = ["--mem=2G"]\nwait = false\n'))
    s = study.scheduler
    assert (s.kind, s.wait, s.slurm.throttle, s.slurm.ntasks, s.slurm.time, s.slurm.sbatch) == \
        ("slurm", False, 4, 1, "00:30:00", ("--mem=2G",))
    for table, where, match in (('kind = "pbs"\n', "scheduler.kind", "allowed: local, slurm"),
                                ('kind = "local"\nthrottle = 2\n', "scheduler.throttle", "takes no other key"),
                                ('kind = "slurm"\nwalltime = "1"\n', "scheduler.walltime", "allowed: kind, wait"),
                                ('kind = "slurm"\nwait = 1\n', "scheduler.wait", "true or false"),
                                ('kind = "slurm"\ntime = "1"\nsignal_s = 90\n', "scheduler", "not shorter")):
        path = write_study(tmp_path, "bad", QUICK)
        path.write_text(path.read_text() + "[scheduler]\n" + table)
        with pytest.raises(ScenarioError, match=match) as e:
            sensitivity.load(path)
        assert e.value.where == where


# ---------------------------------------------------------------- on the cluster

@pytest.mark.timeout(240)
def test_a_study_through_one_array_equals_the_local_study(slurm_cluster, tmp_path, report):
    here = sensitivity.execute(write_study(tmp_path, "here", QUICK), tmp_path / "here", quiet=True)
    t0 = time.monotonic()
    there = sensitivity.execute(write_study(tmp_path, "there", QUICK, FAST + "throttle = 2\n"), tmp_path / "there")
    wall = time.monotonic() - t0
    records = _records(tmp_path / "there")
    report(f"slurm study: {there['runs']} samples, {len(records)} array(s) {[r['indices'] for r in records]}, "
          f"{wall:.1f} s wall")
    assert [r["indices"] for r in records] == [[0, 1, 2]], _logs(tmp_path / "there")
    assert "#SBATCH --array=0-2%2" in (tmp_path / "there" / "slurm" / "array-0.sh").read_text()
    assert not there["failed_or_missing"]
    for name in ("runs.csv", "indices.csv", "samples.csv"):
        assert (tmp_path / "there" / name).read_text() == (tmp_path / "here" / name).read_text(), name
    assert there["indices"] == here["indices"]
    assert sorted(p.name for p in (tmp_path / "there" / "runs").iterdir()) == sorted(   # the local layout
        [p.name for p in (tmp_path / "here" / "runs").iterdir()] + [f"{i:05d}.log" for i in range(3)])
    again = sensitivity.execute(tmp_path / "there.toml", tmp_path / "there", quiet=True)   # resumable: nothing new
    assert len(_records(tmp_path / "there")) == 1 and again["indices"] == there["indices"]


@pytest.mark.timeout(180)
def test_wait_false_submits_the_array_and_the_analysis_after_it(slurm_cluster, tmp_path, report):
    path = write_study(tmp_path, "later", QUICK, FAST + "wait = false\n")
    t0 = time.monotonic()
    summary = sensitivity.execute(path, tmp_path / "later", quiet=True)
    assert summary["submitted"] and summary["analysis_job"] and not (tmp_path / "later" / "runs.csv").exists()
    while not (tmp_path / "later" / "summary.json").exists():      # written by the analysis job
        assert time.monotonic() - t0 < 120, _logs(tmp_path / "later")
        time.sleep(0.2)
    report(f"wait = false: array {summary['submitted']}, analysis job {summary['analysis_job']}, "
          f"analysed {time.monotonic() - t0:.1f} s after the submission")
    assert "--analyse-only" in (tmp_path / "later" / "slurm" / "after-analysis.sh").read_text()
    assert json.loads((tmp_path / "later" / "summary.json").read_text())["failed_or_missing"] == []


@pytest.mark.timeout(240)
def test_an_element_cancelled_with_scancel_is_resubmitted_and_the_study_completes(slurm_cluster, tmp_path, report):
    import threading

    path = write_study(tmp_path, "cancel", QUICK[1:] + ["time.dt=0.1"], FAST)
    out, result = tmp_path / "cancel", {}
    follower = threading.Thread(target=lambda: result.update(sensitivity.execute(path, out, quiet=True)), daemon=True)
    t0 = time.monotonic()
    follower.start()
    while not (out / "runs" / "00001" / "run.json").exists():        # element 1 has started its run
        assert time.monotonic() - t0 < 120 and follower.is_alive(), _logs(out)
        time.sleep(0.05)
    job = _records(out)[0]["job"]
    slurm.cancel([f"{job}_1"])
    follower.join(200)
    wall = time.monotonic() - t0
    records = _records(out)
    report(f"cancelled {job}_1: arrays {[r['indices'] for r in records]}, {wall:.1f} s wall")
    assert result and not result["failed_or_missing"], _logs(out)
    assert [r["indices"] for r in records] == [[0, 1, 2], [1]], _logs(out)
    first = (out / "slurm" / "logs" / f"index-1.job-{job}.out").read_text()
    assert "(start)" in first and "exit status 0" not in first
    assert json.loads((out / "runs" / "00001" / "run.json").read_text())["status"] == "completed"


@pytest.mark.timeout(300)
def test_samples_stopped_by_the_wall_time_warning_resume_from_their_checkpoints(slurm_cluster, tmp_path, report):
    """What ``--signal=B:USR1@50`` sends 50 s before the wall time, sent with scancel once each
    sample has a checkpoint (with a one-minute limit Slurm's own warning comes 10-40 s after the
    start, and again in the resumed attempt: the real wall-time kill is tests/studies/test_slurm.py's;
    here the limit is 5 min): the samples checkpoint and exit 3, are resubmitted, resume, and the
    study equals the uninterrupted local one bit for bit."""
    import threading

    sets = ["time.dt=0.05", "time.end=80.0", "checkpoint.every_steps=100", "output.every=0", "output.plot=false",
            "solver.preset=direct"]
    path = write_study(tmp_path, "wall", sets, 'poll_s = 1\nretries = 1\ntime = "5"\nsignal_s = 50\n',
                       params=("E",))
    out, result = tmp_path / "wall", {}
    follower = threading.Thread(target=lambda: result.update(sensitivity.execute(path, out, quiet=True)), daemon=True)
    t0 = time.monotonic()
    follower.start()
    signalled = set()
    while len(signalled) < 2:
        assert time.monotonic() - t0 < 120 and follower.is_alive(), _logs(out)
        for i in {0, 1} - signalled:
            if list((out / "runs" / f"{i:05d}" / "checkpoints").glob("step-*")):
                slurm.cancel([f"{_records(out)[0]['job']}_{i}"], signal="USR1")
                signalled.add(i)
        time.sleep(0.1)
    follower.join(250)
    wall = time.monotonic() - t0
    records = _records(out)
    report(f"wall-time warning: arrays {[r['indices'] for r in records]}, {wall:.1f} s wall")
    assert "#SBATCH --signal=B:USR1@50" in (out / "slurm" / "array-0.sh").read_text()
    assert result and not result["failed_or_missing"], _logs(out)
    assert [r["indices"] for r in records] == [[0, 1], [0, 1]], _logs(out)
    for i in (0, 1):
        first = (out / "slurm" / "logs" / f"index-{i}.job-{records[0]['job']}.out").read_text()
        assert f"index {i}: exit status 3" in first, first
        assert "(resume)" in (out / "slurm" / "logs" / f"index-{i}.job-{records[1]['job']}.out").read_text()
        assert len(json.loads((out / "runs" / f"{i:05d}" / "run.json").read_text())["segments"]) == 2
    here = sensitivity.execute(write_study(tmp_path, "here", sets, params=("E",)), tmp_path / "here", quiet=True)
    assert (out / "runs.csv").read_text() == (tmp_path / "here" / "runs.csv").read_text()
    assert result["indices"] == here["indices"]


WAVE = one_cell_scenario("wave", 5.0, 100.0, "ldf_pct")


def _wave_calibration(tmp, name, extra=""):
    path = tmp / f"{name}.toml"
    path.write_text(f"""[calibration]\nname = "{name}"\nscenario = "wave.toml"\ndata = "data"\nsubjects = ["900"]
optimiser = "least_squares"\njobs = 0\ntolerance = 1e-4\nmax_iterations = 4\n
[parameters.a]\nkey = "phases.wave.a"\nminimum = 0.0\nmaximum = 1.0\ninitial = 0.66
[parameters.b]\nkey = "phases.wave.b"\nminimum = 0.0\nmaximum = 1.0\ninitial = 0.36
{extra}""")
    return path


@pytest.mark.timeout(300)
def test_a_calibration_through_slurm_arrays_gives_the_local_fit(slurm_cluster, tmp_path, monkeypatch, report):
    from poroframe.core.plugin import load_registry

    monkeypatch.setenv("PYTHONPATH", install(tmp_path / "site"))     # the elements load the wave phase
    (tmp_path / "wave.toml").write_text(WAVE)
    t = np.arange(0.0, 100.0 + 1e-9, 5.0)
    write_recordings(tmp_path / "data", t, 100 + 40 * np.sin(2 * np.pi * (1 + 4 * 0.7) * t / 100) + 30 * 0.3,
                     noise=0.0, copies=4, seed=1)
    registry = load_registry([wave_plugin()])
    here = calibration.execute(_wave_calibration(tmp_path, "here"), tmp_path / "here", registry=registry, quiet=True)
    t0 = time.monotonic()
    there = calibration.execute(_wave_calibration(tmp_path, "there", "[scheduler]\nkind = \"slurm\"\n" + FAST),
                                tmp_path / "there", registry=registry)
    wall = time.monotonic() - t0
    records = _records(tmp_path / "there")
    report(f"slurm calibration: {there['evaluations']} evaluations (here {here['evaluations']}) in "
           f"{len(records)} arrays {[r['indices'] for r in records]}, {wall:.1f} s wall")
    fit = {p["parameter"]: p["value"] for p in there["parameters"]}
    report(f"slurm calibration: fit {fit}, RMS {there['objective_rms_pct_points']:.3g} %-points; local fit "
           f"{ {p['parameter']: p['value'] for p in here['parameters']} }, RMS {here['objective_rms_pct_points']:.3g}")
    assert there["failed_evaluations"] == 0, _logs(tmp_path / "there")
    assert [p["value"] for p in there["parameters"]] == [p["value"] for p in here["parameters"]]
    assert there["objective_rms_pct_points"] == here["objective_rms_pct_points"]
    assert fit["a"] == pytest.approx(0.7, abs=1e-3) and fit["b"] == pytest.approx(0.3, abs=1e-3)
    assert len(records) >= 2 and max(len(r["indices"]) for r in records) == 3   # a point and its 2 FD points
    assert all(r["indices"] == list(range(r["indices"][0], r["indices"][0] + len(r["indices"]))) for r in records)
    with pytest.raises(ScenarioError, match="studies only") as e:       # each step needs the last one's results
        calibration.load(_wave_calibration(tmp_path, "later", "[scheduler]\nkind = \"slurm\"\nwait = false\n"),
                         registry)
    assert e.value.where == "scheduler.wait"
