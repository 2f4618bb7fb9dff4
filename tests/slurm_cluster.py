"""A real one-node Slurm cluster (munged, slurmctld, slurmd) started for the tests and stopped after.

The pytest fixture :func:`slurm_cluster` (session scope) generates a MUNGE key and a minimal
``slurm.conf`` in a temporary directory, starts the three daemons in the foreground as children of
the test process (each in its own process group), waits until ``sinfo`` shows the node idle,
points ``SLURM_CONF`` at the generated configuration and yields a :class:`Cluster`. On teardown it
cancels what is left in the queue, stops the daemons (SIGTERM, then SIGKILL of each process group)
and removes the directory. If a daemon cannot start, every test that uses the fixture is skipped
with the daemon's own error text.

What it takes to run slurmd here (Debian 13 root of ``bin/fenicsx``, Slurm 24.11, MUNGE 0.5.16;
no systemd, we are root, cgroups v1/v2 mounted but not ours to delegate), found out for this
fixture:

- MUNGE: ``munged --foreground --key-file=K --socket=S --pid-file --seed-file --log-file`` runs
  as root without ``--force``. The key must be owned by the daemon's user and readable by it only
  (0400, in a 0700 directory); the socket's directory needs execute permission for everyone
  (0755), or munged stops with "Socket is inaccessible: execute permissions for all required".
  "Failed to lookup origin" (the host name does not resolve) is a warning only. Slurm finds the
  socket through ``AuthInfo=socket=S`` in slurm.conf (clients and daemons alike).
- The host name: ``NodeName`` must be ``hostname -s`` (``vm`` here), but that name does not
  resolve (no /etc/hosts entry, no DNS), which leaves the node ``NOT_RESPONDING`` with "NO
  NETWORK ADDRESS FOUND" and slurmd failing to register. ``NodeAddr=127.0.0.1`` and
  ``SlurmctldHost=NAME(127.0.0.1)`` fix it without touching /etc/hosts.
- The node line is ``slurmd -C``'s own (CPUs, sockets, cores, threads, memory as slurmd sees
  them); ``nproc`` is no guide inside ``bin/fenicsx`` (it honours ``OMP_NUM_THREADS=1``), and a
  node line that differs from the hardware makes slurmd complain and the node drain.
- No cgroups: ``ProctrackType=proctrack/linuxproc``, ``TaskPlugin=task/none``,
  ``JobAcctGatherType=jobacct_gather/none``; no cgroup.conf is needed (slurmd logs that it uses
  defaults). ``SelectType=select/cons_tres`` with ``CR_Core``: one element per core.
- ``SlurmdSpoolDir`` must exist before slurmd starts ("Domain socket directory ... No such file");
  ``StateSaveLocation`` too. Ports are picked free per session (two helpers can run one each).
- Accounting: with ``AccountingStorageType=accounting_storage/none`` (there is no slurmdbd or
  database here) ``sacct`` answers "Slurm accounting storage is disabled" and exits non-zero.
  States and exit codes of ended jobs then come from ``squeue --states=all`` and ``scontrol show
  job``, which know a job for ``MinJobAge`` seconds after it ended (set to 3600 here; 300 by
  default). :mod:`poroframe.studies.slurm` uses squeue first and sacct, falling back to scontrol,
  for the rest.
- Time limits: minute granularity; slurmctld checks them (and sends ``--signal`` warnings) about
  every 30 s, so a ``--signal=B:USR1@50`` on ``--time=1`` arrives 10-40 s after the start and a
  TIMEOUT lands 60-90 s after it. ``OverTimeLimit=0`` and ``KillWait=5`` keep the kill quick.
  The element killed at its limit reads ``TIMEOUT`` (its exit code is whatever the batch shell
  made of the SIGTERM: 0:15, 143, 255 were seen), so the state, not the exit code, says why.
- ``sbatch`` passes the test process's environment on (``--export=ALL``): the jobs see the
  venv's PATH, ``SLURM_CONF`` and the OpenMPI settings of ``bin/fenicsx``, and
  ``sys.executable`` runs in them as it does here (the jobs stay inside the same root and mount
  namespace, as children of slurmd).
- MailProg: slurmctld logs an error when /bin/mail is missing; ``MailProg=/bin/true`` silences it.
- Measured here: the cluster is up (node idle) 0.7-1.4 s after munged starts; an element starts
  1-3 s after submission (the builtin scheduler's cadence); the whole test file takes 2.5-3 min,
  most of it the one-minute wall-time test (60-95 s: the 30 s time-limit check).
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

DAEMONS = ("munged", "slurmctld", "slurmd")
CLIENTS = ("sbatch", "squeue", "scontrol", "scancel", "sinfo")
START_TIMEOUT_S = 30.0


@dataclass(frozen=True)
class Cluster:
    """A running one-node cluster: its directory, configuration, node name and partition."""

    root: Path
    conf: Path
    node: str
    partition: str
    cpus: int

    def logs(self) -> str:
        """The daemons' logs (their last 40 lines each), for failure messages."""
        parts = []
        for log in sorted((self.root / "log").glob("*.log")):
            lines = log.read_text(errors="replace").splitlines()[-40:]
            parts.append(f"--- {log.name}\n" + "\n".join(lines))
        return "\n".join(parts)


class _Start(Exception):
    """A daemon did not start: the reason, for pytest.skip."""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _run(args: list[str], timeout: float = 20.0) -> str:
    try:
        done = subprocess.run(args, capture_output=True, text=True, timeout=timeout)
    except (OSError, subprocess.TimeoutExpired) as e:
        raise _Start(f"{' '.join(args)}: {e}") from e
    if done.returncode != 0:
        raise _Start(f"{' '.join(args)}: exit {done.returncode}: {(done.stderr or done.stdout).strip()}")
    return done.stdout


def _node_line() -> tuple[str, str, int]:
    """``slurmd -C``'s node line with the loopback address; the node name and its CPUs."""
    line = _run(["slurmd", "-C"]).splitlines()[0].strip()
    fields = dict(item.split("=", 1) for item in line.split())
    return f"{line} NodeAddr=127.0.0.1 State=UNKNOWN", fields["NodeName"], int(fields["CPUs"])


def write_config(root: Path) -> tuple[Path, str, int]:
    """The MUNGE key and slurm.conf for a one-node cluster under ``root``; (slurm.conf, node, CPUs)."""
    for sub, mode in (("munge", 0o700), ("sock", 0o755), ("spool", 0o755), ("state", 0o755), ("log", 0o755)):
        (root / sub).mkdir(mode=mode)
        os.chmod(root / sub, mode)
    key = root / "munge" / "munge.key"
    key.write_bytes(os.urandom(1024))
    os.chmod(key, 0o400)
    node_line, node, cpus = _node_line()
    conf = root / "slurm.conf"
    conf.write_text("\n".join([
        "ClusterName=poroframe-test",
        f"SlurmctldHost={node}(127.0.0.1)",
        f"SlurmctldPort={_free_port()}",
        f"SlurmdPort={_free_port()}",
        "SlurmUser=root", "SlurmdUser=root",
        "AuthType=auth/munge", "CredType=cred/munge",
        f"AuthInfo=socket={root / 'sock' / 'munge.socket'}",
        f"StateSaveLocation={root / 'state'}", f"SlurmdSpoolDir={root / 'spool'}",
        f"SlurmctldPidFile={root / 'slurmctld.pid'}", f"SlurmdPidFile={root / 'slurmd.pid'}",
        f"SlurmctldLogFile={root / 'log' / 'slurmctld.log'}", f"SlurmdLogFile={root / 'log' / 'slurmd.log'}",
        "ProctrackType=proctrack/linuxproc", "TaskPlugin=task/none",
        "JobAcctGatherType=jobacct_gather/none", "AccountingStorageType=accounting_storage/none",
        "SelectType=select/cons_tres", "SelectTypeParameters=CR_Core",
        "SchedulerType=sched/builtin", "MpiDefault=none", "MailProg=/bin/true",
        "ReturnToService=2", "MinJobAge=3600", "KillWait=5", "OverTimeLimit=0", "InactiveLimit=0",
        "SlurmctldTimeout=30", "SlurmdTimeout=30",
        node_line,
        f"PartitionName=test Nodes={node} Default=YES MaxTime=INFINITE State=UP",
    ]) + "\n")
    return conf, node, cpus


def _spawn(args: list[str], log: Path, env: dict) -> subprocess.Popen:
    out = open(log, "ab")
    try:
        return subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                env=env, start_new_session=True)
    finally:
        out.close()


def _wait_for(what: str, ready, procs: list[tuple[str, subprocess.Popen]], root: Path) -> None:
    """Until ``ready()``; a daemon that exits first, or the timeout, raises _Start with its log."""
    deadline = time.monotonic() + START_TIMEOUT_S
    while not ready():
        for name, proc in procs:
            if proc.poll() is not None:
                raise _Start(f"{name} exited with status {proc.returncode}: {_tail(root, name)}")
        if time.monotonic() > deadline:
            raise _Start(f"{what} not ready after {START_TIMEOUT_S:.0f} s: "
                         + " | ".join(_tail(root, name) for name, _ in procs))
        time.sleep(0.3)


def _tail(root: Path, name: str, lines: int = 6) -> str:
    texts = []
    for log in (root / "log" / f"{name}.log", root / "log" / f"{name}.out"):
        if log.exists():
            texts += log.read_text(errors="replace").splitlines()
    errors = [t for t in texts if "error" in t.lower() or "fatal" in t.lower()] or texts
    return "; ".join(errors[-lines:]) or "(no log)"


def _node_idle(env: dict) -> bool:
    try:
        out = subprocess.run(["sinfo", "--noheader", "--Node", "--format=%t"], capture_output=True,
                             text=True, timeout=10, env=env).stdout
    except (OSError, subprocess.TimeoutExpired):
        return False
    return out.strip() == "idle"


def start(root: Path) -> tuple[Cluster, list[tuple[str, subprocess.Popen]], dict]:
    """Start munged, slurmctld and slurmd for a cluster under ``root``; (cluster, daemons, env)."""
    missing = [p for p in DAEMONS + CLIENTS if shutil.which(p) is None]
    if missing:
        raise _Start(f"not installed: {', '.join(missing)} (Debian packages slurm-wlm, munge)")
    if os.geteuid() != 0:
        raise _Start("slurmd must run as root to start jobs (SlurmdUser=root); not root")
    conf, node, cpus = write_config(root)
    env = dict(os.environ, SLURM_CONF=str(conf))
    procs: list[tuple[str, subprocess.Popen]] = []
    sock = root / "sock" / "munge.socket"
    procs.append(("munged", _spawn(["munged", "--foreground", f"--key-file={root / 'munge' / 'munge.key'}",
                                    f"--socket={sock}", f"--pid-file={root / 'munge' / 'munged.pid'}",
                                    f"--seed-file={root / 'munge' / 'munged.seed'}",
                                    f"--log-file={root / 'log' / 'munged.log'}"],
                                   root / "log" / "munged.out", env)))
    try:
        _wait_for("munged", sock.exists, procs, root)
        procs.append(("slurmctld", _spawn(["slurmctld", "-D", "-i"], root / "log" / "slurmctld.out", env)))
        procs.append(("slurmd", _spawn(["slurmd", "-D"], root / "log" / "slurmd.out", env)))
        _wait_for("the node (sinfo: idle)", lambda: _node_idle(env), procs, root)
    except BaseException:
        stop(procs, env)
        raise
    return Cluster(root, conf, node, "test", cpus), procs, env


def stop(procs: list[tuple[str, subprocess.Popen]], env: dict) -> None:
    """Cancel every job of the cluster, then stop the daemons (last started first)."""
    if any(name == "slurmctld" and p.poll() is None for name, p in procs):
        subprocess.run(["scancel", "--user=root"], env=env, capture_output=True, timeout=20)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            out = subprocess.run(["squeue", "--noheader"], env=env, capture_output=True, text=True, timeout=10)
            if out.returncode != 0 or not out.stdout.strip():
                break
            time.sleep(0.5)
    for _, proc in reversed(procs):
        _kill_group(proc)


def _kill_group(proc: subprocess.Popen) -> None:
    for sig, grace in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        try:
            proc.wait(timeout=grace)
            return
        except subprocess.TimeoutExpired:
            continue


@pytest.fixture(scope="session")
def slurm_cluster():
    """A running one-node Slurm cluster; ``SLURM_CONF`` points at it while the session lasts."""
    root = Path(tempfile.mkdtemp(prefix="pf-slurm-", dir="/tmp"))
    os.chmod(root, 0o755)
    old = os.environ.get("SLURM_CONF")
    try:
        cluster, procs, env = start(root)
    except _Start as e:
        shutil.rmtree(root, ignore_errors=True)
        pytest.skip(f"no Slurm cluster here: {e}")
    os.environ["SLURM_CONF"] = str(cluster.conf)
    try:
        yield cluster
    finally:
        stop(procs, env)
        if old is None:
            os.environ.pop("SLURM_CONF", None)
        else:
            os.environ["SLURM_CONF"] = old
        shutil.rmtree(root, ignore_errors=True)
