"""Where the runs of a study or calibration execute — the ``[scheduler]`` table (``kind = "local"``:
this machine, ``jobs`` at a time; ``kind = "slurm"``: one Slurm job array per batch of points) —
and the Slurm runner of a batch of points in the layout of local runs.

A batch on Slurm (:func:`run_points`): each point not ended yet gets a script
``DIR/slurm/points/SUB-NNNNN.sh`` that removes what a run killed half-way left and ``exec``\\ s
``poroframe run SCENARIO --out DIR/SUB/NNNNN --quiet --set …`` (output in ``DIR/SUB/NNNNN.log``,
as a local run's), so the run itself receives the wall-time warning (USR1), checkpoints and exits
3; element I of the array runs that script for index I, or ``poroframe run --resume
DIR/SUB/NNNNN`` where the directory holds a stopped or killed run with a checkpoint
(:mod:`poroframe.studies.slurm`). A point refused or failed without a ``run.json`` is recorded
as ``failed`` with its log's end, as a local run's is; one still cut short after the last
resubmission keeps its directory and is continued by the next invocation.
"""

from __future__ import annotations

import shlex
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from poroframe.errors import ScenarioError
from poroframe.studies import slurm
from poroframe.studies.batch import record_failure, status_of

KINDS = ("local", "slurm")
ENDED = ("completed", "failed")


@dataclass(frozen=True)
class Scheduler:
    """``kind`` (local or slurm); for slurm its options, and ``wait``: follow the array and
    analyse on return (True), or submit it with the analysis as a dependent job and return."""

    kind: str = "local"
    slurm: slurm.SlurmOptions | None = None
    wait: bool = True


def parse(raw: Any, source: str, ranks: int) -> Scheduler:
    """The ``[scheduler]`` table of a study or calibration file (absent: local); ``ranks``, the
    file's MPI ranks per run, is the elements' ``--ntasks`` unless the table gives ``ranks``."""
    if raw is None:
        return Scheduler()
    if not isinstance(raw, Mapping):
        raise ScenarioError(source, "scheduler", f"expected a table, got {raw!r}")
    table = dict(raw)
    kind = table.pop("kind", "local")
    if kind not in KINDS:
        raise ScenarioError(source, "scheduler.kind", f"unknown scheduler {kind!r}; allowed: {', '.join(KINDS)}")
    if kind == "local":
        if table:
            raise ScenarioError(source, f"scheduler.{next(iter(table))}", 'kind = "local" takes no other key '
                                "(runs at once: jobs); allowed: kind")
        return Scheduler()
    wait = table.pop("wait", True)
    if not isinstance(wait, bool):
        raise ScenarioError(source, "scheduler.wait", f"expected true or false, got {wait!r}")
    for key in table:
        if key not in slurm.TABLE_KEYS:
            raise ScenarioError(source, f"scheduler.{key}", "unknown key; allowed: kind, wait, "
                                + ", ".join(slurm.TABLE_KEYS))
    table.setdefault("ranks", ranks)
    return Scheduler("slurm", slurm.SlurmOptions.from_table(table, source), wait)


@dataclass(frozen=True)
class Point:
    """One run of a batch: its index (``DIR/SUB/NNNNN``) and its ``--set`` values."""

    index: int
    sets: tuple[str, ...]


def _run_command(options: slurm.SlurmOptions, args: str) -> str:
    python = shlex.quote(sys.executable)
    mpi = f"mpirun -n {options.ntasks} " if options.ntasks > 1 else ""
    return f"{mpi}{python} -m poroframe.cli run {args}"


def write_point_script(path: Path, scenario: Path, run_dir: Path, sets: Sequence[str],
                       options: slurm.SlurmOptions) -> None:
    """The script of one point: start its run afresh, the run as the script's own process."""
    q = shlex.quote
    args = " ".join([q(str(scenario)), "--out", q(str(run_dir)), "--quiet", *(f"--set {q(s)}" for s in sets)])
    log = q(str(run_dir) + ".log")
    path.write_text("#!/bin/bash\n# written by poroframe.studies.scheduler: this point's run, started afresh\n"
                    f"rm -rf {q(str(run_dir))}\nexec {_run_command(options, args)} >{log} 2>&1\n")


def element(out: Path, sub: str, options: slurm.SlurmOptions) -> slurm.Element:
    """The array element of a batch in ``out/sub``: its point script, or the run resumed."""
    out = Path(out).resolve()
    scripts = shlex.quote(str(out / slurm.SUBDIR / "points"))
    run_dir = f"{shlex.quote(str(out / sub))}/{{index:05d}}"
    return slurm.Element(command=f"bash {scripts}/{sub}-{{index:05d}}.sh",
                         resume=_run_command(options, f"--resume {run_dir} --quiet") + f" >>{run_dir}.log 2>&1",
                         results=f"{out / sub}/{{index:05d}}", workdir=str(out))


def pending(out: Path, sub: str, points: Sequence[Point]) -> list[Point]:
    """The points whose run has not ended (completed or failed)."""
    return [p for p in points if status_of(Path(out) / sub / f"{p.index:05d}") not in ENDED]


def prepare(out: Path, sub: str, scenario: Path, points: Sequence[Point], options: slurm.SlurmOptions) -> None:
    """Write the point scripts of ``points`` under ``out/slurm/points``."""
    out = Path(out).resolve()
    (out / slurm.SUBDIR / "points").mkdir(parents=True, exist_ok=True)
    (out / sub).mkdir(parents=True, exist_ok=True)
    for p in points:
        write_point_script(out / slurm.SUBDIR / "points" / f"{sub}-{p.index:05d}.sh", Path(scenario).resolve(),
                           out / sub / f"{p.index:05d}", p.sets, options)


def run_points(out: Path, sub: str, scenario: Path, points: Sequence[Point], options: slurm.SlurmOptions,
               log: Callable[[str], None] | None = None,
               timeout_s: float | None = None) -> dict[int, slurm.ElementState]:
    """Run the points not ended yet as one job array (resubmitting what was cut short), and
    record the refused ones as failed; the final state of each index run."""
    todo = pending(out, sub, points)
    if not todo:
        return {}
    prepare(out, sub, scenario, todo, options)
    states = slurm.run_array(out, element(out, sub, options), [p.index for p in todo], options,
                             timeout_s=timeout_s, log=log)
    for i, s in states.items():
        run_dir = Path(out) / sub / f"{i:05d}"
        if s.verdict == "failed" and status_of(run_dir) is None:
            log_file = run_dir.with_name(run_dir.name + ".log")
            text = log_file.read_text()[-2000:] if log_file.exists() else ""
            record_failure(run_dir, text or f"Slurm element {s.job}: {s.state}, exit status {s.exit_code}")
    return states


def submit_points(out: Path, sub: str, scenario: Path, points: Sequence[Point], options: slurm.SlurmOptions,
                  after: str) -> tuple[str, str] | None:
    """Submit the points not ended yet as one array and the shell command ``after`` as a job that
    runs once it has ended (no following, no resubmission); (array job, after job), None if
    every point has ended."""
    todo = pending(out, sub, points)
    if not todo:
        return None
    prepare(out, sub, scenario, todo, options)
    job = slurm.submit_array(out, element(out, sub, options), [p.index for p in todo], options)
    return job, slurm.submit_after(out, after, [job], options)
