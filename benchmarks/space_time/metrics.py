"""Errors between probe series, observed orders and Richardson projections (numpy only).

Errors: each run's ldf_pct linearly interpolated (np.interp) onto the reference's output times
t ≥ 5 s (the end of the stabilisation, where ldf_pct = 100 by definition) to the end; RMSE =
sqrt(mean e²) and max |e| [%-points]. The study's mesh-convergence metric (Lavigne et al. §2.6):
RMSE_study = (1/N)·sqrt(Σ e²) over the first 150 s of the experiment (t ∈ [5, 155] s here: the
protocol is shifted by the 5 s stabilisation), sampled every second as the study's outputs were
(N = 151).
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

SCHEME_ORDER = {"backward_euler": 1, "bdf2": 2}
ORDER_SLACK = 0.5       # an observed order within this of the scheme's: the asymptotic range, extrapolated;
                        # below it, none; above it, with the scheme's order (conservative; Set1's ladder: p = 2.82)
T_STABILISATION = 5.0          # s: ldf_pct is relative to its value here
STUDY_WINDOW = (5.0, 155.0)    # s: the study's "first 150 s of the experiment"
STUDY_SPACING = 1.0            # s: its outputs (Δt = 1 s), where its metric sums


def observed_order(d_a: float, d_b: float, r_a: float, r_b: float) -> float:
    """The order p with (r_a^p − 1)/(r_b^p − 1) = d_a/d_b: d_a, d_b the differences of two coarser
    runs from a finest one whose sizes are r_a > r_b > 1 times the finest's, if each error is C·h^p
    (Richardson). NaN when no p in (0.05, 8) fits (not in the asymptotic range)."""
    if not (r_a > r_b > 1.0 and d_a > 0.0 and d_b > 0.0):
        return math.nan
    target = d_a / d_b

    def g(p):
        return (r_a ** p - 1.0) / (r_b ** p - 1.0) - target

    lo, hi = 0.05, 8.0          # g increases with p: from ≈ ln r_a/ln r_b to (r_a/r_b)^p
    if g(lo) > 0 or g(hi) < 0:
        return math.nan
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if g(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


def richardson_error(d_a: float, r_a: float, p: float) -> float:
    """The finest run's own error estimated from its difference d_a to a run r_a times coarser, at
    order p: d_a/(r_a^p − 1). Halving its sizes would change it by this × (1 − 2^-p)."""
    return d_a / (r_a ** p - 1.0) if np.isfinite(p) and p > 0 else math.nan


def errors_against(ref: Mapping[str, np.ndarray], run: Mapping[str, np.ndarray], quantity: str = "ldf_pct",
                   t_from: float = T_STABILISATION, t_to: float = math.inf) -> tuple[float, float, int]:
    """(RMSE, max |e|, N) of ``quantity``: the run linearly interpolated onto the reference's times
    in [t_from, t_to]; NaN when the run does not cover them."""
    t = np.asarray(ref["time"])
    keep = (t >= t_from - 1e-9) & (t <= t_to + 1e-9)
    tk = t[keep]
    rt = np.asarray(run["time"])
    if tk.size == 0 or rt.size == 0 or rt[0] > tk[0] + 1e-9 or rt[-1] < tk[-1] - 1e-9:
        return math.nan, math.nan, 0
    e = np.interp(tk, rt, np.asarray(run[quantity])) - np.asarray(ref[quantity])[keep]
    return float(np.sqrt(np.mean(e ** 2))), float(np.max(np.abs(e))), int(tk.size)


def renormalised(run: Mapping[str, np.ndarray], t_ref: float = T_STABILISATION) -> dict[str, np.ndarray]:
    """The run with ldf_pct = 100·ldf/ldf(t_ref), ldf(t_ref) linearly interpolated in time (the same as
    reported when a step ends at t_ref); times before t_ref dropped."""
    t, ldf = np.asarray(run["time"]), np.asarray(run["ldf"])
    keep = t > t_ref + 1e-9
    return {"time": np.r_[t_ref, t[keep]], "ldf_pct": np.r_[100.0, 100.0 * ldf[keep] / np.interp(t_ref, t, ldf)]}


def study_rmse(ref: Mapping[str, np.ndarray], run: Mapping[str, np.ndarray], quantity: str = "ldf_pct",
               window: tuple[float, float] = STUDY_WINDOW, spacing: float = STUDY_SPACING) -> tuple[float, float, int]:
    """The study's metric (1/N)·sqrt(Σ(LDF − LDF_ref)²) over the window, sampled every ``spacing`` s
    (its Δt = 1 s outputs; both runs linearly interpolated there, so that a run with other steps is
    sampled as the study's were): (metric, plain RMSE = metric·sqrt(N), N); NaN when a run does not
    cover the window."""
    grid = np.arange(window[0], window[1] + 1e-9, spacing)
    rt, ft = np.asarray(run["time"]), np.asarray(ref["time"])
    if grid.size == 0 or min(rt[0], ft[0]) > grid[0] + 1e-9 or min(rt[-1], ft[-1]) < grid[-1] - 1e-9:
        return math.nan, math.nan, 0
    e = np.interp(grid, rt, np.asarray(run[quantity])) - np.interp(grid, ft, np.asarray(ref[quantity]))
    rmse = float(np.sqrt(np.mean(e ** 2)))
    return rmse / math.sqrt(grid.size), rmse, int(grid.size)


def probe_difference(f: Mapping, c: Mapping, times=None) -> dict[str, np.ndarray]:
    """ldf_pct of ``f`` minus of ``c``, both linearly interpolated onto ``times`` (default: ``f``'s)."""
    t = np.asarray(f["time"] if times is None else times)
    return {"time": t, "ldf_pct": np.interp(t, f["time"], f["ldf_pct"]) - np.interp(t, c["time"], c["ldf_pct"])}


def observed_ladder_order(d1: float, d2: float, order: int) -> tuple[float, str]:
    """The order a ladder extrapolates with, from its last two differences d1, d2 (Δt halved between
    them), and what it is: log2(d1/d2) within ORDER_SLACK of the scheme's ``order``; ``order`` where the
    observed one is far above it (pre-asymptotic, or a coarsest run spoilt by something else: it
    overstates the finest run's error, conservative as GCI's min(p, formal)); NaN where it is below or
    there is none."""
    p = math.log2(d1 / d2) if d1 > 0 and d2 > 0 else math.nan
    if not (np.isfinite(p) and p > 0):
        return math.nan, f"no observed order (the differences do not shrink: {d1:.3f}, {d2:.3f})"
    if p < order - ORDER_SLACK:
        return math.nan, (f"observed order p = {p:.2f}, below the scheme's {order} (− {ORDER_SLACK:g}): not in the "
                          "asymptotic range, so no extrapolation")
    if p > order + ORDER_SLACK:
        return float(order), (f"observed order p = {p:.2f}, above the scheme's {order} (+ {ORDER_SLACK:g}): "
                              f"extrapolated with {order}, which overstates the finest run's error (conservative)")
    return p, f"observed order p = {p:.2f}"


def resampled(p: Mapping[str, np.ndarray], times) -> dict[str, np.ndarray]:
    """ldf_pct of ``p`` linearly interpolated onto ``times`` [s] (those within its span)."""
    rt = np.asarray(p["time"])
    t = np.asarray(times, dtype=float)
    t = t[(t >= rt[0] - 1e-9) & (t <= rt[-1] + 1e-9)]
    return {"time": t, "ldf_pct": np.interp(t, rt, np.asarray(p["ldf_pct"]))}


def pareto_front(points: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """The (wall time, error) points that no faster point beats in error, by increasing wall time."""
    front, best = [], math.inf
    for w, e in sorted(points):
        if e < best:
            front.append((w, e))
            best = e
    return front
