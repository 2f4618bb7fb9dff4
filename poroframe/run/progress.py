"""The progress line of each accepted step: into run.log, and onto the terminal unless quiet."""

from __future__ import annotations

import logging
import time as _time

from mpi4py import MPI

from poroframe.run.loop import Observer, Start, StepInfo
from poroframe.run.stepping import TimeStepper

log = logging.getLogger("poroframe")


def line(stepper: TimeStepper, t: float, dt: float, result, started: float) -> str:
    """Step count, time and Δt [s], Newton and Krylov iterations, scaled residual, wall time and
    the estimated time left [s] (``started``: the loop's start, perf_counter)."""
    elapsed = _time.perf_counter() - started
    done = (t - stepper.c.start) / (stepper.c.end - stepper.c.start)
    eta = elapsed / done * (1 - done) if done > 0 else 0.0
    total = f"{'~' if stepper.c.adaptive else ''}{stepper.expected_steps}"
    return (f"step {stepper.step:5d}/{total}  t = {t:10.4g} s  dt = {dt:9.3g} s  newton {result.iterations:2d}  "
            f"krylov {result.linear_iterations:4d}  |F|/R = {result.residual_norm:9.3e}  "
            f"elapsed {elapsed:7.1f} s  ETA {eta:7.1f} s")


class Progress(Observer):
    """Logs :func:`line` after every accepted step; prints it on rank 0 unless ``quiet``."""

    name = "progress"

    def __init__(self, stepper: TimeStepper, comm: MPI.Comm, quiet: bool):
        self._stepper, self._print = stepper, not quiet and comm.rank == 0
        self._started = _time.perf_counter()

    def on_start(self, start: Start) -> None:
        self._started = _time.perf_counter()

    def on_accept(self, step: StepInfo) -> None:
        text = line(self._stepper, step.t, step.dt, step.result, self._started)
        log.info(text)
        if self._print:
            print(text, flush=True)
