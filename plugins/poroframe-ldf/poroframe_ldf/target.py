"""The ``ldf`` calibration target: the median and quartiles of the % of basal flow across a group of recordings (all, men, women, or listed subjects), with their per-cycle levels."""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from poroframe.core.parameter import REQUIRED, Parameter
from poroframe.errors import ScenarioError
from poroframe.studies.target import Target, TargetKind, window
from poroframe_ldf import recordings as rec
from poroframe_ldf.corridor import quartiles
from poroframe_ldf.metrics import level_errors
from poroframe_ldf.protocol import CYCLES, LEVELS, in_window

PARAMETERS = (
    Parameter("data", "-", REQUIRED, "folder of LDF recordings (index.csv + one CSV per recording), "
              "relative to the calibration file", str),
    Parameter("group", "-", "all", "recordings of the target (ignored when subjects are listed)", str,
              choices=tuple(rec.GROUPS)),
)
EXTRA = ("subjects",)
MIN_RECORDINGS = 2                  # a median with quartiles


def prepare(values: Mapping[str, Any], folder: Path, source: str, where: str) -> Mapping[str, Any]:
    """Check the data folder and the subjects before anything runs."""
    subjects = values.get("subjects", [])
    if not isinstance(subjects, list) or not all(isinstance(s, str) for s in subjects):
        raise ScenarioError(source, f"{where}.subjects", "expected a list of subject ids as strings (\"008\")")
    data = (folder / values["data"]).resolve()
    if not (data / "index.csv").is_file():
        raise ScenarioError(source, f"{where}.data", f"{data} holds no index.csv: not a folder of LDF recordings")
    recordings = rec.read(data)              # every file checked before anything runs
    known = sorted({r.subject for r in recordings})
    missing = [s for s in subjects if s not in known]
    if missing:
        raise ScenarioError(source, f"{where}.subjects",
                            f"no recordings of {', '.join(missing)} in {data}; subjects: {', '.join(known)}")
    settings = MappingProxyType({"data": data, "group": values["group"], "subjects": tuple(subjects)})
    label, chosen = _chosen(settings, recordings)
    if len(chosen) < MIN_RECORDINGS:
        key = "subjects" if subjects else "group"
        raise ScenarioError(source, f"{where}.{key}", f"the target {label} has {len(chosen)} recording"
                            f"{'s' * (len(chosen) != 1)} in {data}; a median and quartiles need at least "
                            f"{MIN_RECORDINGS}")
    return settings


def _chosen(settings: Mapping[str, Any], recordings=None):
    """(label, recordings) of the target: the listed subjects', else the group's."""
    recordings = rec.read(settings["data"]) if recordings is None else recordings
    if settings["subjects"]:
        return ("subject " + ", ".join(settings["subjects"]),
                [r for r in recordings if r.subject in settings["subjects"]])
    return settings["group"], [r for r in recordings if r.sex in rec.GROUPS[settings["group"]]]


def target_levels(recordings, t: np.ndarray, median: np.ndarray) -> dict[str, float]:
    """Each cycle's ischaemia level and hyperaemia peak that fits the window [t[0], t[-1]]: the
    median over the recordings, then the same levels of the median curve itself [%]."""
    out = {}
    for c in CYCLES:
        for condition, level in LEVELS.items():
            if in_window(condition, c, t[0], t[-1]):
                out[f"{condition} {c + 1}"] = float(np.median([level(r.time, r.pct, c) for r in recordings]))
    for name in list(out):
        condition, c = name.split()
        out[f"{name} of the median curve"] = LEVELS[condition](t, median, int(c) - 1)
    return out


def build(settings: Mapping[str, Any], start: float, end: float, source: str) -> Target:
    """The median and quartiles of the chosen recordings' % of basal on their common 0.5 s grid
    over the window [start, end] s (from the first load ramp)."""
    label, chosen = _chosen(settings)
    t = window(rec.grid(chosen), start, end, source)
    q25, q50, q75 = quartiles(chosen, t)
    return Target(label, len(chosen), t, q50, q25, q75, target_levels(chosen, t, q50),
                  what=f"the median LDF of {label} ({len(chosen)} recordings)", axis="LDF [% of basal]")


def metrics(t: np.ndarray, y: np.ndarray, target: Target) -> dict[str, float]:
    """The simulated per-cycle levels and their errors against the target's."""
    return level_errors(t, y, target.levels)


LDF = TargetKind("ldf", "median LDF curve (% of basal) of a group of the volunteers' recordings",
                 PARAMETERS, EXTRA, "ldf_pct", prepare, build, metrics)
