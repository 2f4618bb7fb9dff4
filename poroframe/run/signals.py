"""Stop signals: SIGTERM/SIGUSR1 stop a run at the end of the current step, after a checkpoint."""

from __future__ import annotations

import signal
import threading
from pathlib import Path
from typing import Callable

from mpi4py import MPI

from poroframe.errors import RunStopped
from poroframe.run import checkpoint
from poroframe.run.loop import Observer, StepInfo


class StopSignals:
    """SIGTERM and SIGUSR1 (what batch systems send before a wall-time kill) ask the run to
    stop at the end of the current step, after a checkpoint."""

    SIGNALS = (signal.SIGTERM, signal.SIGUSR1)

    def __init__(self):
        self.received: int | None = None
        self._previous = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        self.received = signum

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def stop(self, comm) -> int:
        """The signal any rank received (0: none); collective."""
        return comm.allreduce(self.received or 0, op=MPI.MAX)


class StopOnSignal(Observer):
    """After each accepted step short of the end: if any rank received a stop signal, call
    ``before_stop(reason)`` (the checkpoint writer's) and raise RunStopped (collective)."""

    name = "signals"

    def __init__(self, signals: StopSignals, comm: MPI.Comm, out: Path, before_stop: Callable[[str], None]):
        self._signals, self._comm, self._out, self._before_stop = signals, comm, out, before_stop

    def on_accept(self, step: StepInfo) -> None:
        stop = self._signals.stop(self._comm)
        if not stop or step.done:
            return
        name = signal.Signals(stop).name
        self._before_stop(f"signal {name}")
        stopped = f"stopped by {name} after step {step.step} (t = {step.t:g} s)"
        written = any((self._out / checkpoint.DIRECTORY).glob("step-*")) if self._comm.rank == 0 else None
        if self._comm.bcast(written, root=0):
            raise RunStopped(f"{stopped}; continue with: poroframe run --resume {self._out}")
        raise RunStopped(f"{stopped}; no checkpoint was written (no [checkpoint] schedule): run it "
                         "again from the start")
