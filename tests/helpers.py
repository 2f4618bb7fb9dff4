"""Helpers shared by the tests: run a scenario in-process or under mpirun, read its probes."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def read_probes(path: Path) -> dict[str, np.ndarray]:
    with open(Path(path) / "probes.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    data = np.array([[float(v) if v != "" else np.nan for v in row] for row in rows[1:]], dtype=float)
    return {name: data[:, i] for i, name in enumerate(header)}


def run_inprocess(scenario: Path, out: Path, sets=()):
    """Run a scenario in this process (serial); return (run.json dict, probes)."""
    from poroframe import scenario as sc
    from poroframe.plugin import load_registry
    from poroframe.run import run

    registry = load_registry()
    info = run(sc.load(scenario, registry, list(sets)), registry, out, quiet=True)
    return info, read_probes(out)


def run_cli(args, ranks: int = 1, timeout: float = 600, cwd=None) -> subprocess.CompletedProcess:
    """``poroframe ARGS`` in a subprocess, under ``mpirun -n ranks`` if ranks > 1."""
    cmd = [sys.executable, "-m", "poroframe.cli", *map(str, args)]
    if ranks > 1:
        cmd = ["mpirun", "-n", str(ranks), *cmd]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=cwd or ROOT, env=env)
