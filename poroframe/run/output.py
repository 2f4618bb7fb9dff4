"""The results directory of one run.

Layout: ``scenario.toml`` (as run), ``run.json`` (status, versions, statistics), ``run.log``,
``probes.csv`` (``time`` in s, then one column per probe, one row per step), ``fields/*.bp``
(VTX, readable by ParaView) and ``probes.png``.

``run.json`` is written first with ``status = "running"`` and rewritten atomically at the end
with ``completed``, ``failed`` or ``interrupted``; a killed run therefore never reads as a
complete one. ``checkpoints/`` (see :mod:`poroframe.run.checkpoint`) holds the states a run can be
resumed from; a resumed run continues the histories from its checkpoint, appends to ``run.log``,
adds an entry to ``run.json``'s ``segments`` and writes its fields to ``fields/NAME.partK.bp``
(K = 2, 3, … the segment), each part superseding the earlier ones from its first time on.
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import math
import os
import shutil
import socket
from pathlib import Path
from typing import Any, Mapping, Sequence

from mpi4py import MPI

from poroframe.errors import ScenarioError

RUN_JSON = "run.json"


def atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


# what a run writes at the top of its results directory (and a sweep at the top of its own)
RUN_ENTRIES = frozenset({"scenario.toml", RUN_JSON, "run.log", "probes.csv", "probes.png", "steps.csv",
                         "fields", "slices", "checkpoints"})
SWEEP_ENTRIES = frozenset({RUN_JSON, "sweep.json", "sweep.png"})


def check_out_dir(path: Path, comm: MPI.Comm = MPI.COMM_WORLD, overwrite: bool = False) -> bool:
    """Whether the results directory ``path`` must be cleared before it is written (an existing
    results directory, with ``overwrite``); refuse (exit 2) anything poroframe may not replace:
    a file, a folder that is not a results directory, a results directory holding files that are
    not poroframe's or a live run, and, without ``overwrite``, any existing results directory.

    Collective: rank 0 looks, every rank gets the same answer (a rank that looked itself could
    see another rank's half-made directory and leave the others waiting).
    """
    answer = None
    if comm.rank == 0:
        try:
            answer = _out_dir_verdict(Path(path), overwrite)
        except ScenarioError as e:
            answer = e
    answer = comm.bcast(answer, root=0)
    if isinstance(answer, ScenarioError):
        raise answer
    return answer


def _out_dir_verdict(path: Path, overwrite: bool) -> bool:
    if str(path) in ("", "."):
        raise ScenarioError("--out", "", f"{str(path)!r} is not a results directory: give a folder name")
    if not path.exists():
        return False
    if not path.is_dir():
        raise ScenarioError(str(path), "", "exists and is a file, not a results directory; choose another --out")
    if not any(path.iterdir()):
        return False
    status = _results_status(path)
    if not overwrite:
        hint = " or continue it with poroframe run --resume DIR" if status in ("failed", "interrupted", "running") \
            and any((path / "checkpoints").glob("step-*")) else ""
        raise ScenarioError(str(path), "", f"holds a {status} poroframe run; replace it with "
                                           f"--overwrite{hint}, or choose another --out")
    return True


def _results_status(path: Path) -> str:
    """The status of the results (or sweep) directory ``path``; refuses one that is not
    poroframe's, holds other files, or holds a live run."""
    info = _info_or_none(path)
    if info is None:
        raise ScenarioError(str(path), "", "the results directory exists and is not a poroframe "
                                           "results directory (no run.json); choose another --out")
    sweep = (path / "sweep.json").is_file()
    allowed = SWEEP_ENTRIES if sweep else RUN_ENTRIES
    foreign = sorted(p.name for p in path.iterdir() if p.name not in allowed and not _scratch(p.name)
                     and not (sweep and p.is_dir() and _info_or_none(p) is not None))
    if foreign:
        raise ScenarioError(str(path), "", f"holds files that are not poroframe's ({', '.join(foreign[:3])}"
                                           f"{', ...' if len(foreign) > 3 else ''}); poroframe never deletes "
                                           "them: move them away or choose another --out")
    live = [d for d in [path] + ([p for p in path.iterdir() if p.is_dir()] if sweep else [])
            if alive(_info_or_none(d) or {})]
    if live:
        info = _info_or_none(live[0])
        raise ScenarioError(str(live[0] / RUN_JSON), "status", f"a live run (pid {info.get('pid')} on "
                                                                f"{info.get('host')}) writes there; stop it first")
    if sweep:
        for d in (p for p in path.iterdir() if p.is_dir()):
            _results_status(d)
    return str(info.get("status", "unknown"))


def _scratch(name: str) -> bool:
    """A temporary file of poroframe's own writes (``.NAME.tmpPID``, ``.NAME.restore``)."""
    return name.startswith(".") and (".tmp" in name or name.endswith(".restore"))


def _info_or_none(path: Path) -> dict | None:
    try:
        info = json.loads((path / RUN_JSON).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return info if isinstance(info, dict) else None


def alive(info: Mapping[str, Any]) -> bool:
    """Whether the process of the run.json ``info`` (status ``running``) is still running on this host."""
    if info.get("status") != "running" or info.get("host") != socket.gethostname() or not info.get("pid"):
        return False
    try:
        pid = int(info["pid"])
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
    except (OSError, ValueError, TypeError):
        return False
    return b"poroframe" in cmdline and pid != os.getpid()


class ResultsDirectory:
    """Files of one run; every write happens on rank 0 only."""

    def __init__(self, path: Path, comm: MPI.Comm, info: Mapping[str, Any], scenario_text: str,
                 resume: Mapping[str, Any] | None = None, previous: Mapping[str, Any] | None = None,
                 overwrite: bool = False):
        """A new results directory (an existing one is replaced only with ``overwrite``, see
        :func:`check_out_dir`), or with ``resume`` (the new segment's description) and
        ``previous`` (its run.json) the existing one, continued."""
        self.path, self.comm = Path(path), comm
        self.root = comm.rank == 0
        self._csv = self._writer = None
        self._logs: dict[str, tuple] = {}
        segment = dict(started=_now(), host=socket.gethostname(), pid=os.getpid(), ranks=comm.size)
        error, clear = None, False
        if resume is None:
            clear = check_out_dir(self.path, comm, overwrite)
            self.info = dict(info, status="running", started=segment["started"], pid=os.getpid(),
                             host=segment["host"], ranks=comm.size, segments=[dict(segment, from_step=0)])
        else:
            self.info = dict(previous)
            self.info.update(info, status="running", pid=os.getpid(), host=segment["host"], ranks=comm.size)
            self.info.setdefault("segments", []).append(dict(segment, **resume))
            for key in ("message", "finished"):
                self.info.pop(key, None)
        if self.root:
            try:
                if resume is None:
                    if clear:
                        shutil.rmtree(self.path)
                    (self.path / "fields").mkdir(parents=True)
                    (self.path / "scenario.toml").write_text(scenario_text, encoding="utf-8")
                elif (self.path / "scenario.toml").read_text(encoding="utf-8") != scenario_text:
                    atomic_write(self.path / "scenario.toml", scenario_text)   # --set on resume
                self.write_info()
            except OSError as e:
                error = f"cannot write the results directory {self.path}: {e}"
        error = comm.bcast(error, root=0)
        if error:
            raise ScenarioError(str(self.path), "", error)

    @property
    def fields_dir(self) -> Path:
        return self.path / "fields"

    def write_info(self) -> None:
        if self.root:
            atomic_write(self.path / RUN_JSON, json.dumps(self.info, indent=2, default=str) + "\n")

    def open_probes(self, names: Sequence[str], restore: Path | None = None) -> None:
        """probes.csv, new; or ``restore``'s copy (a checkpoint's history), continued."""
        if self.root:
            self._csv = self._open("probes.csv", ["time", *names], restore)
            self._writer = csv.writer(self._csv)

    def _open(self, name: str, header: Sequence[str], restore: Path | None):
        path = self.path / name
        if restore is not None:
            shutil.copyfile(restore, path.with_name(f".{name}.restore"))
            os.replace(path.with_name(f".{name}.restore"), path)
            return open(path, "a", newline="", encoding="utf-8")
        f = open(path, "w", newline="", encoding="utf-8")
        csv.writer(f).writerow(header)
        f.flush()
        return f

    def probe_row(self, t: float, values: Sequence[float]) -> None:
        if self.root:
            self._writer.writerow([repr(float(t)), *("" if v is None else repr(float(v)) for v in values)])
            self._csv.flush()

    def open_log(self, name: str, header: Sequence[str], restore: Path | None = None) -> None:
        """A CSV file NAME.csv with one row per call of :meth:`log_row` (e.g. the steps); with
        ``restore``, that copy continued."""
        if self.root:
            f = self._open(f"{name}.csv", header, restore)
            self._logs[name] = (f, csv.writer(f))

    def log_row(self, name: str, values: Sequence) -> None:
        if self.root:
            f, writer = self._logs[name]
            writer.writerow([repr(float(v)) if isinstance(v, float) else v for v in values])
            f.flush()

    def finish(self, status: str, message: str = "", **extra) -> None:
        """Record the final status (on every rank; written by rank 0)."""
        self.info.update(extra, status=status, message=message, finished=_now())
        if self.root:
            if self._csv:
                self._csv.close()
                self._csv = None
            for f, _ in self._logs.values():
                f.close()
            self._logs.clear()
            self.write_info()


def read_info(path: Path) -> dict:
    """run.json of the results directory ``path`` (ScenarioError if there is none)."""
    try:
        info = json.loads((Path(path) / RUN_JSON).read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise ScenarioError(str(Path(path) / RUN_JSON), "", f"not a readable poroframe results "
                            f"directory: {e}") from None
    if not isinstance(info, dict):
        raise ScenarioError(str(Path(path) / RUN_JSON), "", "not a poroframe results directory: run.json "
                            f"holds a {type(info).__name__}, not a table")
    return info


def read_csv(csv_path: Path):
    """(header, rows × columns array) of a probes.csv."""
    import numpy as np

    with open(csv_path, encoding="utf-8") as f:
        header = f.readline().strip().split(",")
    return header, np.atleast_2d(np.genfromtxt(csv_path, delimiter=",", skip_header=1))


# SI prefixes offered for these units (power of ten of one unit, as a name)
_PREFIXES = {"m": {-6: "µm", -3: "mm", 0: "m"}, "m^2": {-6: "mm^2", 0: "m^2"},
             "m^3": {-9: "mm^3", 0: "m^3"}, "Pa": {0: "Pa", 3: "kPa", 6: "MPa"},
             "m^3 s": {-9: "mm^3 s", 0: "m^3 s"}}


def readable(unit: str, values) -> tuple[float, str]:
    """(factor, unit) that shows ``values`` (an array) [unit] with a convenient SI prefix."""
    import numpy as np

    finite = np.abs(values[np.isfinite(values)])
    prefixes = _PREFIXES.get(unit)
    if prefixes is None or finite.size == 0 or finite.max() == 0:
        return 1.0, unit
    power = math.floor(math.log10(finite.max()))
    best = max((p for p in prefixes if p <= power), default=min(prefixes))
    return 10.0 ** -best, prefixes[best]


def plot_series(series: Mapping[str, tuple[list[str], Any]], png_path: Path, title: str,
                units: Mapping[str, str] | None = None) -> None:
    """One panel per probe against time [s]; one line per entry of ``series`` (label ->
    (header, data) as read by :func:`read_csv`); each y axis in the probe's unit (``units``),
    with a readable SI prefix."""
    import numpy as np

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not series:
        return
    header = next(iter(series.values()))[0]
    n = len(header) - 1
    if n < 1:
        return
    cols = min(n, 3)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, 3.1 * rows), squeeze=False)
    for i, name in enumerate(header[1:]):
        ax = axes[i // cols][i % cols]
        factor, unit = readable((units or {}).get(name, ""),
                                np.concatenate([data[:, i + 1] for _, data in series.values()]))
        for label, (_, data) in series.items():
            ax.plot(data[:, 0], data[:, i + 1] * factor, lw=1.4, label=label or None)
        ax.set_title(name, fontsize=10)
        if unit:
            ax.set_ylabel(f"[{unit}]")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    if len(series) > 1:
        axes[0][0].legend(fontsize=8)
    for j in range(n, rows * cols):
        axes[j // cols][j % cols].axis("off")
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(png_path, dpi=110)
    plt.close(fig)


def plot_probes(csv_path: Path, png_path: Path, title: str, units: Mapping[str, str] | None = None) -> None:
    """The probes of one run, each in its unit."""
    plot_series({"": read_csv(csv_path)}, png_path, title, units)


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
