"""Running a scenario: builds the problem, the time-stepping scheme and the observers, and runs
the time loop inside the results directory's lifecycle (see :mod:`poroframe.run.loop`)."""

from __future__ import annotations

import logging
import time as _time
from dataclasses import dataclass
from typing import Any
from pathlib import Path

from mpi4py import MPI

from poroframe.core.geometry import Geometry
from poroframe.core.model import Model, prepare
from poroframe.core.plugin import Registry
from poroframe.core.scenario import Scenario
from poroframe.errors import ScenarioError
from poroframe.fem import options, solvers
from poroframe.fem.problem import Problem
from poroframe.run import checkpoint, lifecycle, summary
from poroframe.run.checkpointing import CheckpointWriter
from poroframe.run.fields import FieldOutput
from poroframe.run.loop import TimeLoop
from poroframe.run.output import ResultsDirectory, alive, check_out_dir, read_info
from poroframe.run.probes import Accumulate, ProbeHistory, Relative, build_probes, check_regions, rate_probes
from poroframe.run.progress import Progress
from poroframe.run import schemes
from poroframe.run.signals import StopOnSignal, StopSignals
from poroframe.run.slices import Slices, check_planes
from poroframe.run.statistics import Statistics
from poroframe.run.stepping import StepControl, TimeStepper, must_points, onsets

__all__ = ["Accumulate", "Relative", "check", "check_petsc", "default_out", "petsc_options", "resume_run", "run"]

log = logging.getLogger("poroframe")


def petsc_options(scenario: Scenario, cells: int | None = None) -> dict:
    """PETSc options of the Newton solver on a mesh of ``cells`` cells: the scenario's preset,
    then raw pass-through."""
    return solvers.petsc_options(scenario.solver, scenario.petsc_options, cells)


def check_petsc(scenario: Scenario) -> None:
    """Refuse (exit 2) a raw ``[solver.petsc]`` option PETSc refuses or does not read."""
    for key, why in options.problems(solvers.petsc_options(scenario.solver), scenario.petsc_options):
        raise ScenarioError(scenario.blame(f"solver.petsc.{key}"), f"solver.petsc.{key}", why)


def check(scenario: Scenario, registry: Registry) -> Model:
    """Everything about a run that can be checked without its mesh (exit 2 on bad input):
    the model, the raw PETSc options, the summary figure's reference data; warns (stderr) of an
    absurd step count."""
    model = prepare(scenario, registry)
    check_petsc(scenario)
    summary.prepared_reference(scenario, registry)
    lifecycle.warn_of_step_count(scenario, MPI.COMM_WORLD)
    return model


def default_out(scenario: Scenario) -> Path:
    return Path("results") / scenario.metadata["name"]


def run(scenario: Scenario, registry: Registry, out: Path | None = None, comm: MPI.Comm = MPI.COMM_WORLD,
        quiet: bool = False, resume: checkpoint.Found | None = None,
        previous: dict | None = None, overwrite: bool = False) -> dict:
    """Run a validated scenario; write the results directory ``out``; return run.json's dict.

    ``out`` may be new or empty; an existing results directory is replaced only with
    ``overwrite`` (never one holding other files or a live run: see
    :func:`poroframe.run.output.check_out_dir`). With ``resume`` (a checkpoint of ``out``,
    whose run.json is ``previous``) the run continues from that checkpoint instead of starting
    afresh (see :func:`resume_run`).

    Everything is checked before the directory is written: the scenario, the PETSc options,
    the directory, then the mesh (empty probe regions, slice planes outside it).

    Raises ScenarioError/PluginError (bad input, nothing written), SolveError (the results
    directory then holds everything up to the failure, with status ``failed``) or RunStopped
    (a stop signal; status ``interrupted``, a checkpoint written if any is scheduled).
    """
    wall0 = _time.perf_counter()
    model = prepare(scenario, registry)
    check_petsc(scenario)
    reference = summary.prepared_reference(scenario, registry, resumed=resume is not None)
    out = Path(out) if out is not None else default_out(scenario)
    if resume is not None:
        checkpoint.check_compatible(resume, scenario, registry, model)
    else:
        check_out_dir(out, comm, overwrite)
    geometry, read_s = _geometry(scenario, registry, comm, resume)
    check_regions(geometry, scenario.probes, scenario.blame, comm)
    check_planes(geometry, scenario.slices, scenario.blame, comm)
    lifecycle.warn_if_absurd(scenario, model, geometry, comm, resume is not None)
    results = lifecycle.open_results(scenario, registry, out, comm, resume, previous, overwrite)
    previous_stats = resume.manifest["observers"]["statistics"]["statistics"] if resume is not None else None
    setting = _Setting(scenario, registry, model, out, comm, quiet, resume, results,
                       Statistics(results, comm, wall0, previous_stats), reference)
    with lifecycle.logging_into(out / "run.log", comm):
        parts, outcome = _Parts(), lifecycle.Outcome()
        try:
            with lifecycle.recorded(outcome), StopSignals() as signals:
                loop = _build(setting, parts, signals, geometry)
                if resume is None:
                    loop.start()
                else:
                    loop.resume(resume, read_s)
                loop.run()
        finally:
            _close(setting, parts, outcome)
    return results.info


@dataclass(frozen=True)
class _Setting:
    """What a run is built from."""

    scenario: Scenario
    registry: Registry
    model: Model
    out: Path
    comm: MPI.Comm
    quiet: bool
    resume: checkpoint.Found | None
    results: ResultsDirectory
    statistics: Statistics
    reference: Any = None      # the summary figure's reference band, prepared (run.summary)


@dataclass
class _Parts:
    """The pieces that need closing, as far as they were built."""

    problem: Problem | None = None
    fields: FieldOutput | None = None
    slices: Slices | None = None
    loop: TimeLoop | None = None


def _geometry(scenario: Scenario, registry: Registry, comm: MPI.Comm,
              resume: checkpoint.Found | None) -> tuple[Geometry, float]:
    """The mesh and tags: built, or read from the checkpoint resumed; and the seconds it took to read."""
    if resume is None:
        return registry.geometries[scenario.geometry.kind].build(comm, scenario.geometry.parameters), 0.0
    read0 = _time.perf_counter()
    geometry = checkpoint.read_geometry(resume, comm)
    return geometry, _time.perf_counter() - read0


def _log_start(s: _Setting) -> None:
    """The first lines of run.log: what runs on how many ranks (and from which checkpoint)."""
    if s.resume is None:
        log.info("scenario %s on %d rank(s)", s.scenario.source, s.comm.size)
        return
    m = s.resume.manifest
    log.info("resuming %s from %s (step %d, t = %.17g s) on %d rank(s)%s", s.scenario.source,
             s.resume.path, m["step"], m["time"], s.comm.size,
             "".join(f"; skipped {x}" for x in s.resume.skipped))


def _build(s: _Setting, parts: _Parts, signals: StopSignals, geometry: Geometry) -> TimeLoop:
    """The problem, the observers and the time loop on ``geometry`` (recorded in ``parts`` as
    they are built)."""
    model, comm, results = s.model, s.comm, s.results
    _log_start(s)
    n_cells = comm.allreduce(geometry.mesh.topology.index_map(geometry.mesh.topology.dim).size_local)
    parts.problem = problem = Problem(model, geometry, petsc_options(s.scenario, n_cells))
    n_dofs = problem.W.dofmap.index_map.size_global * problem.W.dofmap.index_map_bs
    n_vertices = geometry.mesh.topology.index_map(0).size_global
    results.info.update(cells=n_cells, vertices=n_vertices, dofs=n_dofs, solver_preset=problem.preset)
    if geometry.facts:        # what a generator reports (sizes used; none on resume)
        results.info["mesh"] = dict(geometry.facts)
    log.info("mesh: %d cells; %d unknowns; fields %s", n_cells, n_dofs, ", ".join(f.name for f in model.fields))
    probes = ProbeHistory(build_probes(problem, model), model.scenario.probes,
                          rate_probes(problem, model.scenario.probes), results, comm)
    parts.slices = Slices(problem, model, s.out / "slices")
    parts.fields = FieldOutput(problem, model, results.fields_dir, lifecycle.fields_suffix(results))
    tm = s.scenario.time
    stepper = TimeStepper(StepControl.from_time_table(tm), must_points(s.scenario), onsets(s.scenario))
    writer = CheckpointWriter(s.out, checkpoint.Schedule.from_table(s.scenario.checkpoint), problem, geometry,
                              _manifest(s), s.statistics, comm)
    observers = [probes, parts.fields, parts.slices, s.statistics, Progress(stepper, comm, s.quiet),
                 StopOnSignal(signals, comm, s.out, writer.before_stop), writer]
    scheme = schemes.build(problem, model)
    parts.loop = TimeLoop(problem, scheme, stepper, observers)
    return parts.loop


def _manifest(s: _Setting) -> dict:
    """The checkpoint.json entries that stay the same during the run."""
    return {"scenario": s.scenario.metadata["name"], "fingerprint": checkpoint.fingerprint(s.scenario.raw),
            "plugins": checkpoint.used_plugins(s.scenario, s.registry), "layout": checkpoint.layout(s.model),
            "poroframe": s.results.info["versions"]["poroframe"], "segment": len(s.results.info["segments"])}


def _close(s: _Setting, parts: _Parts, outcome: lifecycle.Outcome) -> None:
    """Close the field files, record the status and statistics, plot, free the solver."""
    if parts.fields is not None:
        parts.fields.close()
    s.statistics.finish(outcome.status, outcome.message, looped=parts.loop is not None)
    lifecycle.plot(s.scenario, s.out, s.comm, parts.slices,
                   lambda: summary.draw_for_run(s.scenario, s.model, s.registry, s.reference, s.out),
                   {p.name: summary.probe_unit(s.model, p) for p in s.scenario.probes})
    if parts.problem is not None:
        parts.problem.destroy()


def resume_run(out: Path, registry: Registry, comm: MPI.Comm = MPI.COMM_WORLD, overrides=(),
               scenario_file: Path | None = None, quiet: bool = False) -> dict:
    """Continue the run of the results directory ``out`` from its newest good checkpoint, on
    any number of ranks. ``overrides`` may change the [solver] and [checkpoint] tables only;
    ``scenario_file``, if given, must be the scenario the run was started with. A completed
    run is left as it is (its run.json is returned, status ``completed``)."""
    from poroframe.core import scenario as sc

    out = Path(out)
    previous, error = None, None
    if comm.rank == 0:
        try:
            previous = read_info(out)
            if (out / "sweep.json").exists():
                error = ScenarioError(str(out), "", "a sweep directory: resume one variant's directory")
            elif alive(previous):
                error = ScenarioError(str(out / "run.json"), "status", f"the run is still going (pid "
                                      f"{previous['pid']}); stop it before resuming")
        except ScenarioError as e:
            error = e
    previous, error = comm.bcast((previous, error), root=0)
    if error is not None:
        raise error
    if previous.get("status") == "completed":
        return previous
    for item in overrides:
        if item.split(".", 1)[0].strip() not in checkpoint.RESUMABLE_TABLES:
            raise ScenarioError(f"--set {item}", item.split("=", 1)[0].strip(), "on resume only keys of "
                                f"[{'], ['.join(checkpoint.RESUMABLE_TABLES)}] may change")
    scenario = sc.load(out / "scenario.toml", registry, list(overrides))
    if scenario_file is not None:
        given = sc.load(scenario_file, registry)
        if checkpoint.fingerprint(given.raw) != checkpoint.fingerprint(scenario.raw):
            raise ScenarioError(str(scenario_file), "", f"not the scenario the run in {out} was started "
                                f"with ({out / 'scenario.toml'})")
    found = checkpoint.find(out, comm)
    if found is None:
        raise ScenarioError(str(out), "", "no checkpoint to resume from (none was written: set a "
                            "[checkpoint] schedule); run it again from the start")
    return run(scenario, registry, out, comm, quiet, resume=found, previous=previous)
