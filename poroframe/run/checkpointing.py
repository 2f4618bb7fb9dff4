"""The checkpoint writer of a run: writes checkpoints on the ``[checkpoint]`` schedule, on a stop
signal and after a failed solve, each from the time loop's and its observers' states."""

from __future__ import annotations

import logging
import time as _time
from pathlib import Path
from typing import Any, Callable, Mapping

from mpi4py import MPI

from poroframe.core.geometry import Geometry
from poroframe.run import checkpoint
from poroframe.run.loop import Observer, Start, StepInfo
from poroframe.run.statistics import Statistics

log = logging.getLogger("poroframe")


class CheckpointWriter(Observer):
    """``manifest``: the checkpoint.json entries that do not change during the run (scenario,
    fingerprint, plugins, layout, versions, segment); each checkpoint adds the loop's state
    (time, step-size control, observers) and why it was written."""

    name = "checkpoints"

    def __init__(self, out: Path, schedule: checkpoint.Schedule, problem, geometry: Geometry,
                 manifest: Mapping[str, Any], statistics: Statistics, comm: MPI.Comm):
        self._out, self._schedule, self._problem, self._geometry = out, schedule, problem, geometry
        self._manifest, self._statistics, self._comm = dict(manifest), statistics, comm
        self._state: Callable[[], dict] | None = None

    def on_start(self, start: Start) -> None:
        self._state = start.state
        self._schedule.start(start.step, start.t, _time.perf_counter())

    def on_accept(self, step: StepInfo) -> None:
        s = self._schedule
        if not step.done and s.enabled and s.due(step.step, step.t, _time.perf_counter(), self._comm):
            self.write("schedule")

    def before_stop(self, why: str) -> None:
        """A stop signal ends the run after this step: write a checkpoint if the schedule asks."""
        if self._schedule.enabled and self._schedule.on_failure:
            self.write(why)

    def on_failure(self) -> None:
        s = self._schedule
        if s.enabled and s.on_failure and self._state is not None and \
                self._state()["stepper"]["step"] > s.last[0]:
            self.write("failed solve: the last accepted step")

    def write(self, why: str) -> None:
        """Write the checkpoint of the last accepted step (collective); a failed write is logged
        and the run goes on."""
        state = self._state()
        step, t = state["stepper"]["step"], state["time"]
        try:
            size, seconds = checkpoint.write(self._out, step, self._problem, self._geometry,
                                             dict(self._manifest, **state, reason=why), self._schedule.keep)
        except OSError as e:
            log.warning("%s; the run goes on (the previous checkpoints are kept)", e)
            return
        self._problem.solver.refresh()      # a resumed run starts without a kept factorisation
        self._schedule.start(step, t, _time.perf_counter())
        self._statistics.checkpoint_written(size, seconds)
        log.info("checkpoint %s: step %d, t = %g s, %.2f MB in %.2f s (%s)",
                 checkpoint.DIRECTORY, step, t, size, seconds, why)
