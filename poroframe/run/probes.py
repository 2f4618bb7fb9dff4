"""Probes: the scenario's reductions (one table entry each), compiled once and evaluated after
every accepted step into ``probes.csv``, with their relative and accumulated forms."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np
import ufl
from mpi4py import MPI

from poroframe import fem
from poroframe.core.model import DOMAIN, Model
from poroframe.errors import PoroframeError, ScenarioError
from poroframe.fem.problem import Problem
from poroframe.run.loop import Observer, Start, StepInfo
from poroframe.run.output import ResultsDirectory

CURVE = "curve."          # a quantity ``curve.NAME``: the value of a scenario curve


def check_regions(geometry, probes, blame: Callable[[str], str], comm: MPI.Comm) -> None:
    """Refuse (exit 2) a probe whose region the mesh ``geometry`` lacks or holds no cell or
    facet of (collective; before the results directory exists)."""
    tdim = geometry.mesh.topology.dim
    for spec in probes:
        if spec.region == DOMAIN:
            continue
        where = f"probes.{spec.name}.region"
        region = geometry.regions.get(spec.region)
        if region is None:
            raise ScenarioError(blame(where), where, f"the mesh has no region {spec.region!r}; its regions: "
                                f"{', '.join([DOMAIN] + sorted(geometry.regions))}")
        tags = geometry.cell_tags if region.dim == tdim else geometry.facet_tags
        count = 0 if tags is None else len(tags.find(region.tag))
        if comm.allreduce(count) == 0:
            raise ScenarioError(blame(where), where, f"region {spec.region!r} (tag {region.tag}) of the mesh is "
                                "empty: the probe would reduce over nothing; choose a region with cells or facets")


# ----------------------------------------------------------------------------- compiled probes
@dataclass(frozen=True)
class Probe:
    """A reduction over a region; an average's numerator and denominator are each summed over
    ranks before the division (the denominator is reassembled: the mesh may move)."""

    name: str
    numerator: object
    denominator: object | None   # None: an integral, not an average

    def value(self, comm, t: float) -> float:
        total = fem.assemble_global(self.numerator, comm)
        return total if self.denominator is None else total / fem.assemble_global(self.denominator, comm)


@dataclass(frozen=True)
class CurveProbe:
    """The value of a scenario curve at t (e.g. the applied load)."""

    name: str
    curve: object

    def value(self, comm, t: float) -> float:
        return self.curve(t)


@dataclass(frozen=True)
class ExtremumProbe:
    """Minimum or maximum of a quantity over a volume region, taken over the vertices of each
    cell (the quantity interpolated cell-wise into discontinuous P1), reduced over ranks."""

    name: str
    interpolate: object
    dofs: np.ndarray
    minimum: bool

    def value(self, comm, t: float) -> float:
        self.interpolate()
        values = self.interpolate.target.x.array[self.dofs]
        local = (values.min() if self.minimum else values.max()) if len(values) else \
            (np.inf if self.minimum else -np.inf)
        return comm.allreduce(float(local), op=MPI.MIN if self.minimum else MPI.MAX)


# ----------------------------------------------------------------------------- the reductions
@dataclass(frozen=True)
class Target:
    """What a probe reduces: its quantity's UFL expression, whether its region is a volume (or
    the whole domain) rather than a boundary, and where to blame errors."""

    expr: object
    volume: bool
    where: str


def _target(problem: Problem, model: Model, spec) -> Target:
    expr = problem.quantity(spec.quantity)
    volume = spec.region == DOMAIN or model.regions[spec.region].dim == model.gdim
    return Target(expr, volume, f"[probes.{spec.name}]")


def _scalar(problem: Problem, model: Model, spec) -> Target:
    target = _target(problem, model, spec)
    if ufl.shape(target.expr) != ():
        raise PoroframeError(f"{target.where}: quantity {spec.quantity!r} is not a scalar")
    return target


def _curve(problem: Problem, model: Model, spec) -> CurveProbe:
    return CurveProbe(spec.name, model.scenario.curves[spec.quantity[len(CURVE):]])


def _normal(per_area: bool) -> Callable:
    """∫ q·n over a boundary region; divided by the region's area if ``per_area``."""

    def compile_probe(problem: Problem, model: Model, spec) -> Probe:
        target, m = _target(problem, model, spec), problem.measures
        if target.volume or ufl.shape(target.expr) != (model.gdim,):
            raise PoroframeError(f"{target.where}: {spec.reduce} needs a vector quantity on a boundary region")
        area = fem.compile_form(fem.constant(m.mesh, 1.0) * m.ds(spec.region)) if per_area else None
        return Probe(spec.name, fem.compile_form(ufl.dot(target.expr, m.n) * m.ds(spec.region)), area)

    return compile_probe


def _extremum(minimum: bool) -> Callable:
    """The smallest or largest value over a volume region (cell vertices, DG1)."""

    def compile_probe(problem: Problem, model: Model, spec) -> ExtremumProbe:
        target, m = _scalar(problem, model, spec), problem.measures
        if not target.volume:
            raise PoroframeError(f"{target.where}: {spec.reduce} is taken over a volume region or 'domain'")
        f = fem.function(fem.dg_output_space(m.mesh), spec.name)
        cells = None if spec.region == DOMAIN else problem.geometry.cell_tags.find(model.regions[spec.region].tag)
        return ExtremumProbe(spec.name, fem.Interpolator(f, target.expr), fem.cell_dofs(f.function_space, cells),
                             minimum)

    return compile_probe


def _over_region(average: bool) -> Callable:
    """∫ q over the region (at the output's quadrature, if it names one); divided by the
    region's measure if ``average``."""

    def compile_probe(problem: Problem, model: Model, spec) -> Probe:
        target, m = _scalar(problem, model, spec), problem.measures
        measure = m.dx_region(spec.region) if target.volume else m.ds(spec.region)
        output = problem.output(spec.quantity)
        metadata = output.quadrature if output is not None else None
        numerator = fem.compile_form(target.expr * (measure(metadata=metadata) if metadata else measure))
        denominator = None
        if average:
            denominator = fem.compile_form(fem.constant(m.mesh, 1.0) * measure)
            if fem.assemble_global(denominator, problem.comm) <= 0:
                raise PoroframeError(f"{target.where}: region {spec.region!r} has zero measure")
        return Probe(spec.name, numerator, denominator)

    return compile_probe


# reduction -> how a probe of it is compiled: (problem, model, probe spec) -> probe; "curve"
# stands for every quantity curve.NAME (whatever its reduce)
REDUCTIONS: Mapping[str, Callable] = {
    "average": _over_region(average=True),
    "integral": _over_region(average=False),
    "normal_flux": _normal(per_area=False),
    "normal_average": _normal(per_area=True),
    "minimum": _extremum(minimum=True),
    "maximum": _extremum(minimum=False),
    "curve": _curve,
}


def reduction(spec) -> str:
    """The :data:`REDUCTIONS` entry of a probe spec."""
    return "curve" if spec.quantity.startswith(CURVE) else spec.reduce


def build_probes(problem: Problem, model: Model) -> list:
    """Compiled probes of the scenario (see scenario.PROBE for the reductions)."""
    return [REDUCTIONS[reduction(spec)](problem, model, spec) for spec in model.scenario.probes]


def rate_probes(problem: Problem, specs) -> frozenset[int]:
    """Indices of the probes of rate outputs: evaluated before the step is accepted (they use
    the previous step's state)."""
    return frozenset(i for i, spec in enumerate(specs)
                     if (o := problem.output(spec.quantity)) is not None and o.rate)


# ----------------------------------------------------------------------------- derived values
class Relative:
    """Probes reported relative to their value at a reference time: 100·v(t)/v(t_ref) [%], with
    t_ref the first output time at or after ``relative_to_time``; blank (None) before it."""

    def __init__(self, specs):
        self._t_ref = [s.relative_to_time for s in specs]
        self._names = [s.name for s in specs]
        self._ref: list[float | None] = [None] * len(specs)

    def __call__(self, t: float, values: list[float]) -> list[float | None]:
        out = []
        for i, v in enumerate(values):
            t_ref = self._t_ref[i]
            if t_ref < 0:
                out.append(v)
                continue
            if self._ref[i] is None and t >= t_ref - 1e-9:
                if v == 0:
                    raise PoroframeError(f"[probes.{self._names[i]}]: value 0 at the reference time {t:g} s; "
                                         "cannot report it relative to that")
                self._ref[i] = v
            out.append(None if self._ref[i] is None else 100.0 * (v / self._ref[i]))
        return out

    def state(self) -> list[float | None]:
        return list(self._ref)

    def restore(self, refs) -> None:
        self._ref = list(refs)


class Accumulate:
    """Probes with ``accumulate = true`` report Σ Δt·value over the accepted steps [unit·s]
    (the rectangle rule at t_{n+1}, as backward Euler); 0 at the start."""

    def __init__(self, specs):
        self._on = [s.accumulate for s in specs]
        self._sum = [0.0] * len(specs)

    def __call__(self, dt: float, values: list[float]) -> list[float]:
        for i, on in enumerate(self._on):
            if on:
                self._sum[i] += dt * values[i]
        return [self._sum[i] if on else v for i, (on, v) in enumerate(zip(self._on, values))]

    def state(self) -> list[float]:
        return list(self._sum)

    def restore(self, sums) -> None:
        self._sum = [float(v) for v in sums]


# ----------------------------------------------------------------------------- the observer
class ProbeHistory(Observer):
    """Writes a row of probes.csv at the start and after every accepted step (time in s, then
    each probe in its quantity's unit; relative ones in %, accumulated ones in unit·s)."""

    name = "probes"

    def __init__(self, probes: list, specs, rates: frozenset[int], results: ResultsDirectory, comm: MPI.Comm):
        self._probes, self._rates, self._results, self._comm = probes, rates, results, comm
        self._relative, self._accumulate = Relative(specs), Accumulate(specs)
        self._before: dict[int, float] = {}

    def on_start(self, start: Start) -> None:
        names = [p.name for p in self._probes]
        if start.resumed is not None:
            self._results.open_probes(names, start.resumed.path / "probes.csv")
            return
        self._results.open_probes(names)
        self._results.probe_row(start.t, self._row(start.t, 0.0, [p.value(self._comm, start.t)
                                                                  for p in self._probes]))

    def before_accept(self, step: StepInfo) -> None:
        self._before = {i: self._probes[i].value(self._comm, step.t) for i in self._rates}

    def on_accept(self, step: StepInfo) -> None:
        values = [self._before[i] if i in self._before else p.value(self._comm, step.t)
                  for i, p in enumerate(self._probes)]
        self._results.probe_row(step.t, self._row(step.t, step.dt, values))

    def _row(self, t: float, dt: float, values: list[float]) -> list[float | None]:
        return self._relative(t, self._accumulate(dt, values))

    def state(self) -> dict:
        return {"relative": self._relative.state(), "accumulated": self._accumulate.state()}

    def restore(self, state: dict) -> None:
        self._relative.restore(state["relative"])
        self._accumulate.restore(state["accumulated"])
