"""Jumps of a probe after a long step (the updated geometry's lag; docs/solvers.md, geometry_iterations).

    python3 -m benchmarks.step_jumps RUN/probes.csv [--probe ldf_pct] [--after 100] [--short 0.15]

For each accepted step shorter than ``--short`` times the step before it (after t = ``--after`` s;
not where the long step ends on a point of a load curve of the run's ``scenario.toml``, where the
loading's slope changes and a trend means nothing):
the probe's change over the short step, against the change over the long step and against the
long step's slope times the short step's length. A time integration without a jump gives the
second ratio near 1 (the trend); the published updated geometry gave a median 4.9 (Set3 on L3,
backward Euler, benchmarks/results/space_time_findings.md). Plain numpy: runs without the
environment.
"""

from __future__ import annotations

import argparse
import csv
import tomllib
from pathlib import Path

import numpy as np


def read(path: Path, probe: str) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], probe) of the rows of ``path`` where the probe has a value."""
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get(probe, "") != ""]
    return np.array([float(r["time"]) for r in rows]), np.array([float(r[probe]) for r in rows])


def curve_points(scenario: Path) -> np.ndarray:
    """The times [s] of every point of every curve of a run's scenario (empty without the file)."""
    if not scenario.is_file():
        return np.zeros(0)
    curves = tomllib.loads(scenario.read_text()).get("curves", {})
    return np.array(sorted({float(p[0]) for c in curves.values() for p in c.get("points", [])}))


def jumps(t: np.ndarray, y: np.ndarray, after: float = 100.0, short: float = 0.15,
          kinks: np.ndarray = np.zeros(0)) -> np.ndarray:
    """Rows (t, Δt_long, Δt_short, change over the long step, change over the short step, the long
    step's slope × Δt_short) of every short step following a long one after ``after`` s whose
    long step does not end on one of ``kinks`` [s]."""
    dt, dy = np.diff(t), np.diff(y)
    at_kink = np.array([np.any(np.abs(kinks - x) < 1e-6 * max(1.0, abs(x))) for x in t[1:-1]], dtype=bool)
    i = np.nonzero((dt[1:] < short * dt[:-1]) & (t[1:-1] > after) & ~at_kink)[0] + 1
    return np.column_stack([t[i], dt[i - 1], dt[i], dy[i - 1], dy[i], dy[i - 1] / dt[i - 1] * dt[i]])


def summary(rows: np.ndarray) -> dict[str, float]:
    """The medians of |short change| / |long change| and of |short change| / |slope × Δt_short|."""
    if not len(rows):
        return {"pairs": 0, "of_long_change": float("nan"), "of_trend": float("nan"), "dt_ratio": float("nan")}
    with np.errstate(divide="ignore", invalid="ignore"):
        return {"pairs": len(rows),
                "of_long_change": float(np.median(np.abs(rows[:, 4]) / np.abs(rows[:, 3]))),
                "of_trend": float(np.median(np.abs(rows[:, 4]) / np.abs(rows[:, 5]))),
                "dt_ratio": float(np.median(rows[:, 2] / rows[:, 1]))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("probes", type=Path)
    p.add_argument("--probe", default="ldf_pct")
    p.add_argument("--after", type=float, default=100.0)
    p.add_argument("--short", type=float, default=0.15)
    a = p.parse_args(argv)
    s = summary(jumps(*read(a.probes, a.probe), a.after, a.short, curve_points(a.probes.parent / "scenario.toml")))
    print(f"{a.probes}: {s['pairs']} short steps after long ones; median change over the short step "
          f"{s['of_long_change']:.3f} x the long step's, {s['of_trend']:.2f} x its trend "
          f"(median length ratio {s['dt_ratio']:.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
