"""Helpers shared by the tests: run a scenario in-process or under mpirun, read its probes."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from tests.conftest import mpi_sessions, remove_dead_sessions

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
    from poroframe.core import scenario as sc
    from poroframe.core.plugin import load_registry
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


def _processes_of(out: Path, under: bool = False) -> list[int]:
    """PIDs of the poroframe processes (every MPI rank) writing to results directory ``out`` (with
    ``under``: to ``out`` or a directory inside it)."""
    pids, prefix = [], str(out).encode()
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                argv = (d / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"poroframe.cli" in argv and any(a == prefix or under and a.startswith(prefix + b"/") for a in argv):
                pids.append(int(d.name))
    return pids


def run_and_signal(args, out: Path, after_rows: int, ranks: int = 1, sig=None, timeout: float = 300):
    """Start ``poroframe ARGS`` (results in ``out``) and, once steps.csv has more than
    ``after_rows`` steps, send ``sig`` (default SIGKILL) to every rank's process — a real kill,
    as a batch system does. Returns (return code, stderr)."""
    import signal
    import time

    sig = signal.SIGKILL if sig is None else sig
    sessions = mpi_sessions()
    cmd = [sys.executable, "-m", "poroframe.cli", *map(str, args)]
    if ranks > 1:
        cmd = ["mpirun", "-n", str(ranks), *cmd]
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         start_new_session=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    steps, t0 = Path(out) / "steps.csv", time.monotonic()
    sent = False
    while p.poll() is None and time.monotonic() - t0 < timeout:
        if not sent and steps.exists() and sum(1 for _ in open(steps)) > after_rows + 1:
            targets = _processes_of(Path(out))
            if sig == signal.SIGKILL:
                for pid in targets:
                    os.kill(pid, sig)
                os.killpg(p.pid, sig)
            else:                       # a stop request goes to rank 0's process only
                os.kill(min(targets), sig)
            sent = True
        time.sleep(0.005)
    if p.poll() is None:
        os.killpg(p.pid, 9)
    _, err = p.communicate()
    for _ in range(200):                # every rank gone before the caller resumes
        if not _processes_of(Path(out)):
            break
        time.sleep(0.05)
    remove_dead_sessions(mpi_sessions() - sessions)
    return p.returncode, err


def stop_study_once_checkpointed(args, out: Path, run_dirs, timeout: float = 180):
    """Start ``poroframe ARGS`` (a study or calibration writing to ``out``) and, once every run in
    ``run_dirs`` has written a checkpoint, send SIGTERM to that command's process only (not to its
    runs). Returns (return code, stderr, PIDs of poroframe processes of ``out`` left running)."""
    import signal
    import time

    p = subprocess.Popen([sys.executable, "-m", "poroframe.cli", *map(str, args)], cwd=ROOT,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + timeout
    while not all(any((Path(d) / "checkpoints").glob("step-*")) for d in run_dirs):
        assert time.monotonic() < deadline and p.poll() is None, p.communicate()
        time.sleep(0.1)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    return p.returncode, err, _processes_of(Path(out), under=True)


def output_phase_plugin(name: str, description: str, params, outputs):
    """A test-only plugin registering phase ``name``: one dummy unknown z = 0 and the outputs
    ``outputs(parameter values)`` (a tuple of poroframe.core.phase.Output) — an analytic model run
    through the whole machinery (scenarios, probes, results directories)."""
    from poroframe.core.hookspecs import hookimpl
    from poroframe.core.phase import Field, Phase, PhaseType, Term

    def build(p, laws):
        return Phase(name, fields=(Field("z", "-", "a dummy unknown (z = 0)"),),
                     terms=(Term("z", lambda s: s.field("z") * s.test("z") * s.measures.dx, "z = 0"),),
                     outputs=outputs(p), parameters=p)

    class Plugin:
        @hookimpl
        def poroframe_register_phases(self, register):
            register(PhaseType(name, description, params, build))

    return Plugin()


def good_checkpoint(d: Path, files: dict[str, str], time: float = 1.0, step: int = 1) -> Path:
    """A checkpoint directory ``d`` with the text ``files`` and a manifest that
    :mod:`poroframe.checkpoint_format` takes as good (the entries a resume reads, empty)."""
    import json

    from poroframe import checkpoint_format as cf

    d.mkdir(parents=True)
    listed = {}
    for name, text in files.items():
        (d / name).write_text(text)
        listed[name] = [(d / name).stat().st_size, cf.sha256(d / name)]
    manifest = {"format": cf.FORMAT, "step": step, "time": time, "problem": {}, "regions": {},
                "observers": {"statistics": {"statistics": {}}}, "fingerprint": "x", "plugins": {},
                "layout": [], "stepper": {}, "files": listed}
    (d / cf.MANIFEST).write_text(json.dumps(manifest))
    return d
