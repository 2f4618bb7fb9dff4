"""Checkpoints: everything a run needs to continue exactly, written so that a crash never
corrupts the last good one; and finding the last good one to resume from.

Layout: ``RESULTS/checkpoints/step-NNNNNNNN/`` holds

- ``state.bp`` (adios4dolfinx, BP4): the mesh with its current node coordinates (moved, for an
  updated geometry), the cell and facet tags, every field at the last accepted step and at the
  step before (``NAME@older``, for extrapolation and the error estimate), the internal variables;
- ``probes.csv``, ``steps.csv``: the histories up to this step;
- ``checkpoint.json``, written last: the time, the time-stepper state (step, rejected steps, next
  Δt), the Newton solver's convergence references, the state of each observer of the time loop
  (``observers``: the relative probes' reference values and the accumulated probes' sums, the
  statistics and wall times), the scenario's fingerprint, the versions of the plugins the
  scenario uses, and the size and SHA-256 of every other file.

A checkpoint is written into ``checkpoints/.partial-NNNNNNNN``, synced to disk and renamed in one
step; only then are older ones beyond ``keep`` removed. A checkpoint is good when its
``checkpoint.json`` reads and every file it lists has its size and checksum, so a write cut off
by a crash, a truncated or a corrupted file is never taken: resuming falls back to the previous
good one. The format and that test live in :mod:`poroframe.checkpoint_format`, free of MPI.

Exactness: a kept factorisation (the ``chord`` and ``lagged`` presets) is dropped after each
checkpoint, as a resumed run starts without one; an uninterrupted run with checkpoints and a run
killed and resumed from one of them take the same path. Schedules by step count or simulated
time are reproducible; a wall-clock schedule puts checkpoints (hence refactorisations) where the
clock says, which changes results within the Newton tolerance only.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time as _time
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from mpi4py import MPI

from poroframe import fem
from poroframe.checkpoint_format import (DIRECTORY, FORMAT, HISTORIES, MANIFEST, SHAPE, STATE, Found,  # noqa: F401
                                         newest_good, problem_with, sha256)
from poroframe.errors import ScenarioError
from poroframe.core.geometry import Geometry, Region
from poroframe.core.scenario import dumps

# tables that say how a run is solved and saved, not what is solved: may change on resume
RESUMABLE_TABLES = ("solver", "checkpoint")


@dataclass
class Schedule:
    """When checkpoints are due; remembers the last one (step, simulated time, wall time)."""

    every_steps: int = 0
    every_time: float = 0.0
    every_wall: float = 0.0
    keep: int = 2
    on_failure: bool = True
    last: tuple[int, float, float] = (0, 0.0, 0.0)

    @classmethod
    def from_table(cls, table: Mapping[str, Any]) -> "Schedule":
        return cls(table["every_steps"], table["every_time"], table["every_wall"], table["keep"],
                   table["on_failure"])

    @property
    def enabled(self) -> bool:
        return bool(self.every_steps or self.every_time or self.every_wall)

    def start(self, step: int, t: float, wall: float) -> None:
        self.last = (step, t, wall)

    def due(self, step: int, t: float, wall: float, comm: MPI.Comm) -> bool:
        """Collective: ranks agree on the wall-clock test (rank 0's clock decides)."""
        last_step, last_t, last_wall = self.last
        by_wall = bool(self.every_wall) and comm.bcast(wall - last_wall >= self.every_wall, root=0)
        return (bool(self.every_steps) and step - last_step >= self.every_steps) or \
            (bool(self.every_time) and t - last_t >= self.every_time * (1 - 1e-9)) or by_wall


def fingerprint(raw: Mapping[str, Any]) -> str:
    """SHA-256 of the scenario as run, without the tables that may change on resume."""
    what = {k: v for k, v in raw.items() if k not in RESUMABLE_TABLES}
    return hashlib.sha256(dumps(what).encode()).hexdigest()


def used_plugins(scenario, registry) -> dict[str, str]:
    """{plugin: distribution version} of the plugins that provide the scenario's geometry,
    phases and chosen laws."""
    items = [("geometry", scenario.geometry.kind)]
    for spec in scenario.phases:
        items.append(("phase", spec.name))
        for slot in registry.phases[spec.name].slots:
            items.append(("law", f"{slot.kind}.{spec.laws[slot.key]}"))
    versions = dict(registry.plugins)
    names = {registry.provider[item] for item in items if item in registry.provider}
    return {name: versions.get(name, "?") for name in sorted(names)}


def layout(model) -> list[list]:
    """Fields and internal variables, as the checkpoint's functions are laid out."""
    fields = [[f.name, f.family, f.degree, f.shape] for f in model.fields]
    internal = [[v.name, "DG", v.degree, "scalar"] for p in model.phases for v in p.internal
                if v.name in model.active_internal]
    return fields + internal


# ----------------------------------------------------------------------------- writing
def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _name(step: int) -> str:
    return f"step-{step:08d}"


def write(out: Path, step: int, problem, geometry: Geometry, manifest: Mapping[str, Any],
          keep: int) -> tuple[float, float]:
    """Write the checkpoint of accepted step ``step`` (collective); return (MB, seconds).

    ``manifest`` holds the scalars; the histories are copied from the results directory ``out``
    (flushed). Raises OSError (on every rank) if the write failed; the previous checkpoints are
    then untouched.
    """
    comm = problem.comm
    t0 = _time.perf_counter()
    root = Path(out) / DIRECTORY
    partial, final = root / f".partial-{step:08d}", root / _name(step)
    error = None
    if comm.rank == 0:
        try:
            root.mkdir(exist_ok=True)
            for stale in root.glob(".partial-*"):
                shutil.rmtree(stale, ignore_errors=True)
            partial.mkdir()
        except OSError as e:
            error = str(e)
    _raise(comm, error, partial)
    functions, scalars = problem.snapshot()
    fem.write_checkpoint(partial / STATE, geometry.mesh, geometry.cell_tags, geometry.facet_tags, functions)
    comm.Barrier()
    size = 0.0
    if comm.rank == 0:
        try:
            for name in HISTORIES:
                if (Path(out) / name).exists():
                    shutil.copyfile(Path(out) / name, partial / name)
            files = {}
            for p in sorted(partial.rglob("*")):
                if p.is_file():
                    with open(p, "rb") as f:
                        os.fsync(f.fileno())
                    files[str(p.relative_to(partial))] = [p.stat().st_size, sha256(p)]
            size = sum(v[0] for v in files.values()) / 1e6
            body = dict(manifest, format=FORMAT, step=step, problem=scalars, ranks=comm.size,
                        regions={r.name: [r.dim, r.tag] for r in geometry.regions.values()},
                        written=_time.strftime("%Y-%m-%dT%H:%M:%S%z"), files=files)
            with open(partial / MANIFEST, "w", encoding="utf-8") as f:
                json.dump(body, f, indent=1)
                f.flush()
                os.fsync(f.fileno())
            for d in [p for p in partial.rglob("*") if p.is_dir()] + [partial]:
                _fsync_dir(d)
            if final.exists():          # a bad one from before a resume: replace it
                shutil.rmtree(final)
            os.rename(partial, final)
            _fsync_dir(root)
            for old in sorted(root.glob("step-*"))[:-keep]:
                shutil.rmtree(old, ignore_errors=True)
        except OSError as e:
            error = str(e)
    _raise(comm, error, partial)
    return comm.bcast(size, root=0), _time.perf_counter() - t0


def _raise(comm, error, where) -> None:
    error = comm.bcast(error, root=0)
    if error:
        raise OSError(f"cannot write the checkpoint {where}: {error}")


# ----------------------------------------------------------------------------- finding, reading
def find(out: Path, comm: MPI.Comm) -> Found | None:
    """The newest good checkpoint of the results directory ``out`` (rank 0 looks; collective;
    :func:`poroframe.checkpoint_format.newest_good`); none good among several is an error."""
    found = newest_good(out) if comm.rank == 0 else None
    found = comm.bcast(found, root=0)
    if isinstance(found, tuple):
        raise ScenarioError(str(Path(out) / DIRECTORY), "", "no good checkpoint: " + "; ".join(found))
    return found


def check_compatible(found: Found, scenario, registry, model) -> None:
    """Refuse (exit 2) a checkpoint of another scenario, plugin version or field layout."""
    m, where = found.manifest, str(found.path / MANIFEST)
    if m["fingerprint"] != fingerprint(scenario.raw):
        raise ScenarioError(where, "", "the checkpoint was written by a different scenario: only the "
                            f"tables [{'], ['.join(RESUMABLE_TABLES)}] may change on resume; run the "
                            "changed scenario from the start into a new directory")
    now = used_plugins(scenario, registry)
    changed = [f"{name}: {m['plugins'].get(name, 'absent')} then, {now.get(name, 'absent')} now"
               for name in sorted(set(now) | set(m["plugins"])) if now.get(name) != m["plugins"].get(name)]
    if changed:
        raise ScenarioError(where, "", "the checkpoint was written with other plugin versions ("
                            + "; ".join(changed) + "); resume with the versions it was written with")
    if m["layout"] != layout(model):
        raise ScenarioError(where, "", f"the checkpoint holds fields {m['layout']}, the model now has "
                            f"{layout(model)}")


def read_geometry(found: Found, comm: MPI.Comm) -> Geometry:
    """The mesh and tags of a checkpoint, distributed over ``comm`` (any number of ranks)."""
    mesh, cell_tags, facet_tags = fem.read_checkpoint_mesh(found.path / STATE, comm)
    regions = {n: Region(n, d, t) for n, (d, t) in found.manifest["regions"].items()}
    return Geometry(mesh, cell_tags, facet_tags, MappingProxyType(regions))


def load_problem(found: Found, problem) -> None:
    """Set ``problem``'s state (built on :func:`read_geometry`'s mesh) from the checkpoint."""
    path = found.path / STATE
    problem.load(lambda f, name: fem.read_checkpoint_function(path, f, name), found.manifest["problem"])
