"""Test-only inputs of the study tests: one-cell scenarios of an analytic phase, and synthetic recordings in the format of data/ldf."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np


def one_cell_scenario(name: str, dt: float, end: float, probe: str) -> str:
    """A scenario of the test-only phase ``name`` on one cell, probing its output as ``probe``."""
    return f"""
[metadata]
name = "{name}"
[geometry]
kind = "column"
height = 1.0
width = 1.0
cells_x = 1
cells_y = 1
[phases.{name}]
[time]
dt = {dt!r}
end = {end!r}
[probes.{probe}]
quantity = "{name}"
[output]
fields = []
plot = false
"""


def write_recordings(folder: Path, t: np.ndarray, pct: np.ndarray, noise: float, copies: int, seed: int) -> None:
    """A folder of LDF recordings in the format of data/ldf: ``copies`` noisy copies of
    the curve (t ≥ 0) after a 10 s basal period at 100 %."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True)
    grid = np.arange(-10.0, t[-1] + 1e-9, 0.5)
    clean = np.where(grid < 0, 100.0, np.interp(grid, t, pct))
    with open(folder / "index.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["subject", "sex", "day", "session", "file", "baseline_pu", "n_samples", "t_start_s", "t_end_s"])
        for k in range(copies):
            name = f"subject900_day1_session{k + 1}.csv"
            w.writerow(["900", "M", 1, k + 1, name, 20.0, len(grid), grid[0], grid[-1]])
            y = clean + rng.normal(0.0, noise, len(grid))
            with open(folder / name, "w", newline="") as g:
                h = csv.writer(g)
                h.writerow(["time_s", "ldf_pu", "ldf_pct_baseline", "temperature_c"])
                for row in zip(grid, 0.2 * y, y, np.full(len(grid), 30.0)):
                    h.writerow([repr(float(v)) for v in row])
