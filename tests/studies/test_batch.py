"""poroframe.studies.batch: a point that is refused or fails is recorded, never raised; one that ended is
not run again; one killed half-way (no final status) is."""

import json

import pytest

from poroframe.errors import RunStopped
from poroframe.studies.batch import message_of, raise_if_interrupted, run_point, status_of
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


def test_a_stop_signal_to_the_caller_reaches_the_run_which_checkpoints(tmp_path):
    """USR1 to a process running a point as a subprocess (``poroframe sensitivity --only I``, a
    batch system's wall-time warning) is passed on: the run checkpoints and stops
    (``interrupted``), the caller lives on and reports it."""
    import signal
    import subprocess
    import sys
    import threading
    import time

    run_dir, result = tmp_path / "p", {}
    sets = ["time.dt=0.05", "time.end=80.0", "checkpoint.every_steps=100", "output.every=0", "output.plot=false"]
    caller = threading.Thread(target=lambda: result.update(status=run_point(SCENARIO, sets, run_dir)))
    previous = signal.getsignal(signal.SIGUSR1)
    caller.start()
    deadline = time.monotonic() + 60
    while not list((run_dir / "checkpoints").glob("step-*")):
        assert time.monotonic() < deadline and caller.is_alive(), "no checkpoint written"
        time.sleep(0.05)
    caller.join()                  # in a thread: no forwarding (signals are the main thread's)
    assert result["status"] == "completed" and signal.getsignal(signal.SIGUSR1) is previous
    script = ("import sys; from poroframe.studies.batch import run_point; "
              f"print(run_point({str(SCENARIO)!r}, {sets!r}, {str(tmp_path / 'q')!r}))")
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    while not list((tmp_path / "q" / "checkpoints").glob("step-*")):
        assert time.monotonic() < deadline + 60 and proc.poll() is None, "no checkpoint written"
        time.sleep(0.05)
    proc.send_signal(signal.SIGUSR1)               # to the caller only, not to the run
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0 and out.strip() == "interrupted", (proc.returncode, out)
    assert status_of(tmp_path / "q") == "interrupted"


@pytest.mark.mpi
def test_sigterm_to_the_caller_stops_a_two_rank_run_which_checkpoints(tmp_path):
    """SIGTERM to a process running a point on 2 ranks reaches the ranks as USR1: on SIGTERM
    mpirun kills the job after a short grace, and a rank whose step is longer (the quick mesh's,
    1-2 s) is killed mid-step, its run.json left ``running``. Here the run checkpoints and stops
    (``interrupted``) on USR1."""
    import signal
    import subprocess
    import sys
    import time

    phalanx = SCENARIOS / "phalanx_set1_draft.toml"
    sets = ["geometry.size_probe=2e-3", "geometry.size_inlet=4e-3", "geometry.size_far=6e-3", "time.end=115.0",
            "checkpoint.every_steps=2", "output.every=0", "output.plot=false", "output.fields=[]"]
    script = ("from poroframe.studies.batch import run_point; "
              f"print(run_point({str(phalanx)!r}, {sets!r}, {str(tmp_path / 'q')!r}, ranks=2))")
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list((tmp_path / "q" / "checkpoints").glob("step-*")):
        assert time.monotonic() < deadline and proc.poll() is None, "no checkpoint written"
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)               # to the caller only
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0 and out.strip() == "interrupted", (proc.returncode, out)
    assert status_of(tmp_path / "q") == "interrupted" and "stopped by SIGUSR1" in message_of(tmp_path / "q")


def test_an_interrupted_status_among_others_stops_the_study_naming_the_run():
    raise_if_interrupted(["completed", "failed", None], "evaluation e1", "run it again")   # none stopped
    with pytest.raises(RunStopped, match=r"^evaluation e1 stopped by a signal; run it again$"):
        raise_if_interrupted(["completed", "interrupted"], "evaluation e1", "run it again")
