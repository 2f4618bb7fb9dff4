"""The progress display: one updating bar on a terminal, one line per step otherwise."""

from __future__ import annotations

import io
from types import SimpleNamespace

from mpi4py import MPI

from poroframe.run.loop import Start, StepInfo
from poroframe.run.progress import Progress
from poroframe.run.stepping import StepControl, TimeStepper


def drive(terminal: bool, quiet: bool = False) -> str:
    stepper = TimeStepper(StepControl(0.0, 4.0, 1.0))
    stream = io.StringIO()
    progress = Progress(stepper, MPI.COMM_WORLD, quiet=quiet, terminal=terminal, stream=stream)
    progress.on_start(Start(0.0, 0, None, 0.0, dict))
    result = SimpleNamespace(iterations=2, linear_iterations=5, residual_norm=1e-9)
    while not stepper.done:
        t, dt = stepper.propose()
        stepper.accept(2)
        progress.on_accept(StepInfo(t, dt, stepper.step, result, None, 0, stepper.done))
    return stream.getvalue()


def test_a_terminal_gets_one_updating_bar():
    text = drive(terminal=True)
    assert "\r" in text and text.count("\n") <= 1          # redrawn in place, one line left
    final = text.rsplit("\r", 1)[-1]
    assert "100%" in final and "step 4/4" in final and "t = 4 s" in final and "newton 2" in final


def test_a_pipe_gets_a_line_per_step_and_quiet_gets_nothing():
    lines = drive(terminal=False).splitlines()
    assert len(lines) == 4 and lines[-1].startswith("step     4/4")
    assert drive(terminal=False, quiet=True) == drive(terminal=True, quiet=True) == ""


def test_a_line_shows_the_steps_error_estimates_where_it_has_them():
    from poroframe.run.progress import line
    stepper = TimeStepper(StepControl(0.0, 4.0, 1.0))
    result = SimpleNamespace(iterations=2, linear_iterations=5, residual_norm=1e-9)
    assert "error" not in line(stepper, 1.0, 1.0, result, 0.0)
    text = line(stepper, 1.0, 1.0, result, 0.0, (0.0125, 3.5e-4))
    assert text.endswith("  error 0.0125  fields 0.00035")
    assert line(stepper, 1.0, 1.0, result, 0.0, (0.0125, None)).endswith("  error 0.0125")
