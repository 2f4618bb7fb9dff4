"""Checkpoints and ``poroframe run --resume``: real kills (SIGKILL of every rank), resumption on
the same and on another number of ranks, corrupted and truncated checkpoints, refusals, stop
signals, failed solves, and the JIT cache under concurrent and killed compilations."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tests.helpers import ROOT, SCENARIOS, read_probes, run_and_signal, run_cli

SCENARIO = SCENARIOS / "column_monophasic.toml"
# 80 steps of 0.5 s (20 at rest, the load ramp, then creep); a checkpoint every 10 steps
SETS = ["--set", "time.end=40", "--set", "checkpoint.every_steps=10", "--set", "output.every=20",
        "--set", "output.plot=false"]
KILL_AFTER = 45     # steps: past the checkpoint of step 40


def start(out, *extra):
    return ["run", SCENARIO, "--out", out, "--quiet", *SETS, *extra]


def info(out):
    return json.loads((out / "run.json").read_text())


def assert_probes_equal(a, b, rtol):
    assert list(a) == list(b)
    assert len(a["time"]) == len(b["time"]) == 81
    for name in a:
        scale = max(np.nanmax(np.abs(a[name])), 1e-300)
        np.testing.assert_allclose(b[name], a[name], rtol=rtol, atol=rtol * scale, err_msg=name)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The same runs, not interrupted: {ranks: results directory}."""
    runs = {}
    for ranks in (1, 2):
        out = tmp_path_factory.mktemp("uninterrupted") / f"r{ranks}"
        r = run_cli(start(out), ranks=ranks)
        assert r.returncode == 0, r.stderr[-3000:]
        runs[ranks] = out
    return runs


def killed(tmp_path, ranks=1, name="run"):
    out = tmp_path / name
    rc, err = run_and_signal(start(out), out, KILL_AFTER, ranks=ranks)
    assert rc != 0, "the run finished before it was killed"
    assert info(out)["status"] == "running"         # killed: never marked as finished
    names = sorted(p.name for p in (out / "checkpoints").glob("step-*"))
    assert names[-2:] == ["step-00000030", "step-00000040"]   # keep = 2
    return out


def resume(out, ranks=1, *extra):
    return run_cli(["run", "--resume", out, "--quiet", *extra], ranks=ranks)


@pytest.mark.parametrize("ranks", [1, pytest.param(2, marks=pytest.mark.mpi)])
def test_kill_and_resume_on_the_same_ranks(tmp_path, uninterrupted, ranks):
    out = killed(tmp_path, ranks)
    r = resume(out, ranks)
    assert r.returncode == 0, r.stderr[-3000:]
    done = info(out)
    assert done["status"] == "completed"
    assert [s["from_step"] for s in done["segments"]] == [0, 40]
    assert done["statistics"]["steps"] == 80
    assert_probes_equal(read_probes(uninterrupted[ranks]), read_probes(out), rtol=1e-10)
    # the same Newton path, step for step
    columns = lambda d: [row.split(",")[:5] for row in (d / "steps.csv").read_text().splitlines()]
    assert columns(out) == columns(uninterrupted[ranks])
    assert (out / "fields" / "u.bp").is_dir() and (out / "fields" / "u.part2.bp").is_dir()


@pytest.mark.mpi
@pytest.mark.parametrize("ranks", [(2, 1), (1, 2)], ids=["2to1", "1to2"])
def test_kill_and_resume_on_another_number_of_ranks(tmp_path, uninterrupted, ranks):
    out = killed(tmp_path, ranks[0])
    r = resume(out, ranks[1])
    assert r.returncode == 0, r.stderr[-3000:]
    assert [s["ranks"] for s in info(out)["segments"]] == list(ranks)
    assert_probes_equal(read_probes(uninterrupted[ranks[1]]), read_probes(out), rtol=1e-8)


@pytest.mark.parametrize("damage", ["truncate", "flip", "manifest"])
def test_a_damaged_checkpoint_falls_back_to_the_previous_good_one(tmp_path, uninterrupted, damage):
    out = killed(tmp_path)
    newest = out / "checkpoints" / "step-00000040"
    data = newest / "state.bp" / "data.0"
    if damage == "truncate":
        data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    elif damage == "flip":
        raw = bytearray(data.read_bytes())
        raw[len(raw) // 2] ^= 0xFF
        data.write_bytes(bytes(raw))
    else:
        (newest / "checkpoint.json").write_text((newest / "checkpoint.json").read_text()[:100])
    # a write cut off by the kill (on a slow machine the kill can land in step 50's own write)
    (out / "checkpoints" / ".partial-00000050").mkdir(exist_ok=True)
    r = resume(out)
    assert r.returncode == 0, r.stderr[-3000:]
    segment = info(out)["segments"][-1]
    assert segment["from_step"] == 30
    why = {"truncate": "truncated", "flip": "checksum", "manifest": "unreadable"}[damage]
    assert why in segment["skipped_checkpoints"][0]
    assert_probes_equal(read_probes(uninterrupted[1]), read_probes(out), rtol=1e-10)


def test_kills_landing_in_checkpoint_writes_never_lose_the_last_good_one(tmp_path):
    """A checkpoint after every step (writing one takes about as long as a step here), killed
    at several points: each time some checkpoint is good and the resumed run is exact."""
    every = ["--set", "checkpoint.every_steps=1"]
    reference = tmp_path / "reference"
    assert run_cli(start(reference, *every)).returncode == 0
    partial_seen = False
    for after in (23, 31, 38, 52):
        out = tmp_path / f"killed{after}"
        rc, _ = run_and_signal(start(out, *every), out, after)
        assert rc != 0
        partial_seen |= any((out / "checkpoints").glob(".partial-*"))
        r = resume(out)
        assert r.returncode == 0, r.stderr[-3000:]
        assert_probes_equal(read_probes(reference), read_probes(out), rtol=1e-10)
    print("a kill landed inside a checkpoint write:", partial_seen)


def test_no_good_checkpoint_is_refused_naming_each(tmp_path):
    out = killed(tmp_path)
    for step in ("30", "40"):
        (out / "checkpoints" / f"step-000000{step}" / "steps.csv").write_text("x")
    r = resume(out)
    assert r.returncode == 2
    assert "no good checkpoint" in r.stderr and "step-00000030" in r.stderr and "step-00000040" in r.stderr


def test_resume_of_a_completed_run_does_nothing(tmp_path, uninterrupted):
    out = tmp_path / "done"
    shutil.copytree(uninterrupted[1], out)
    before = (out / "run.json").read_bytes(), (out / "probes.csv").read_bytes()
    r = resume(out)
    assert r.returncode == 0 and "completed run; nothing to resume" in r.stdout
    assert ((out / "run.json").read_bytes(), (out / "probes.csv").read_bytes()) == before


def test_resume_refuses_another_scenario_or_plugin_version(tmp_path, uninterrupted):
    out = killed(tmp_path)
    scenario = (out / "scenario.toml").read_text()
    # the scenario file of the run was edited: physics changed
    (out / "scenario.toml").write_text(scenario.replace("stabilisation = 10.0", "stabilisation = 12.0"))
    r = resume(out)
    assert r.returncode == 2 and "different scenario" in r.stderr, r.stderr
    (out / "scenario.toml").write_text(scenario)
    # only [solver] and [checkpoint] may change on resume
    r = resume(out, 1, "--set", "time.dt=0.25")
    assert r.returncode == 2 and "[time.dt]" in r.stderr and "only keys of [solver], [checkpoint]" in r.stderr
    # a scenario file given with --resume must be the run's own
    r = run_cli(["run", SCENARIOS / "terzaghi_column.toml", "--resume", out, "--quiet"])
    assert r.returncode == 2 and "not the scenario the run" in r.stderr
    # a plugin of the scenario had another version when the checkpoint was written
    for path in (out / "checkpoints").glob("step-*/checkpoint.json"):
        m = json.loads(path.read_text())
        m["plugins"] = {k: v + ".old" for k, v in m["plugins"].items()}
        path.write_text(json.dumps(m))
    r = resume(out)
    assert r.returncode == 2 and "other plugin versions" in r.stderr and ".old then" in r.stderr
    assert info(out)["status"] == "running"        # nothing was changed by the refusals


def test_resume_without_checkpoints_or_results_is_refused(tmp_path):
    out = tmp_path / "none"
    rc, _ = run_and_signal(["run", SCENARIO, "--out", out, "--quiet", *SETS[:2]], out, 10)
    assert rc != 0
    r = resume(out)
    assert r.returncode == 2 and "no checkpoint to resume from" in r.stderr
    r = resume(tmp_path / "absent")
    assert r.returncode == 2 and "run.json" in r.stderr


def test_sigterm_stops_after_a_checkpoint_and_resumes(tmp_path, uninterrupted):
    out = tmp_path / "term"
    rc, err = run_and_signal(start(out), out, 25, sig=signal.SIGTERM)
    assert rc == 3, err[-2000:]
    stopped = info(out)
    assert stopped["status"] == "interrupted" and "--resume" in stopped["message"]
    step = stopped["statistics"]["steps"]
    newest = sorted((out / "checkpoints").glob("step-*"))[-1]
    assert newest.name == f"step-{step:08d}"
    assert json.loads((newest / "checkpoint.json").read_text())["reason"] == "signal SIGTERM"
    r = resume(out)
    assert r.returncode == 0, r.stderr[-3000:]
    # the extra checkpoint restarted the kept factorisation: equal within the Newton tolerance
    assert_probes_equal(read_probes(uninterrupted[1]), read_probes(out), rtol=1e-6)


def test_a_failed_solve_leaves_a_checkpoint_to_resume_with_other_solver_settings(tmp_path):
    direct = ["--set", "solver.preset=direct", "--set", "checkpoint.every_steps=1000"]
    reference = tmp_path / "reference"
    assert run_cli(start(reference, *direct)).returncode == 0
    out = tmp_path / "failed"
    r = run_cli(start(out, *direct, "--set", "solver.max_iterations=2"))
    assert r.returncode == 1 and "Newton did not converge" in r.stderr
    assert info(out)["status"] == "failed"
    newest = sorted((out / "checkpoints").glob("step-*"))[-1]
    m = json.loads((newest / "checkpoint.json").read_text())
    assert m["reason"].startswith("failed solve") and m["step"] == 20    # the last step at rest
    r = resume(out, 1, "--set", "solver.max_iterations=30")
    assert r.returncode == 0, r.stderr[-3000:]
    assert info(out)["segments"][-1]["overrides"] == ["solver.max_iterations"]
    assert_probes_equal(read_probes(reference), read_probes(out), rtol=1e-10)


def test_jit_cache_with_concurrent_and_killed_compilations(tmp_path):
    """Two runs compiling into one empty cache at once both succeed; a compilation killed
    half-way (a .c file without its .c.cached marker) does not stall later runs."""
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache"), PYTHONUNBUFFERED="1")
    cmd = lambda out: [sys.executable, "-m", "poroframe.cli", *map(str, start(out))]
    procs = [subprocess.Popen(cmd(tmp_path / f"c{i}"), cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for i in range(2)]
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-3000:]
    assert_probes_equal(read_probes(tmp_path / "c0"), read_probes(tmp_path / "c1"), rtol=0)
    cache = tmp_path / "cache" / "fenics"
    markers = sorted(cache.glob("*.c.cached"))
    assert len(markers) >= 3
    now = time.time()
    for i, marker in enumerate(markers[:3]):    # as if killed while compiling these modules:
        marker.unlink()                         # two by a lock holder that died (its record is
        for so in cache.glob(marker.name[: -len(".c.cached")] + "*.so"):   # left in the lock),
            so.unlink()                         # one by any process, over an hour ago
        stamp = now - 2 * 3600.0 if i == 2 else now
        for f in cache.glob(marker.name[: -len(".c.cached")] + ".*"):
            os.utime(f, (stamp, stamp))
    (cache / "poroframe.lock").write_text(json.dumps({"pid": 1, "host": "dead", "started": now - 1.0}))
    p = subprocess.run(cmd(tmp_path / "c2"), cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    assert (cache / "poroframe.lock").read_text() == ""    # its holders finished


# ----------------------------------------------------------------------------- units
def test_schedule_is_due_by_steps_simulated_time_or_wall_time():
    from mpi4py import MPI

    from poroframe.run.checkpoint import Schedule

    comm = MPI.COMM_SELF
    assert not Schedule().enabled
    s = Schedule(every_steps=10)
    s.start(40, 20.0, 0.0)
    assert not s.due(49, 24.5, 1e6, comm) and s.due(50, 25.0, 0.0, comm)
    s = Schedule(every_time=5.0)
    s.start(0, 10.0, 0.0)
    assert not s.due(9, 14.5, 0.0, comm) and s.due(10, 15.0 - 1e-12, 0.0, comm)
    s = Schedule(every_wall=60.0)
    s.start(0, 0.0, 100.0)
    assert not s.due(1000, 1e3, 159.0, comm) and s.due(1, 0.0, 160.0, comm)


def test_fingerprint_ignores_only_how_a_run_is_solved_and_saved():
    from poroframe.run.checkpoint import fingerprint

    raw = {"metadata": {"name": "a"}, "time": {"dt": 1.0}, "solver": {"rtol": 1e-8}}
    assert fingerprint(raw) == fingerprint(dict(raw, solver={"rtol": 1e-6}, checkpoint={"keep": 5}))
    assert fingerprint(raw) != fingerprint(dict(raw, time={"dt": 0.5}))


def test_a_checkpoint_is_good_only_if_every_file_matches(tmp_path):
    import hashlib

    from poroframe.run.checkpoint import FORMAT, problem_with

    d = tmp_path / "step-00000001"
    (d / "state.bp").mkdir(parents=True)
    data = d / "state.bp" / "data.0"
    data.write_bytes(b"0123456789")
    assert "no checkpoint.json" in problem_with(d)
    (d / "checkpoint.json").write_text("{")
    assert "unreadable" in problem_with(d)
    entry = [10, hashlib.sha256(b"0123456789").hexdigest()]
    manifest = lambda **kw: json.dumps(dict({"format": FORMAT, "files": {"state.bp/data.0": entry}}, **kw))
    (d / "checkpoint.json").write_text(manifest())
    assert problem_with(d) is None
    (d / "checkpoint.json").write_text(manifest(format=FORMAT + 1))
    assert "format" in problem_with(d)
    (d / "checkpoint.json").write_text(manifest())
    data.write_bytes(b"01234")
    assert "truncated" in problem_with(d)
    data.write_bytes(b"0123456780")
    assert "checksum" in problem_with(d)
    data.unlink()
    assert "missing" in problem_with(d)


def test_internal_variables_named_like_time_stamps_resume(tmp_path):
    """The oxygen scene's internal variable ``hypoxia_time`` survives a checkpoint (adios4dolfinx
    finds stored functions by splitting their names at ``_time``: before the names were escaped,
    every resume of the main job failed with a KeyError)."""
    sets = ["--set", "time.end=12", "--set", "checkpoint.every_steps=5", "--set", "checkpoint.keep=1000",
            "--set", "output.fields=[]",
            "--set", "output.plot=false", "--set", "output.slices={}"]
    full, part = tmp_path / "full", tmp_path / "part"
    assert run_cli(["run", SCENARIOS / "oxygen_phalanx.toml", "--out", full, "--quiet", *sets]).returncode == 0
    shutil.copytree(full, part)
    meta = info(part)
    meta["status"] = "interrupted"
    (part / "run.json").write_text(json.dumps(meta))
    later = [d for d in (part / "checkpoints").iterdir() if d.name != "step-00000005"]
    assert later                                      # the resume from step 5 has steps to redo
    for d in later:
        shutil.rmtree(d)
    p = run_cli(["run", "--resume", part, "--quiet"])
    assert p.returncode == 0, p.stderr
    assert "from step 5" in p.stdout
    a, b = read_probes(full), read_probes(part)
    for name in a:
        np.testing.assert_allclose(b[name], a[name], rtol=1e-10, atol=1e-10 * max(np.nanmax(np.abs(a[name])), 1e-300),
                                   err_msg=name)
