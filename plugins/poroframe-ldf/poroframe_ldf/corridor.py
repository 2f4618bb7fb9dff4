"""The volunteers' corridor: median and interquartile range across recordings, per group."""

from __future__ import annotations

import numpy as np

from poroframe_ldf.recordings import GROUPS


def quartiles(recordings, t: np.ndarray, signal: str = "pct") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q25, median, q75) across ``recordings`` of ``signal`` at times ``t``."""
    values = np.array([np.interp(t, r.time, getattr(r, signal)) for r in recordings])
    q25, q50, q75 = np.percentile(values, [25, 50, 75], axis=0)
    return q25, q50, q75


def corridor(recordings, t: np.ndarray, signal: str = "pct") -> dict[str, np.ndarray]:
    """Median and quartiles across recordings at times ``t`` for every group."""
    out = {}
    for group, sexes in GROUPS.items():
        q25, q50, q75 = quartiles([r for r in recordings if r.sex in sexes], t, signal)
        out.update({f"{group}_q25": q25, f"{group}_median": q50, f"{group}_q75": q75})
    return out


def median_iqr(x) -> tuple[float, float]:
    """(median, interquartile range) of samples ``x``."""
    q25, q50, q75 = np.percentile(x, [25, 50, 75])
    return float(q50), float(q75 - q25)
