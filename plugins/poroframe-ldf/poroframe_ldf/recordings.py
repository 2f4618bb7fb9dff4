"""Reading a folder of LDF recordings in the format of ``data/ldf`` (``index.csv`` + one 2 Hz CSV per recording, t = 0 at the first load ramp)."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poroframe.errors import ScenarioError

GROUPS = {"all": ("M", "F"), "men": ("M",), "women": ("F",)}     # group -> the sexes in it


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


def read(folder: Path) -> list[Recording]:
    """Every recording listed in ``folder/index.csv``."""
    folder = Path(folder)
    index = folder / "index.csv"
    if not index.is_file():
        raise ScenarioError(str(folder), "", "no index.csv: not a folder of LDF recordings")
    out = []
    with open(index, newline="") as f:
        for row in csv.DictReader(f):
            d = np.genfromtxt(folder / row["file"], delimiter=",", names=True)
            out.append(Recording(row["subject"], row["sex"], int(row["day"]), int(row["session"]),
                                 float(row["baseline_pu"]), d["time_s"], d["ldf_pu"], d["ldf_pct_baseline"]))
    return out


def subjects(folder: Path) -> list[str]:
    """The subject ids listed in ``folder/index.csv``, sorted."""
    with open(Path(folder) / "index.csv", newline="") as f:
        return sorted({row["subject"] for row in csv.DictReader(f)})


def grid(recordings, step: float = 0.5) -> np.ndarray:
    """Times covered by every recording, every ``step`` s."""
    start = max(r.time[0] for r in recordings)
    end = min(r.time[-1] for r in recordings)
    return np.arange(np.ceil(start / step) * step, end + 1e-9, step)
