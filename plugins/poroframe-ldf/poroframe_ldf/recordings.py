"""Reading a folder of LDF recordings in the format of ``data/ldf`` (``index.csv`` + one 2 Hz CSV per recording, t = 0 at the first load ramp), every file checked: columns, rows, numbers."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poroframe.errors import ScenarioError

GROUPS = {"all": ("M", "F"), "men": ("M",), "women": ("F",)}     # group -> the sexes in it
SEXES = ("M", "F")
INDEX_COLUMNS = ("subject", "sex", "day", "session", "file", "baseline_pu")
INDEX_OPTIONAL = ("n_samples", "t_start_s", "t_end_s")            # informative, not read
SIGNAL_COLUMNS = ("time_s", "ldf_pu", "ldf_pct_baseline")
SIGNAL_OPTIONAL = ("temperature_c",)


@dataclass(frozen=True)
class Recording:
    """One recording: who, when, the basal flow, and the signal over time."""

    subject: str
    sex: str
    day: int
    session: int
    baseline_pu: float
    time: np.ndarray        # s
    pu: np.ndarray          # AU
    pct: np.ndarray         # % of basal (the recordings' ldf_pct_baseline = 100·ldf_pu/baseline_pu)
    file: str = ""          # the CSV file it was read from


@dataclass(frozen=True)
class Entry:
    """One row of ``index.csv`` (``line``: its 1-based line)."""

    subject: str
    sex: str
    day: int
    session: int
    file: str
    baseline_pu: float
    line: int


def _rows(path: Path, required: tuple[str, ...], optional: tuple[str, ...]) -> list[tuple[int, dict]]:
    """(1-based line, {column: text}) of every row of a CSV file whose header holds the
    ``required`` columns and no others than ``optional``; refused naming the file and line."""
    def bad(message: str, line: int = 0) -> ScenarioError:
        return ScenarioError(str(path) + (f", line {line}" if line else ""), "", message)

    allowed = ", ".join(required + optional)
    if not path.is_file():
        raise bad("no such file" + (" (listed in index.csv)" if path.name != "index.csv" else ""))
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:   # a BOM of a spreadsheet export
            reader = csv.reader(f)
            header = [c.strip() for c in next(reader, [])]
            rows = [(reader.line_num, row) for row in reader if row]
    except (UnicodeDecodeError, csv.Error) as e:
        raise bad(f"not a CSV text file ({e})") from None
    if not any(header):
        raise bad(f"the file is empty: expected a header line with the columns {allowed}")
    missing = [c for c in required if c not in header]
    if missing:
        raise bad(f"missing column{'s' * (len(missing) > 1)} {', '.join(missing)} (the header holds "
                  f"{', '.join(header)}); columns: {allowed}", 1)
    extra = [c for c in header if c not in required + optional]
    if extra or len(set(header)) != len(header):
        raise bad(f"unknown or repeated column {', '.join(extra) or header}; allowed columns: {allowed}", 1)
    for line, row in rows:
        if len(row) != len(header):
            raise bad(f"{len(row)} values where the header has {len(header)} columns", line)
    if not rows:
        raise bad(f"no data rows after the header (columns {allowed})")
    return [(line, dict(zip(header, (c.strip() for c in row)))) for line, row in rows]


def _number(path: Path, line: int, column: str, text: str, kind=float):
    """``text`` as a finite number of ``kind``; refused naming the file, line and column."""
    try:
        value = kind(text)
        if math.isfinite(value):
            return value
    except ValueError:
        pass
    raise ScenarioError(f"{path}, line {line}", "", f"column {column}: {text!r} is not a finite "
                        f"{'number' if kind is float else 'integer'}")


def index(folder: Path) -> list[Entry]:
    """The rows of ``folder/index.csv``, checked (columns, sexes, numbers, listed files)."""
    path = Path(folder) / "index.csv"
    if not path.is_file():
        raise ScenarioError(str(folder), "", "no index.csv: not a folder of LDF recordings")
    out = []
    for line, row in _rows(path, INDEX_COLUMNS, INDEX_OPTIONAL):
        if row["sex"] not in SEXES:
            raise ScenarioError(f"{path}, line {line}", "", f"column sex: {row['sex']!r}; allowed: M or F")
        if not row["subject"] or not row["file"]:
            raise ScenarioError(f"{path}, line {line}", "", "columns subject and file must not be empty")
        baseline = _number(path, line, "baseline_pu", row["baseline_pu"])
        if baseline <= 0:
            raise ScenarioError(f"{path}, line {line}", "", f"column baseline_pu: {baseline!r} must be > 0")
        out.append(Entry(row["subject"], row["sex"], _number(path, line, "day", row["day"], int),
                         _number(path, line, "session", row["session"], int), row["file"], baseline, line))
    return out


def _signal(path: Path) -> dict[str, np.ndarray]:
    """The columns of one recording, checked: finite numbers, times increasing."""
    rows = _rows(path, SIGNAL_COLUMNS, SIGNAL_OPTIONAL)
    columns = {c: np.array([_number(path, line, c, row[c]) for line, row in rows]) for c in SIGNAL_COLUMNS}
    steps = np.diff(columns["time_s"])
    if (steps <= 0).any():
        line = rows[int(np.argmax(steps <= 0)) + 1][0]
        raise ScenarioError(f"{path}, line {line}", "", "column time_s: times must increase")
    return columns


def read(folder: Path) -> list[Recording]:
    """Every recording listed in ``folder/index.csv``."""
    folder = Path(folder)
    out = []
    for e in index(folder):
        d = _signal(folder / e.file)
        out.append(Recording(e.subject, e.sex, e.day, e.session, e.baseline_pu, d["time_s"], d["ldf_pu"],
                             d["ldf_pct_baseline"], str(folder / e.file)))
    return out


def subjects(folder: Path) -> list[str]:
    """The subject ids listed in ``folder/index.csv``, sorted."""
    return sorted({e.subject for e in index(folder)})


def grid(recordings, step: float = 0.5) -> np.ndarray:
    """Times covered by every recording, every ``step`` s."""
    start = max(r.time[0] for r in recordings)
    end = min(r.time[-1] for r in recordings)
    return np.arange(np.ceil(start / step) * step, end + 1e-9, step)
