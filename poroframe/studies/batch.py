"""Independent runs of one scenario at many points (sensitivity samples, calibration evaluations), each a results directory whose ``run.json`` says whether it ended."""

from __future__ import annotations

import contextlib
import json
import shutil
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Sequence

from poroframe.core import scenario as sc
from poroframe.errors import PoroframeError, RunStopped

STOP_SIGNALS = (signal.SIGUSR1, signal.SIGTERM)   # what poroframe run checkpoints and stops on
UNENDED = (None, "running")     # run.json's status of a run that has not ended (or was killed)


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


def raise_if_interrupted(statuses: Sequence[str | None], what: str, again: str) -> None:
    """Raise :class:`RunStopped` ("``what`` stopped by a signal; ``again``") if any of ``statuses``
    (:func:`run_point`'s) is ``interrupted``: a run a signal stopped is no result, and the study
    that needs it stops too, to be run again."""
    if "interrupted" in statuses:
        raise RunStopped(f"{what} stopped by a signal; {again}")


def run_point(scenario: Path, sets: Sequence[str], run_dir: Path, *, in_process: bool = False,
              ranks: int = 1, registry=None) -> str:
    """Run ``scenario`` with ``--set`` values ``sets`` into ``run_dir`` unless it already ended
    (completed or failed); its final status.

    A run killed half-way has no final status and is started again. The point runs as a
    ``poroframe run`` subprocess (``ranks`` MPI ranks) or, with ``in_process``, in this process
    (no start-up cost, one at a time). A point that fails (a failed solve, values the scenario
    refuses) is recorded as ``failed`` with the message, never raised: the caller decides what a
    failed point means for its estimator. A run stopped by a signal (this process's, passed on:
    :func:`stop_signals_forwarded`) returns ``interrupted`` and is started again next time; a
    point asked to start after this process received one raises :class:`RunStopped`.
    """
    run_dir = Path(run_dir)
    status = status_of(run_dir)
    if status in ("completed", "failed"):
        return status
    if _CHILDREN.received is not None:
        raise RunStopped(f"{run_dir}: not started: this process received "
                         f"{signal.Signals(_CHILDREN.received).name}")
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
        with open(log_path, "w") as log, stop_signals_forwarded() as children:   # stop signals go on to it
            code = children.reap(children.start(cmd, log))
            signalled = children.received is not None
        if code != 0 and status_of(run_dir) in UNENDED and signalled:
            return "interrupted"        # the signal came before the run could catch it: run again
        if code != 0:                   # refused before it started (exit 2), or killed
            record_failure(run_dir, log_path.read_text()[-2000:])
    return status_of(run_dir) or "failed"


class _Children:
    """The runs this process has started and not yet reaped, and the stop signal it received.

    Runs are started from the pool threads of a study; signals reach only the main thread. The
    main thread's handler (installed by :func:`stop_signals_forwarded`) records the signal and
    passes it on to every live run as SIGUSR1 (``mpirun`` passes USR1 to every rank; on SIGTERM it
    kills the job), so each checkpoints and exits 3; a run asked to start after it is refused
    (:class:`RunStopped`), so the pool drains instead of starting new points.
    """

    def __init__(self):
        self.lock = threading.RLock()   # re-entrant: the handler may interrupt the main thread holding it
        self.live: set[subprocess.Popen] = set()
        self.received: int | None = None
        self.depth = 0                  # nesting of stop_signals_forwarded()
        self.previous: dict = {}

    def handle(self, signum, frame) -> None:
        self.received = signum          # first: a run starting meanwhile is refused or signalled
        with self.lock:
            for proc in list(self.live):
                if proc.poll() is None:  # as USR1: mpirun passes it to every rank, SIGTERM kills the job
                    proc.send_signal(signal.SIGUSR1)

    def start(self, cmd: Sequence[str], log) -> subprocess.Popen:
        with self.lock:
            if self.received is not None:
                raise RunStopped(f"{' '.join(cmd)}: not started: this process received "
                                 f"{signal.Signals(self.received).name}")
            proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
            self.live.add(proc)
            return proc

    def reap(self, proc: subprocess.Popen) -> int:
        try:
            return proc.wait()
        finally:
            with self.lock:
                self.live.discard(proc)


_CHILDREN = _Children()


@contextlib.contextmanager
def stop_signals_forwarded(enabled: bool = True):
    """While inside (entered in the main thread): SIGUSR1 and SIGTERM (a batch system's wall-time
    warning, ``kill``) go on to every run started by :func:`run_point` from any thread, and no
    new one starts; nested uses share the outermost's handlers. Outside the main thread, or not
    ``enabled`` (points run on Slurm: a signal ends the waiting process, the jobs run on), it does
    nothing (signals are the main thread's)."""
    if not enabled or threading.current_thread() is not threading.main_thread():
        yield _CHILDREN
        return
    c = _CHILDREN
    if c.depth == 0:
        c.received = None
        c.previous = {sig: signal.signal(sig, c.handle) for sig in STOP_SIGNALS}
    c.depth += 1
    try:
        yield c
    finally:
        c.depth -= 1
        if c.depth == 0:
            for sig, handler in c.previous.items():
                signal.signal(sig, handler)
            c.previous, c.received = {}, None


def record_failure(run_dir: Path, message: str) -> None:
    """Mark a run that ended without a final status (refused before its ``run.json``, killed) as
    ``failed`` with ``message``."""
    if status_of(run_dir) in UNENDED:
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "run.json").write_text(json.dumps({"status": "failed", "message": message}))
