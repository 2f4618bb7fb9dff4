"""The progress of a run: a line per accepted step into run.log, and on the terminal unless quiet —
one updating bar (tqdm) when standard output is a terminal, the same lines otherwise."""

from __future__ import annotations

import logging
import sys
import time as _time

from mpi4py import MPI

from poroframe.run.loop import Observer, Start, StepInfo
from poroframe.run.stepping import TimeStepper

log = logging.getLogger("poroframe")


def line(stepper: TimeStepper, t: float, dt: float, result, started: float,
         errors: tuple[float | None, float | None] = (None, None)) -> str:
    """Step count, time and Δt [s], Newton and Krylov iterations, scaled residual, wall time and
    the estimated time left [s] (``started``: the loop's start, perf_counter), and the step's error
    estimates where it has them (``errors``: the controlling one, the fields' next to a probe's)."""
    elapsed = _time.perf_counter() - started
    done = (t - stepper.c.start) / (stepper.c.end - stepper.c.start)
    eta = elapsed / done * (1 - done) if done > 0 else 0.0
    total = f"{'~' if stepper.c.adaptive else ''}{stepper.expected_steps}"
    return (f"step {stepper.step:5d}/{total}  t = {t:10.4g} s  dt = {dt:9.3g} s  newton {result.iterations:2d}  "
            f"krylov {result.linear_iterations:4d}  |F|/R = {result.residual_norm:9.3e}  "
            f"elapsed {elapsed:7.1f} s  ETA {eta:7.1f} s"
            + "".join(f"  {name} {e:.3g}" for name, e in zip(("error", "fields"), errors) if e is not None))


class Progress(Observer):
    """Logs :func:`line` after every accepted step. On rank 0 unless ``quiet``: prints it, or, when
    ``terminal`` (default: standard output is a terminal), keeps one bar of simulated time up to
    date (step, t, Δt, Newton iterations, elapsed and remaining wall time)."""

    name = "progress"

    def __init__(self, stepper: TimeStepper, comm: MPI.Comm, quiet: bool, terminal: bool | None = None,
                 stream=None):
        self._stepper, self._print = stepper, not quiet and comm.rank == 0
        self._stream = stream if stream is not None else sys.stdout
        self._terminal = self._stream.isatty() if terminal is None else terminal
        self._started = _time.perf_counter()
        self._bar = None

    def on_start(self, start: Start) -> None:
        self._started = _time.perf_counter()
        if self._print and self._terminal:
            from tqdm import tqdm

            c = self._stepper.c
            self._bar = tqdm(total=c.end - c.start, initial=start.t - c.start, file=self._stream, unit="s",
                             unit_scale=False, dynamic_ncols=True, leave=True, smoothing=0.1,
                             bar_format="{desc} {percentage:3.0f}%|{bar}| {postfix} "
                                        "[{elapsed}<{remaining}]")
            self._bar.set_description_str(f"t = {start.t:g} s", refresh=False)

    def on_accept(self, step: StepInfo) -> None:
        text = line(self._stepper, step.t, step.dt, step.result, self._started, (step.error, step.field_error))
        log.info(text)
        if self._bar is not None:
            total = f"{'~' if self._stepper.c.adaptive else ''}{self._stepper.expected_steps}"
            self._bar.set_description_str(f"t = {step.t:.4g} s", refresh=False)
            self._bar.set_postfix_str(f"step {step.step}/{total}, dt {step.dt:.3g} s, newton "
                                      f"{step.result.iterations}, krylov {step.result.linear_iterations}",
                                      refresh=False)
            self._bar.update(step.t - self._stepper.c.start - self._bar.n)
            if step.done:
                self.close()
        elif self._print:
            print(text, file=self._stream, flush=True)

    def on_failure(self) -> None:
        self.close()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
