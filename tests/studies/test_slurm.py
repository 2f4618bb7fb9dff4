"""The Slurm back end (poroframe.studies.slurm): the rendered batch script, and job arrays on a
real one-node cluster (tests/slurm_cluster.py; skipped, with the daemon's reason, where Slurm
cannot start): states read, an scancel'd element resubmitted, a wall-time stop resumed, and
poroframe runs through the array equal to local runs."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from poroframe.errors import ScenarioError
from poroframe.studies import slurm
from tests.helpers import SCENARIOS
from tests.slurm_cluster import slurm_cluster  # noqa: F401  (the fixture)

FAST = dict(poll_s=1.0, retries=2, signal_s=0, time="5")


# ---------------------------------------------------------------- the script (no daemons)

def test_script_has_the_sbatch_lines_and_is_valid_bash(tmp_path):
    options = slurm.SlurmOptions(job_name="phalanx", throttle=8, ntasks=2, cpus_per_task=1, time="02:00:00",
                                 partition="compute", account="skin", sbatch=("--mem-per-cpu=2G", "--qos=long"),
                                 signal_s=600)
    element = slurm.Element(command="poroframe run s.toml --out runs/{index:05d}",
                            resume="poroframe run --resume runs/{index:05d}", results="runs/{index:05d}",
                            workdir="/scratch/study", python="/usr/bin/python3")
    text = slurm.render_script(element, options, range(57), tmp_path / "logs")
    sbatch = [line for line in text.splitlines() if line.startswith("#SBATCH")]
    assert sbatch == ["#SBATCH --job-name=phalanx", "#SBATCH --chdir=/scratch/study", "#SBATCH --array=0-56%8",
                      "#SBATCH --ntasks=2", "#SBATCH --cpus-per-task=1", "#SBATCH --time=02:00:00",
                      "#SBATCH --partition=compute", "#SBATCH --account=skin", "#SBATCH --signal=B:USR1@600",
                      f"#SBATCH --output={tmp_path}/logs/index-%a.job-%A.out",
                      "#SBATCH --mem-per-cpu=2G", "#SBATCH --qos=long"]
    assert "export index_05d=$(printf '%05d' \"$index\")" in text
    assert "poroframe run --resume runs/${index_05d} &" in text
    assert "poroframe run s.toml --out runs/${index_05d} &" in text
    script = tmp_path / "array.sh"
    script.write_text(text)
    assert subprocess.run(["bash", "-n", str(script)], capture_output=True).returncode == 0
    plain = slurm.render_script(slurm.Element("echo {index}"), slurm.SlurmOptions(signal_s=0), [3, 1, 2, 7],
                                tmp_path)
    assert "#SBATCH --array=1-3,7" in plain and "--signal" not in plain and "resumable" not in plain
    odd = slurm.render_script(slurm.Element("run {index}", resume="resume", results='/a b/$x"/{index:03d}'),
                              slurm.SlurmOptions(), [0], tmp_path)
    assert 'results="/a b/\\$x\\"/${index_03d}"' in odd          # a path, quoted for bash
    with pytest.raises(ValueError, match="white space"):
        slurm.render_script(slurm.Element("x", workdir="/a b"), slurm.SlurmOptions(), [0], tmp_path)


def test_array_spec_time_and_verdicts():
    assert slurm.array_spec([5, 1, 2, 3, 9, 10, 12], 4) == "1-3,5,9-10,12%4"
    assert slurm.array_spec([0]) == "0"
    with pytest.raises(ValueError):
        slurm.array_spec([])
    assert [slurm.time_seconds(t) for t in ("5", "02:30", "1:00:00", "1-0", "1-02:03", "1-02:03:04")] == \
        [300, 150, 3600, 86400, 93780, 93784]
    with pytest.raises(ValueError):
        slurm.SlurmOptions(time="5", signal_s=300)          # USR1 after the wall time
    cases = {("PENDING", 0): "active", ("RUNNING", 0): "active", ("COMPLETED", 0): "done",
             ("FAILED", 3): "retry", ("FAILED", 1): "failed", ("FAILED", 2): "failed", ("FAILED", 138): "retry",
             ("TIMEOUT", 0): "retry", ("CANCELLED", 0): "retry", ("NODE_FAIL", 0): "retry",
             ("PREEMPTED", 0): "retry", ("OUT_OF_MEMORY", 0): "failed"}
    assert {case: slurm.verdict(*case) for case in cases} == cases


def test_options_from_a_study_table():
    table = {"scheduler": "slurm", "throttle": 4, "ranks": 2, "time": "00:30:00", "partition": "short",
             "sbatch": ["--mem=4G"], "retries": 1}
    options = slurm.SlurmOptions.from_table(table, "study.toml")
    assert (options.throttle, options.ntasks, options.time, options.sbatch, options.retries) == \
        (4, 2, "00:30:00", ("--mem=4G",), 1)
    for bad, where in (({"ranks": "2"}, "scheduler.ranks"), ({"walltime": "1"}, "scheduler.walltime"),
                       ({"time": "1", "signal_s": 120}, "scheduler"), ({"sbatch": [1]}, "scheduler.sbatch")):
        with pytest.raises(ScenarioError) as e:
            slurm.SlurmOptions.from_table(bad, "study.toml")
        assert e.value.where == where


def test_a_failing_command_names_itself_and_its_error():
    with pytest.raises(slurm.SlurmError, match=r"bash -c 'echo oops >&2; exit 4': exit status 4: oops"):
        slurm.call(["bash", "-c", "echo oops >&2; exit 4"])
    with pytest.raises(slurm.SlurmError, match="no answer in 1 s"):
        slurm.call(["sleep", "5"], timeout=1)


def _fake_tools(directory: Path, **outputs: tuple[int, str]) -> str:
    """Scripts named after Slurm's tools that print ``outputs[tool]`` (on stderr for a non-zero
    status) and exit with its status; the PATH with them first."""
    directory.mkdir()
    for tool, (code, text) in outputs.items():
        err = " >&2" if code else ""
        (directory / tool).write_text(f"#!/bin/sh\ncat{err} <<'EOF'\n{text}\nEOF\nexit {code}\n")
        (directory / tool).chmod(0o755)
    return f"{directory}:{os.environ['PATH']}"


def test_states_of_ended_elements_from_sacct_or_else_scontrol(tmp_path, monkeypatch):
    """What squeue no longer lists comes from sacct; without accounting, from scontrol."""
    gone = (1, "slurm_load_jobs error: Invalid job id specified")
    sacct = (0, "7_0|COMPLETED|0:0\n7_1|CANCELLED by 1000|0:15\n7_2|FAILED|3:0\n7_3|OUT_OF_MEMORY|0:125\n"
                "7.batch|COMPLETED|0:0")
    monkeypatch.setenv("PATH", _fake_tools(tmp_path / "a", squeue=gone, sacct=sacct))
    states = slurm.query({"7": [0, 1, 2, 3, 4]})
    assert {i: (s.job, s.state, s.exit_code, s.signal, s.verdict) for i, s in states.items()} == {
        0: ("7_0", "COMPLETED", 0, 0, "done"), 1: ("7_1", "CANCELLED", 0, 15, "retry"),
        2: ("7_2", "FAILED", 3, 0, "retry"), 3: ("7_3", "OUT_OF_MEMORY", 0, 125, "failed"),
        4: ("7_4", "UNKNOWN", 0, 0, "retry")}                   # known to no tool: run it again
    scontrol = (0, "JobId=9 ArrayJobId=8 ArrayTaskId=1 JobState=TIMEOUT Reason=TimeLimit ExitCode=0:15\n"
                   "JobId=8 ArrayJobId=8 ArrayTaskId=0 JobState=COMPLETED Reason=None ExitCode=0:0")
    monkeypatch.setenv("PATH", _fake_tools(tmp_path / "b", squeue=(0, ""), scontrol=scontrol,
                                           sacct=(1, "Slurm accounting storage is disabled")))
    assert {i: (s.state, s.verdict) for i, s in slurm.query({"8": [0, 1]}).items()} == {
        0: ("COMPLETED", "done"), 1: ("TIMEOUT", "retry")}


# ---------------------------------------------------------------- on the cluster

def _logs(study: Path) -> str:
    """Every element's output, for failure messages."""
    return "\n".join(f"--- {p.name}\n{p.read_text()}" for p in sorted((study / "slurm" / "logs").glob("*")))


def _first_job(study: Path, timeout_s: float = 10.0) -> str:
    """The job id of the first submission recorded in ``study`` (waits for the record)."""
    record, deadline = study / "slurm" / "submissions.json", time.monotonic() + timeout_s
    while not record.exists():
        assert time.monotonic() < deadline, "no submission recorded"
        time.sleep(0.1)
    return json.loads(record.read_text())[0]["job"]


def _element_script(path: Path, body: str) -> Path:
    path.write_text("#!/bin/bash\nset -u\ni=$1\nmode=${2:-start}\n" + body)
    return path


@pytest.mark.timeout(180)
def test_an_array_completes_and_its_states_are_read(slurm_cluster, tmp_path):
    script = _element_script(tmp_path / "element.sh", 'echo "hello $i" > "out-$i.txt"\n[ "$i" != 3 ] || exit 2\n')
    element = slurm.Element(command=f"bash {script} {{index}}", workdir=str(tmp_path))
    states = slurm.run_array(tmp_path, element, range(4), slurm.SlurmOptions(throttle=2, **FAST))
    assert {i: (s.state, s.exit_code, s.verdict) for i, s in states.items()} == {
        0: ("COMPLETED", 0, "done"), 1: ("COMPLETED", 0, "done"), 2: ("COMPLETED", 0, "done"),
        3: ("FAILED", 2, "failed")}                        # exit 2 (bad input): final, not resubmitted
    assert [(tmp_path / f"out-{i}.txt").read_text() for i in range(4)] == [f"hello {i}\n" for i in range(4)]
    records = json.loads((tmp_path / "slurm" / "submissions.json").read_text())
    assert len(records) == 1 and records[0]["indices"] == [0, 1, 2, 3]
    job = records[0]["job"]
    assert sorted(p.name for p in (tmp_path / "slurm" / "logs").iterdir()) == \
        [f"index-{i}.job-{job}.out" for i in range(4)]
    assert "exit status 2" in (tmp_path / "slurm" / "logs" / f"index-3.job-{job}.out").read_text()


@pytest.mark.timeout(120)
def test_a_job_after_the_array_runs_once_every_element_ended(slurm_cluster, tmp_path):
    element = slurm.Element(command="bash -c 'sleep 2; [ {index} != 1 ] || exit 1; touch out-{index}'",
                            workdir=str(tmp_path))
    options = slurm.SlurmOptions(**FAST)
    job = slurm.submit_array(tmp_path, element, [0, 1, 2], options)
    after = slurm.submit_after(tmp_path, f"cd {tmp_path} && ls out-* > analysed.txt", [job], options)
    states = slurm.wait({job: [0, 1, 2]}, poll_s=1.0, timeout_s=90)
    assert {i: s.verdict for i, s in states.items()} == {0: "done", 1: "failed", 2: "done"}
    deadline = time.monotonic() + 60
    while not (tmp_path / "analysed.txt").exists():
        assert time.monotonic() < deadline, _logs(tmp_path)
        time.sleep(0.5)
    assert (tmp_path / "analysed.txt").read_text().split() == ["out-0", "out-2"]   # afterany: after a failure too
    script = (tmp_path / "slurm" / "after-analysis.sh").read_text()
    assert "#SBATCH --output=" in script and (tmp_path / "slurm" / "logs" / f"analysis-{after}.out").exists()


@pytest.mark.timeout(120)
def test_a_new_follower_follows_a_running_submission_instead_of_submitting_it_twice(slurm_cluster, tmp_path):
    element = slurm.Element(command="bash -c 'sleep 3; echo run >> out-{index}'", workdir=str(tmp_path))
    options = slurm.SlurmOptions(**FAST)
    first = slurm.submit_array(tmp_path, element, [0, 1], options)      # a follower that went away
    states = slurm.run_array(tmp_path, element, [0, 1, 2], options, timeout_s=90)
    assert {i: s.verdict for i, s in states.items()} == {0: "done", 1: "done", 2: "done"}, _logs(tmp_path)
    records = json.loads((tmp_path / "slurm" / "submissions.json").read_text())
    assert [(r["job"], r["indices"]) for r in records][0] == (first, [0, 1])
    assert [r["indices"] for r in records] == [[0, 1], [2]]
    assert [(tmp_path / f"out-{i}").read_text() for i in range(3)] == ["run\n"] * 3


@pytest.mark.timeout(180)
def test_a_cancelled_element_is_resubmitted_and_completes(slurm_cluster, tmp_path):
    script = _element_script(tmp_path / "element.sh", (
        'if [ "$i" = 1 ] && [ ! -e seen-1 ]; then touch seen-1; sleep 120; fi\n'
        'echo "attempt done" >> "done-$i.txt"\n'))
    element = slurm.Element(command=f"bash {script} {{index}}", workdir=str(tmp_path))
    result = {}
    follower = threading.Thread(target=lambda: result.update(
        slurm.run_array(tmp_path, element, range(3), slurm.SlurmOptions(**FAST), timeout_s=150)), daemon=True)
    follower.start()
    deadline = time.monotonic() + 60
    while not (tmp_path / "seen-1").exists():
        assert time.monotonic() < deadline and follower.is_alive(), "element 1 never started"
        time.sleep(0.2)
    job = _first_job(tmp_path)
    slurm.cancel([f"{job}_1"])
    follower.join(170)
    assert {i: s.verdict for i, s in result.items()} == {0: "done", 1: "done", 2: "done"}, _logs(tmp_path)
    records = json.loads((tmp_path / "slurm" / "submissions.json").read_text())
    assert [r["indices"] for r in records] == [[0, 1, 2], [1]]
    assert [(tmp_path / f"done-{i}.txt").read_text() for i in range(3)] == ["attempt done\n"] * 3
    first = (tmp_path / "slurm" / "logs" / f"index-1.job-{job}.out").read_text()
    assert "(start)" in first and "attempt done" not in first


@pytest.mark.timeout(240)
def test_elements_past_their_wall_time_resume_from_checkpoints(slurm_cluster, tmp_path):
    """--time=1 (minute), USR1 50 s before: element 0 checkpoints on USR1 and exits 3 (as
    ``poroframe run`` does); element 1 ignores the signal and is killed (TIMEOUT) with a
    checkpoint written earlier and status still ``running``. Both resume in their next attempt."""
    script = _element_script(tmp_path / "element.sh", (
        'dir="runs/$i"\n'
        'if [ "$mode" = resume ]; then\n'
        '  echo "resumed" > "$dir/resumed"; echo \'{"status": "completed"}\' > "$dir/run.json"; exit 0\n'
        'fi\n'
        'mkdir -p "$dir/checkpoints/step-00000001"\n'
        'echo \'{"status": "running"}\' > "$dir/run.json"\n'
        'if [ "$i" = 0 ]; then\n'
        '  trap \'echo "{\\"status\\": \\"interrupted\\"}" > "$dir/run.json"; date +%s > "$dir/usr1"; exit 3\' USR1\n'
        'else\n'
        '  trap "" USR1\n'
        'fi\n'
        'date +%s > "$dir/started"\n'
        'sleep 300 & wait\n'))
    element = slurm.Element(command=f"bash {script} {{index}}", resume=f"bash {script} {{index}} resume",
                            results="runs/{index}", workdir=str(tmp_path))
    options = slurm.SlurmOptions(time="1", signal_s=50, poll_s=2.0, retries=1)
    assert "#SBATCH --signal=B:USR1@50" in slurm.render_script(element, options, [0, 1], tmp_path)
    attempts = []
    states = slurm.run_array(tmp_path, element, [0, 1], options, timeout_s=200, on_poll=lambda s: attempts.append(
        {i: (e.state, e.exit_code, e.verdict) for i, e in s.items()}))
    assert {i: s.verdict for i, s in states.items()} == {0: "done", 1: "done"}, _logs(tmp_path)
    first = [a for a in attempts if all(s[2] != "active" for s in a.values())][0]   # the first array's end
    assert first[0] == ("FAILED", 3, "retry") and first[1][::2] == ("TIMEOUT", "retry")
    for i in (0, 1):
        assert (tmp_path / "runs" / str(i) / "resumed").read_text() == "resumed\n"
    assert (tmp_path / "runs" / "0" / "usr1").exists()
    records = json.loads((tmp_path / "slurm" / "submissions.json").read_text())
    assert [r["indices"] for r in records] == [[0, 1], [0, 1]]
    for i in (0, 1):
        log = (tmp_path / "slurm" / "logs" / f"index-{i}.job-{records[1]['job']}.out").read_text()
        assert "(resume)" in log


@pytest.mark.timeout(420)
def test_poroframe_runs_through_the_array_equal_local_runs(slurm_cluster, tmp_path):
    """Two elements, each a ``poroframe run`` of the Terzaghi column with its own Δt: their
    probes equal those of the same command run here, to the last digit."""
    scenario = SCENARIOS / "terzaghi_column.toml"
    for i, dt in enumerate(("0.5", "1.0")):
        (tmp_path / f"dt-{i}").write_text(dt)
    run = (f"{shlex.quote(sys.executable)} -m poroframe.cli run {scenario} --quiet --set time.end=20 "
           f"--set time.dt=$(cat dt-{{index}})")
    element = slurm.Element(command=f"{run} --out array/{{index}}", workdir=str(tmp_path))
    states = slurm.run_array(tmp_path, element, [0, 1], slurm.SlurmOptions(**dict(FAST, time="10")), timeout_s=360)
    assert {i: s.verdict for i, s in states.items()} == {0: "done", 1: "done"}, _logs(tmp_path)
    for i in (0, 1):
        command = run.replace("{index}", str(i)) + f" --out local/{i}"
        done = subprocess.run(command, shell=True, cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        local = (tmp_path / "local" / str(i) / "probes.csv").read_text()
        assert (tmp_path / "array" / str(i) / "probes.csv").read_text() == local
        assert json.loads((tmp_path / "array" / str(i) / "run.json").read_text())["status"] == "completed"
    assert len((tmp_path / "local" / "0" / "probes.csv").read_text().splitlines()) > \
        len((tmp_path / "local" / "1" / "probes.csv").read_text().splitlines())


@pytest.mark.timeout(300)
def test_poroframe_runs_stopped_by_usr1_resume_in_their_next_attempt(slurm_cluster, tmp_path):
    """USR1 to the elements' batch scripts (what ``--signal=B:USR1@…`` sends before the wall
    time; here with scancel, once each run has a checkpoint) reaches ``poroframe run``, which
    checkpoints and exits 3 — element 0 runs it directly, element 1 inside a wrapper that ignores
    USR1 and exits 0 regardless (the script reads the run's status instead). Both are resubmitted,
    continued with ``--resume``, and their probes equal the uninterrupted run's bit for bit
    (``direct``: the ``chord`` default refactorises at the signal's checkpoint, which changes the
    probes within the Newton tolerance, docs/checkpoints.md)."""
    import numpy as np

    from tests.helpers import read_probes

    python = shlex.quote(sys.executable)
    run = (f"{python} -m poroframe.cli run {SCENARIOS / 'terzaghi_column.toml'} --quiet --set time.dt=0.05 "
           "--set checkpoint.every_steps=100 --set output.every=0 --set output.plot=false --set solver.preset=direct")
    wrapper = _element_script(tmp_path / "wrapper.sh", (
        'shift\nif [ "$i" = 0 ]; then exec "$@"; fi\n'
        'trap "" USR1\n"$@"\necho "wrapper: the run exited $?"\nexit 0\n'))
    element = slurm.Element(command=f"bash {wrapper} {{index}} {run} --out array/{{index}}",
                            resume=f"{python} -m poroframe.cli run --resume array/{{index}}",
                            results="array/{index}", workdir=str(tmp_path))
    options = slurm.SlurmOptions(**dict(FAST, time="10", signal_s=60))
    result = {}
    follower = threading.Thread(target=lambda: result.update(
        slurm.run_array(tmp_path, element, [0, 1], options, timeout_s=240)), daemon=True)
    follower.start()
    job, signalled, deadline = None, set(), time.monotonic() + 150
    while len(signalled) < 2:
        assert time.monotonic() < deadline and follower.is_alive(), "no checkpoints written: " + _logs(tmp_path)
        for i in {0, 1} - signalled:
            if list((tmp_path / "array" / str(i) / "checkpoints").glob("step-*")):
                job = job or _first_job(tmp_path)
                slurm.cancel([f"{job}_{i}"], signal="USR1")
                signalled.add(i)
        time.sleep(0.2)
    follower.join(250)
    assert {i: s.verdict for i, s in result.items()} == {0: "done", 1: "done"}, _logs(tmp_path)
    records = json.loads((tmp_path / "slurm" / "submissions.json").read_text())
    assert [r["indices"] for r in records] == [[0, 1], [0, 1]], _logs(tmp_path)
    logs = tmp_path / "slurm" / "logs"
    first = [(logs / f"index-{i}.job-{job}.out").read_text() for i in (0, 1)]
    assert "(start)" in first[0] and "index 0: exit status 3" in first[0], first[0]
    assert "wrapper: the run exited 3" in first[1] and "did not finish" in first[1], first[1]
    assert "index 1: exit status 3" in first[1], first[1]
    done = subprocess.run(f"{run} --out local", shell=True, cwd=tmp_path, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    local = read_probes(tmp_path / "local")
    for i in (0, 1):
        assert "(resume)" in (logs / f"index-{i}.job-{records[1]['job']}.out").read_text()
        info = json.loads((tmp_path / "array" / str(i) / "run.json").read_text())
        assert info["status"] == "completed" and len(info["segments"]) == 2
        resumed = read_probes(tmp_path / "array" / str(i))
        assert resumed.keys() == local.keys()
        for name in local:
            assert np.array_equal(resumed[name], local[name]), (i, name)     # bit for bit
