"""The results directory's lifecycle around a run: opening it (fresh, or a resumed segment),
logging into run.log, recording how the run ended, and the plots at the end."""

from __future__ import annotations

import logging
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from mpi4py import MPI

from poroframe.core.plugin import Registry
from poroframe.core.scenario import Scenario, dumps
from poroframe.environment import versions
from poroframe.errors import RunStopped, SolveError
from poroframe.run import checkpoint
from poroframe.run.output import ResultsDirectory, plot_probes

log = logging.getLogger("poroframe")


# a run beyond these is most likely a unit slip (Δt in ms for s, ...): warned of, not refused
MANY_STEPS = 100_000
MANY_BYTES = 20e9


def step_count(scenario: Scenario) -> int:
    """The number of time steps a fixed Δt takes (for an adaptive one, its first Δt's)."""
    tm = scenario.time
    return int(-(-(tm["end"] - tm["start"]) // tm["dt"]))


def warn_of_step_count(scenario: Scenario, comm: MPI.Comm) -> None:
    """Warn (stderr, rank 0) of a step count no scene of this size needs."""
    steps = step_count(scenario)
    if steps > MANY_STEPS and comm.rank == 0:
        tm = scenario.time
        print(f"poroframe: warning: [time] dt = {tm['dt']:g} s over {tm['end'] - tm['start']:g} s is about "
              f"{steps:.3g} steps{' (at the first Δt; adaptive)' if tm['adaptive'] else ''}; "
              "check the units of time.dt and time.end", file=sys.stderr, flush=True)


def field_bytes(scenario: Scenario, model, nodes: int) -> float:
    """An estimate of the field output [bytes]: writes × output components × mesh nodes × 8."""
    every = scenario.output["every"]
    writes = 1 + (step_count(scenario) // every if every else 0) + len(scenario.snapshots)
    fields = {f.name: f for f in model.fields}
    names = scenario.output_fields if scenario.output_fields is not None else tuple(fields)
    components = sum(model.gdim if fields.get(n) is not None and fields[n].shape == "vector" else 1
                     for n in names)
    return 8.0 * writes * components * nodes


def warn_if_absurd(scenario: Scenario, model, geometry, comm: MPI.Comm, resumed: bool = False) -> None:
    """Before a run starts: warn (stderr, rank 0) of a step count or a field output no scene
    needs (the estimate printed); a warning, never a refusal."""
    warn_of_step_count(scenario, comm)
    nodes = comm.allreduce(geometry.mesh.geometry.index_map().size_local)
    size = field_bytes(scenario, model, nodes)
    if size > MANY_BYTES and comm.rank == 0 and not resumed:
        print(f"poroframe: warning: the field output is about {size / 1e9:.3g} GB ({nodes} nodes, "
              f"[output] every = {scenario.output['every']} of about {step_count(scenario):.3g} steps); "
              "raise output.every or narrow output.fields", file=sys.stderr, flush=True)


def open_results(scenario: Scenario, registry: Registry, out: Path, comm: MPI.Comm,
                 resume: checkpoint.Found | None = None, previous: dict | None = None,
                 overwrite: bool = False) -> ResultsDirectory:
    """The results directory ``out``, new (an existing one replaced only with ``overwrite``);
    or with ``resume`` (a checkpoint of ``out``, whose run.json is ``previous``) continued in a
    new segment."""
    info = {"scenario": scenario.metadata["name"], "source": scenario.source,
            "versions": versions(), "plugins": dict(registry.plugins)}
    segment = None
    if resume is not None:
        m = resume.manifest
        segment = {"from_step": m["step"], "from_time": m["time"], "checkpoint": resume.path.name,
                   "skipped_checkpoints": list(resume.skipped), "overrides": list(scenario.overridden),
                   "fields_suffix": f".part{len(previous.get('segments', [])) + 1}"}
    return ResultsDirectory(out, comm, info, dumps(scenario.raw), resume=segment, previous=previous,
                            overwrite=overwrite)


def fields_suffix(results: ResultsDirectory) -> str:
    """The suffix of this segment's field files ('' for the first)."""
    return results.info["segments"][-1].get("fields_suffix", "")


@contextmanager
def logging_into(path: Path, comm: MPI.Comm):
    """The poroframe log appended to ``path`` (run.log) by rank 0, for the ``with`` block."""
    if comm.rank == 0:
        handler = logging.FileHandler(path, encoding="utf-8")   # appends on resume
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        log.setLevel(logging.INFO)
    else:
        handler = logging.NullHandler()   # logs from rank 0 only (no last-resort stderr per rank)
    log.addHandler(handler)
    try:
        yield
    finally:
        log.removeHandler(handler)
        handler.close()


@dataclass
class Outcome:
    """How a run ended: run.json's status (completed, failed or interrupted) and message."""

    status: str = "failed"
    message: str = ""


@contextmanager
def recorded(outcome: Outcome):
    """Record in ``outcome`` how the ``with`` block ended, log it and re-raise: a crash never
    reads as complete."""
    try:
        yield outcome
        outcome.status = "completed"
    except SolveError as e:
        outcome.message = str(e)
        log.error(outcome.message)
        raise
    except RunStopped as e:
        outcome.status, outcome.message = "interrupted", str(e)
        log.warning(outcome.message)
        raise
    except KeyboardInterrupt:
        outcome.status, outcome.message = "interrupted", "interrupted by the user"
        raise
    except Exception as e:
        outcome.message = f"{type(e).__name__}: {e}"
        log.exception("run failed")
        raise


def plot(scenario: Scenario, out: Path, comm: MPI.Comm, slices=None, summary=None, units=None) -> None:
    """probes.png, the slices' PNGs and the summary figure (``summary()``) (rank 0, if
    ``[output] plot``); a failure is logged only, as it must not hide the run's own status."""
    if comm.rank != 0 or not scenario.output["plot"] or not (out / "probes.csv").exists():
        return
    try:
        plot_probes(out / "probes.csv", out / "probes.png", scenario.metadata["name"], units)
        if slices is not None:
            slices.plot(scenario.metadata["name"])
        if summary is not None:
            summary()
    except Exception as e:
        log.warning("plot failed: %s", e)
