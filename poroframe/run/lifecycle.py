"""The results directory's lifecycle around a run: opening it (fresh, or a resumed segment),
logging into run.log, recording how the run ended, and the plots at the end."""

from __future__ import annotations

import logging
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


def open_results(scenario: Scenario, registry: Registry, out: Path, comm: MPI.Comm,
                 resume: checkpoint.Found | None = None, previous: dict | None = None) -> ResultsDirectory:
    """The results directory ``out``, new; or with ``resume`` (a checkpoint of ``out``, whose
    run.json is ``previous``) continued in a new segment."""
    info = {"scenario": scenario.metadata["name"], "source": scenario.source,
            "versions": versions(), "plugins": dict(registry.plugins)}
    segment = None
    if resume is not None:
        m = resume.manifest
        segment = {"from_step": m["step"], "from_time": m["time"], "checkpoint": resume.path.name,
                   "skipped_checkpoints": list(resume.skipped), "overrides": list(scenario.overridden),
                   "fields_suffix": f".part{len(previous.get('segments', [])) + 1}"}
    return ResultsDirectory(out, comm, info, dumps(scenario.raw), resume=segment, previous=previous)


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


def plot(scenario: Scenario, out: Path, comm: MPI.Comm, slices=None) -> None:
    """probes.png and the slices' PNGs (rank 0, if ``[output] plot``); a failure is logged only,
    as it must not hide the run's own status."""
    if comm.rank != 0 or not scenario.output["plot"] or not (out / "probes.csv").exists():
        return
    try:
        plot_probes(out / "probes.csv", out / "probes.png", scenario.metadata["name"])
        if slices is not None:
            slices.plot(scenario.metadata["name"])
    except Exception as e:
        log.warning("plot failed: %s", e)
