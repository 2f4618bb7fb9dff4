"""Fit metrics of a simulated LDF curve against the volunteers: RMSE, time inside the IQR band, and the per-cycle levels."""

from __future__ import annotations

import numpy as np

from poroframe_ldf.protocol import CYCLES, RELEASES, hyperaemia, ischaemia, LEVELS


def fit_metrics(t_sim, ldf_pct, t, median, q25, q75) -> dict[str, float]:
    """RMSE [%-points] against the median and the fraction of time inside the IQR band, on the
    experimental grid restricted to the simulated interval (t ≥ 0)."""
    mask = (t >= max(0.0, t_sim[0])) & (t <= t_sim[-1])
    sim = np.interp(t[mask], t_sim, ldf_pct)
    return {"rmse_pct_points": float(np.sqrt(np.mean((sim - median[mask]) ** 2))),
            "fraction_in_iqr": float(np.mean((sim >= q25[mask]) & (sim <= q75[mask])))}


def cycle_levels(ts, ldf) -> dict[str, float]:
    """Each cycle's ischaemia level and hyperaemia peak [%] of a simulated curve (NaN for a peak
    after the simulated end)."""
    out = {}
    for c in CYCLES:
        out[f"ischaemia_{c + 1}_pct"] = ischaemia(ts, ldf, c)
        out[f"hyperaemia_{c + 1}_pct"] = hyperaemia(ts, ldf, c) if ts[-1] >= RELEASES[c][0] else float("nan")
    return out


def level_errors(t, y, levels: dict) -> dict[str, float]:
    """A simulated curve's level of every named target level ("ischaemia 1", … and "… of the
    median curve"), and its error [%-points] against it."""
    out = {}
    for name, level in levels.items():
        kind, c, *of_median = name.split(maxsplit=2)
        sim = LEVELS[kind](t, y, int(c) - 1)
        if of_median:
            out[f"{kind}_{c}_error_vs_median_curve_pct_points"] = sim - level
        else:
            out[f"{kind}_{c}_pct"] = sim
            out[f"{kind}_{c}_error_pct_points"] = sim - level
    return out
