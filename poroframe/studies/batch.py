"""Independent runs of one scenario at many points (sensitivity samples, calibration evaluations), each a results directory whose ``run.json`` says whether it ended."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Sequence

from poroframe.core import scenario as sc
from poroframe.errors import PoroframeError

STOP_SIGNALS = (signal.SIGUSR1, signal.SIGTERM)   # what poroframe run checkpoints and stops on


def status_of(run_dir: Path) -> str | None:
    """``completed``, ``failed``, ``interrupted``… from ``run.json``; None if it never ended."""
    try:
        return json.loads((Path(run_dir) / "run.json").read_text())["status"]
    except (OSError, ValueError, KeyError):
        return None


def message_of(run_dir: Path) -> str:
    """The failure message in ``run.json`` ("" if none)."""
    try:
        info = json.loads((Path(run_dir) / "run.json").read_text())
    except (OSError, ValueError):
        return ""
    return str(info.get("message") or info.get("failure") or "")


def wall_of(run_dir: Path) -> float:
    """The run's own wall time [s] from ``run.json`` (0 if it never ended)."""
    try:
        return float(json.loads((Path(run_dir) / "run.json").read_text())["statistics"]["wall_time_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0.0


def run_point(scenario: Path, sets: Sequence[str], run_dir: Path, *, in_process: bool = False,
              ranks: int = 1, registry=None) -> str:
    """Run ``scenario`` with ``--set`` values ``sets`` into ``run_dir`` unless it already ended
    (completed or failed); its final status.

    A run killed half-way has no final status and is started again. The point runs as a
    ``poroframe run`` subprocess (``ranks`` MPI ranks) or, with ``in_process``, in this process
    (no start-up cost, one at a time). A point that fails (a failed solve, values the scenario
    refuses) is recorded as ``failed`` with the message, never raised: the caller decides what a
    failed point means for its estimator.
    """
    run_dir = Path(run_dir)
    status = status_of(run_dir)
    if status in ("completed", "failed"):
        return status
    if run_dir.exists():
        shutil.rmtree(run_dir)          # killed half-way: start it again
    if in_process:
        from poroframe.core.plugin import load_registry
        from poroframe.run import run

        registry = registry or load_registry()
        try:
            run(sc.load(scenario, registry, list(sets)), registry, run_dir, quiet=True)
        except PoroframeError as e:     # bad values for this point, or a failed solve: recorded
            record_failure(run_dir, str(e))
    else:
        cmd = [sys.executable, "-m", "poroframe.cli", "run", str(scenario), "--out", str(run_dir), "--quiet"]
        for s in sets:
            cmd += ["--set", s]
        if ranks > 1:
            cmd = ["mpirun", "-n", str(ranks), *cmd]
        log_path = run_dir.with_name(run_dir.name + ".log")
        log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(log_path, "w") as log:
            code = _run_forwarding_stop_signals(cmd, log)
        if code != 0:                   # refused before it started (exit 2), or killed
            record_failure(run_dir, log_path.read_text()[-2000:])
    return status_of(run_dir) or "failed"


def _run_forwarding_stop_signals(cmd: Sequence[str], log) -> int:
    """Run ``cmd`` (output to ``log``); its exit status. Called in the main thread, SIGUSR1 and
    SIGTERM received meanwhile (a batch system's wall-time warning) go on to it, so that the
    run checkpoints and exits 3 instead of this process dying with the signal."""
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in STOP_SIGNALS:
            previous[sig] = signal.signal(sig, lambda signum, frame: proc.send_signal(signum))
    try:
        return proc.wait()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def record_failure(run_dir: Path, message: str) -> None:
    """Mark a run that ended without a ``run.json`` (refused, killed) as ``failed`` with ``message``."""
    if status_of(run_dir) is None:
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "run.json").write_text(json.dumps({"status": "failed", "message": message}))
