"""Run statistics: the steps.csv history and the counts, times and memory of run.json."""

from __future__ import annotations

import resource
import time as _time

from mpi4py import MPI

from poroframe import fem
from poroframe.run.loop import Observer, Start, StepInfo
from poroframe.run.output import ResultsDirectory

STEPS_HEADER = ["time", "dt", "newton", "krylov", "factorisations", "error", "rejected", "wall_s"]


def initial() -> dict:
    """The statistics of a run that has not started (counts, seconds, MB)."""
    return {"steps": 0, "rejected_steps": 0, "newton_iterations": 0, "linear_iterations": 0,
            "factorisations": 0, "max_newton_per_step": 0, "checkpoints": 0,
            "checkpoint_write_s": 0.0, "checkpoint_mb": 0.0, "wall_time_before_s": 0.0}


def count(stats: dict, result) -> None:
    """Add a Newton solve's counts (accepted or not: they all cost time) to the run statistics."""
    stats["newton_iterations"] += result.iterations
    stats["linear_iterations"] += result.linear_iterations
    stats["factorisations"] += result.factorisations
    stats["max_newton_per_step"] = max(stats["max_newton_per_step"], result.iterations)


class Statistics(Observer):
    """Counts every Newton solve, writes a steps.csv row per accepted step (``wall_s``: loop
    wall time [s] over all segments), and the run statistics into run.json at the end.

    ``wall0`` is the run's start (perf_counter, s); ``previous`` the statistics of the
    checkpoint a resumed run continues from."""

    name = "statistics"

    def __init__(self, results: ResultsDirectory, comm: MPI.Comm, wall0: float, previous: dict | None = None):
        self.values = dict(initial(), **(previous or {}))
        self._results, self._comm, self._wall0 = results, comm, wall0
        self._rejected = self.values["rejected_steps"]
        self._segment = {"checkpoints": 0, "checkpoint_write_s": 0.0}   # this segment's only
        self._loop0, self._loop_offset = None, 0.0
        self._profile0: dict = {}

    def restore(self, state: dict) -> None:
        self._rejected = state["statistics"]["rejected_steps"]
        self._loop_offset = state["loop_wall_s"]
        self.values["wall_time_before_s"] = state["wall_s"]

    def on_start(self, start: Start) -> None:
        if start.resumed is not None:
            self.values["checkpoint_read_s"] = round(start.read_s, 3)
        self._results.open_log("steps", STEPS_HEADER, start.resumed.path / "steps.csv" if start.resumed else None)
        fem.start_profiling()
        self._profile0 = fem.profile()          # PETSc's log is per process: count this run only
        self._loop0 = _time.perf_counter()

    def on_reject(self, step: StepInfo) -> None:
        if step.result is not None:
            count(self.values, step.result)
        self._rejected = step.rejected

    def on_accept(self, step: StepInfo) -> None:
        count(self.values, step.result)
        self._rejected = step.rejected
        self.values["steps"] = step.step
        r = step.result
        self._results.log_row("steps", [step.t, step.dt, r.iterations, r.linear_iterations, r.factorisations,
                                        "" if step.error is None else step.error, step.rejected,
                                        self._loop_offset + _time.perf_counter() - self._loop0])

    def state(self) -> dict:
        now = _time.perf_counter()
        return {"statistics": dict(self.values, rejected_steps=self._rejected),
                "wall_s": self.values["wall_time_before_s"] + now - self._wall0,
                "loop_wall_s": self._loop_offset + now - self._loop0}

    def checkpoint_written(self, size_mb: float, seconds: float) -> None:
        for d in (self.values, self._segment):
            d["checkpoints"] += 1
            d["checkpoint_write_s"] += seconds
        self.values["checkpoint_mb"] = round(size_mb, 3)

    def finish(self, status: str, message: str, looped: bool) -> None:
        """Record the final statistics and status in run.json (collective); ``looped``: whether
        the time loop was built (then the solver profile and the checkpoint overhead too)."""
        stats = self.values
        stats["wall_time_s"] = round(_time.perf_counter() - self._wall0, 3)
        if looped:
            stats["rejected_steps"] = self._rejected
            stats["profile_s"] = {k: round(self._comm.allreduce(v - self._profile0.get(k, 0.0), op=MPI.MAX), 3)
                                  for k, v in fem.profile().items()}
            stats["checkpoint_write_s"] = round(stats["checkpoint_write_s"], 3)
            if self._segment["checkpoints"]:
                stats["checkpoint_overhead_pct"] = round(
                    100 * self._segment["checkpoint_write_s"] / stats["wall_time_s"], 2)
        stats["peak_memory_mb"] = round(self._comm.allreduce(
            resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, op=MPI.SUM), 1)
        self._results.finish(status, message, statistics=stats)
