"""Field output: the requested fields and quantities written as VTX files at the output times."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import ufl

from poroframe import fem
from poroframe.core.model import Model
from poroframe.fem.problem import Problem
from poroframe.run.loop import Observer, Start, StepInfo


class Snapshots:
    """The scenario's snapshot times [s] (``[output] snapshots``) still ahead of the run."""

    def __init__(self, times: Sequence[float], t: float):
        self._times = list(times)
        self._next = sum(1 for s in self._times if s <= t + 1e-9 * max(1.0, abs(t)))

    def reached(self, t: float) -> bool:
        """Whether the step that ended at ``t`` [s] reached one or more of them."""
        hit = False
        while self._next < len(self._times) and t >= self._times[self._next] - 1e-9 * max(1.0, abs(t)):
            hit, self._next = True, self._next + 1
        return hit


class FieldOutput(Observer):
    """Copies/interpolates the requested fields into output functions and writes VTX files: at
    the start, every ``[output] every`` steps, at each snapshot time and at the end."""

    name = "fields"

    def __init__(self, problem: Problem, model: Model, directory: Path, suffix: str = ""):
        names = model.scenario.output_fields
        if names is None:
            names = [f.name for f in model.fields]
        self._copies, self._interpolators, functions = [], [], []
        field_names = {f.name for f in model.fields}
        for name in names:
            if name in field_names:
                V, dofs = problem.field_function(name)
                f = fem.function(V, name)
                self._copies.append((f, dofs))
            else:
                expr = problem.quantity(name)
                shape = ufl.shape(expr)
                V = fem.dg_output_space(problem.measures.mesh, shape)
                f = fem.function(V, name)
                self._interpolators.append(fem.Interpolator(f, expr))
            functions.append(f)
        self._problem = problem
        self._writer = fem.FieldWriter(problem.comm, directory, functions, suffix) if functions else None
        self._every, self._times = model.scenario.output["every"], model.scenario.snapshots
        self._snapshots = Snapshots(self._times, 0.0)

    def on_start(self, start: Start) -> None:
        self._snapshots = Snapshots(self._times, start.t)
        if start.resumed is None:
            self.write(start.t)

    def on_accept(self, step: StepInfo) -> None:
        snapshot = self._snapshots.reached(step.t)
        if (self._every and step.step % self._every == 0) or step.done or snapshot:
            self.write(step.t)

    def write(self, t: float) -> None:
        if self._writer is None:
            return
        w = self._problem.w
        for f, dofs in self._copies:
            f.x.array[:] = w.x.array[dofs]
            f.x.scatter_forward()
        for interpolate in self._interpolators:
            interpolate()
        self._writer.write(t)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
