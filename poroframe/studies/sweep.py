"""Parameter sweeps: ``[sweep] "TABLE.KEY" = [v1, v2, ...]`` runs the scenario once per value (the Cartesian product for several keys), each variant validated before the first runs and all plotted on one figure."""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Sequence

from poroframe.core import scenario as sc
from poroframe.errors import ScenarioError
from poroframe.run.output import atomic_write, check_out_dir
from poroframe.studies.overrides import override


def variants(raw: dict, source: str) -> list[tuple[str, list[str]]]:
    """(label, ``--set`` overrides) for each point of the sweep; [] when there is no sweep."""
    table = raw.get("sweep")
    if table is None:
        return []
    if not isinstance(table, dict) or not table:
        raise ScenarioError(source, "sweep", "expected a table of \"TABLE.KEY\" = [values]")
    keys, values = [], []
    for key, vals in table.items():
        if not isinstance(vals, list) or not vals:
            raise ScenarioError(source, f"sweep.{key}", f"expected a non-empty list of values, got {vals!r}")
        if "." not in key:
            raise ScenarioError(source, f"sweep.{key}", "expected a dotted scenario key such as "
                                                        "\"phases.cells.viscosity\"")
        keys.append(key)
        values.append(vals)
    out = []
    for combo in itertools.product(*values):
        label = ",".join(override(".".join(k.split(".")[-2:]), v) for k, v in zip(keys, combo))
        out.append((label, [override(k, v) for k, v in zip(keys, combo)]))
    return out


def load_all(path, registry, overrides: Sequence[str] = ()):
    """The base scenario (no sweep) and the validated variants [(label, Scenario)]."""
    raw = sc.read_toml(path)
    raw, overridden = sc.apply_overrides(raw, overrides)
    points = variants(raw, str(path))
    base = {k: v for k, v in raw.items() if k != "sweep"}
    scenarios = []
    for label, sets in points or [("", [])]:
        variant, extra = sc.apply_overrides(base, sets)
        try:
            scenarios.append((label, sc.parse(variant, str(path), registry, list(overridden) + extra)))
        except ScenarioError as e:
            if not any(e.source == f"--set {k}" for k in extra):
                raise
            raise ScenarioError(f"{path} [sweep] variant {label}", e.where, e.message) from None
    return scenarios


def run_sweep(scenarios, registry, out: Path, quiet: bool = False) -> dict:
    """Run every variant into ``out/LABEL``; write ``out/sweep.json`` and ``out/sweep.png``."""
    from mpi4py import MPI

    from poroframe.errors import PoroframeError
    from poroframe.core.model import prepare
    from poroframe.run import run

    comm = MPI.COMM_WORLD
    check_out_dir(out, comm)
    for _, s in scenarios:  # validated before anything runs
        prepare(s, registry)
    if comm.rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write(out / "run.json", json.dumps({"status": "running"}) + "\n")
    comm.barrier()
    summary = {"status": "running", "variants": {}}
    first_error = None
    for label, s in scenarios:
        if not quiet and comm.rank == 0:
            print(f"== sweep variant {label}", flush=True)
        try:
            info = run(s, registry, out / label, comm, quiet=quiet)
            summary["variants"][label] = info["status"]
        except PoroframeError as e:
            summary["variants"][label] = "failed"
            first_error = first_error or e
    summary["status"] = "completed" if first_error is None else "failed"
    if comm.rank == 0:
        atomic_write(out / "run.json", json.dumps(summary, indent=2) + "\n")  # marks a results dir
        atomic_write(out / "sweep.json", json.dumps(summary, indent=2) + "\n")
        plot_sweep(out, [label for label, _ in scenarios], scenarios[0][1].metadata["name"])
    if first_error is not None:
        raise first_error
    return summary


def plot_sweep(out: Path, labels: list[str], title: str) -> None:
    """Every variant's probes on one figure (one panel per probe)."""
    from poroframe.run.output import plot_series, read_csv

    series = {label: read_csv(out / label / "probes.csv") for label in labels
              if (out / label / "probes.csv").exists()}
    plot_series(series, out / "sweep.png", title)
