"""The quantity of interest of a sensitivity study: a probe of each run reduced over a time window."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from poroframe.core.parameter import REQUIRED, Parameter
from poroframe.errors import ScenarioError
from poroframe.studies.batch import status_of

# reduce name -> (times [s], values, base run's (times, values)) -> the quantity
REDUCERS = {
    "mean": lambda t, y, base: np.mean(y),
    "min": lambda t, y, base: np.min(y),
    "max": lambda t, y, base: np.max(y),
    "final": lambda t, y, base: y[-1],
    "mean_ratio": lambda t, y, base: np.mean(y / np.interp(t, *base)),
}
QUANTITY = (
    Parameter("probe", "-", REQUIRED, "probe (column of probes.csv)", str),
    Parameter("reduce", "-", "mean", "over the time window: mean, min, max, final, or mean_ratio "
              "(mean of the curve divided by the base run's curve, the study's Var)", str,
              choices=tuple(REDUCERS)),
    Parameter("start", "s", -math.inf, "window start", float),
    Parameter("end", "s", math.inf, "window end", float),
)


def probe_curve(study, run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """(times [s], values) of the study's probe in a run's probes.csv."""
    from poroframe.run.output import read_csv

    probe = study.quantities[study.quantity]["probe"]
    header, data = read_csv(run_dir / "probes.csv")
    if probe not in header:
        raise ScenarioError(str(study.source), f"quantities.{study.quantity}.probe",
                            f"no probe {probe!r} in the runs; probes: {', '.join(header[1:])}")
    return data[:, 0], data[:, header.index(probe)]


def needs_base(study) -> bool:
    """Whether the quantity divides by the base run's curve."""
    return study.quantities[study.quantity]["reduce"] == "mean_ratio"


def base_curve(study, run_dir: Path):
    """The base run's finite (times, values), read once for ``mean_ratio``; None otherwise."""
    if not needs_base(study):
        return None
    if status_of(run_dir) != "completed":
        raise ScenarioError(str(run_dir), "", "the base run (sample 0) did not complete: the "
                            "mean_ratio quantity needs its curve")
    tb, yb = probe_curve(study, run_dir)
    return tb[np.isfinite(yb)], yb[np.isfinite(yb)]


def quantity(study, run_dir: Path, base) -> float:
    """The study's quantity of one completed run (NaN if it did not complete); ``base`` is the
    base run's (times, values) for ``mean_ratio``."""
    if status_of(run_dir) != "completed":
        return math.nan
    q = study.quantities[study.quantity]
    t, y = probe_curve(study, run_dir)
    keep = (t >= q["start"]) & (t <= q["end"]) & np.isfinite(y)
    return float(REDUCERS[q["reduce"]](t[keep], y[keep], base))
