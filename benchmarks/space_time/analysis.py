"""The space–time report's numbers, from the committed results only.

Each run's errors against its set's reference (``metrics.errors_against``), and against the
time-corrected reference: the reference plus (the extrapolated fixed-step ladder − the ladder's rung
at the reference's tolerance). A reference that has not completed is measured against over its span.
The study's mesh-convergence table (``metrics.study_rmse``): each rung at Δt = 1 s backward Euler (the
study's time discretisation) against the finest rung at the same Δt and scheme, and each rung at the
reference's probe-controlled steps against the reference; the paper's 5.5 %, 2.2 %, 0.5 % for its
25k, 44k (locally refined) and 125k meshes are shown next to the rungs taken as theirs (``coarse``,
``refined``, L7). The cheapest configuration whose error is within TARGET_RMSE for every set.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from .runs import (HALF_TOLERANCE, PUBLISHED_RUN, Run, SETS, TIME_LADDER_RUNG, TIME_LADDER_SOLVER,
                   fixed_steps, rung_level, scheme_parts, time_ladder, time_ladder_rungs, with_tolerance)
from .metrics import (SCHEME_ORDER, errors_against, observed_ladder_order, probe_difference, renormalised,
                      resampled, study_rmse)
from .store import one_rank_name

SPACE_STEPS = (4, 3, 2, 1)      # the coarser rungs (levels below the reference) the space split uses
STUDY_RUNGS = {"coarse": 5.5, "refined": 2.2, "L7": 0.5}  # the paper's RMSE [%] of its 25k, 44k, 125k
TARGET_RMSE = 1.0              # %-points: the defaults' criterion


def cheapest_within(rows: Sequence[Mapping], sets: Sequence[int] = SETS,
                    target: float = TARGET_RMSE, key: str = "rmse") -> tuple[dict | None, list[str]]:
    """The configuration (rung, dt, scheme; its fastest rank count) with RMSE ≤ target for every set
    and the smallest total wall time over the sets; and the configurations that lack a set's result.
    ``key``: the rows' error to hold, "rmse" (against the reference) or "rmse_time_corrected"."""
    by: dict[tuple, dict[int, Mapping]] = {}
    for r in rows:
        if r.get("is_reference"):
            continue
        per = by.setdefault((r["rung"], r["dt"], r["scheme"]), {})
        if r["set"] not in per or r["wall_time_s"] < per[r["set"]]["wall_time_s"]:
            per[r["set"]] = r
    best, missing = None, []
    for config, per in sorted(by.items()):
        if any(s not in per or not np.isfinite(per[s].get(key, math.nan)) for s in sets):
            missing.append("{}_{:g}_{}".format(*config))
            continue
        if all(per[s][key] <= target for s in sets):
            wall = sum(per[s]["wall_time_s"] for s in sets)
            if best is None or wall < best["wall_time_s"]:
                best = {"rung": config[0], "dt": config[1], "scheme": config[2], "wall_time_s": wall,
                        "rmse": {s: per[s][key] for s in sets}}
    return best, missing


def halved_step_rungs(probes: Mapping, set_: int, ref: Run) -> list[str]:
    """The generated rungs other than the reference's, coarsest first, run both at the reference's
    probe tolerance and at 1/8 of it (the steps halved)."""
    tol = scheme_parts(ref.scheme)[1]
    fine = with_tolerance(ref.scheme, tol / HALF_TOLERANCE)
    rungs = sorted({k[1].split("_")[0] for k in probes if k[0] == set_ and k[1][:1] == "L"}, key=rung_level)
    return [g for g in rungs if g != ref.rung and (set_, Run(set_, g, ref.dt, fine).name) in probes
            and (set_, Run(set_, g, ref.dt, ref.scheme).name) in probes]


def scheme_change(probes: Mapping, set_: int, rung: str, dt: float, scheme: str, base: str,
                  times=None) -> dict[str, np.ndarray]:
    """ldf_pct of ``rung`` in ``scheme`` minus in ``base``, both linearly interpolated onto ``times``
    (default: the first's output times)."""
    return probe_difference(probes[set_, Run(set_, rung, dt, scheme).name], probes[set_, Run(set_, rung, dt, base).name],
                            times)


def step_change(probes: Mapping, set_: int, ref: Run, rung: str, times=None) -> dict[str, np.ndarray]:
    """ldf_pct of ``rung`` at 1/8 of the reference's tolerance minus at its tolerance (the steps halved)."""
    tol = scheme_parts(ref.scheme)[1]
    return scheme_change(probes, set_, rung, ref.dt, with_tolerance(ref.scheme, tol / HALF_TOLERANCE), ref.scheme,
                         times)


def time_corrected(probes: Mapping, set_: int, ref: Run) -> tuple[str, dict] | None:
    """The reference corrected by its time error estimated on a cheaper rung, on the reference's times:
    with the fixed-step time ladder in the asymptotic range (``ladder_extrapolation``), ref + (the
    extrapolated solution − TIME_LADDER_RUNG at the reference's scheme); else the change that halving
    the steps (tolerance / 8) makes on the finest generated rung run at both tolerances: ref + (that
    rung at TOL/8 − at TOL); (how it was made, its probes), or None without either. It holds as far
    as the time error does not depend on the mesh (``split_convergence_lines`` measures that)."""
    tol = scheme_parts(ref.scheme)[1]
    if tol is None or (set_, ref.name) not in probes:
        return None
    r = probes[set_, ref.name]
    t = np.asarray(r["time"])
    for g, _, extrapolated in reversed(ladder_extrapolations(probes, set_, ref)):     # the finest ladder first
        same = Run(set_, g, ref.dt, ref.scheme).name
        if extrapolated is None or (set_, same) not in probes:
            continue
        c = probes[set_, same]               # the fixed-step ladder's: every step halved, not only some
        change = np.interp(t, extrapolated["time"], extrapolated["ldf_pct"]) - np.interp(t, c["time"], c["ldf_pct"])
        return (f"{ref.name} + (the extrapolated fixed-step {g} − {g} at {tol:g})",
                {"time": t, "ldf_pct": np.asarray(r["ldf_pct"]) + change})
    both = halved_step_rungs(probes, set_, ref)
    if not both:
        return None
    g = both[-1]
    corrected = np.asarray(r["ldf_pct"]) + step_change(probes, set_, ref, g, t)["ldf_pct"]
    return f"{ref.name} + ({g} at {tol / HALF_TOLERANCE:g} − {g} at {tol:g})", {"time": t, "ldf_pct": corrected}


def error_rows(stats: Sequence[dict], probes: Mapping, refs: Mapping[int, Run]) -> list[dict]:
    """Every recorded run with its errors against its set's reference (NaN without one), and its
    RMSE against the time-corrected reference (``time_corrected``) where there is one."""
    corrected = {s: time_corrected(probes, s, ref) for s, ref in refs.items()}
    rows = []
    for s in sorted(stats, key=lambda s: (s["set"], s.get("cells") or 0, -s["dt"], s["scheme"], s["ranks"])):
        ref = refs.get(s["set"])
        key = (s["set"], s["name"])
        rmse = emax = rmse5 = math.nan
        if ref is not None and (s["set"], ref.name) in probes and key in probes:
            r, p = probes[s["set"], ref.name], probes[key]
            rmse, emax, _ = errors_against(r, p)
            if "ldf" in r and "ldf" in p:
                rmse5 = errors_against(renormalised(r), renormalised(p))[0]
        tc = corrected.get(s["set"])
        rmse_tc = errors_against(tc[1], probes[key])[0] if tc is not None and key in probes else math.nan
        rows.append(dict(s, rmse=rmse, max_err=emax, rmse_at5=rmse5, rmse_time_corrected=rmse_tc,
                         is_reference=ref is not None and one_rank_name(s) == ref.name))
    return rows


def mesh_table(stats: Sequence[dict], probes: Mapping, set_: int, dt: float = PUBLISHED_RUN[1],
               scheme: str = PUBLISHED_RUN[2], against: tuple[str, dict] | None = None) -> list[dict]:
    """The study's metric: each rung at one Δt and scheme (default: Δt = 1 s backward Euler, the
    study's) against the finest such rung, or against ``against`` = (its run name, its probes). The
    run measured against has no row (it would read 0 against itself), so a lone rung gives none."""
    cand = [s for s in stats if s["set"] == set_ and s["dt"] == dt and s["scheme"] == scheme
            and s.get("status") == "completed" and (set_, s["name"]) in probes]
    best = {}
    for s in cand:                                  # one row per rung: its fewest ranks
        if s["rung"] not in best or s["ranks"] < best[s["rung"]]["ranks"]:
            best[s["rung"]] = s
    cand = sorted(best.values(), key=lambda s: s.get("cells") or 0)
    if not cand:
        return []
    if against is None:
        finest = cand[-1]
        against, itself = (finest["rung"], probes[set_, finest["name"]]), finest["name"]
    else:
        itself = against[0]
    rows = []
    for s in cand:
        if s["name"] == itself:                     # the run measured against: not a row of its own
            continue
        metric, rmse, n = study_rmse(against[1], probes[set_, s["name"]])
        rows.append({"set": set_, "rung": s["rung"], "cells": s.get("cells"), "scheme": scheme, "dt": dt,
                     "study_rmse": metric, "rmse": rmse, "n": n, "paper": STUDY_RUNGS.get(s["rung"]),
                     "against": against[0]})
    return rows


def missing_runs(expected: Sequence[Run], stats: Sequence[dict]) -> tuple[list[Run], list[dict]]:
    """The planned runs without a record (a 1-rank run made on more ranks counts as there) and the
    recorded runs that failed."""
    have = {(s["set"], s["rung"], s["dt"], s["scheme"], k) for s in stats for k in {1, s.get("ranks", 1)}}
    missing = [r for r in expected if (r.set, r.rung, r.dt, r.scheme, r.ranks) not in have]
    failed = [s for s in stats if s.get("status") != "completed"]
    return missing, failed


def ladder_extrapolation(probes: Mapping, set_: int, ref: Run, rung: str = TIME_LADDER_RUNG,
                         order: float | None = None) -> tuple[list[str], dict | None, float]:
    """The fixed-step time ladder of ``ref`` on ``rung`` (``time_ladder``): each Δt against the next
    (halved), the observed order p of those differences (d_k = C·Δt_k^p: d_1/d_2 = 2^p), the Richardson
    estimate of the finest run's own error d_2/(2^p − 1) and, where p is within ORDER_SLACK of the
    scheme's order (the asymptotic range; below it none; above it with p = the scheme's order,
    conservative), the extrapolated solution u_4 + (u_4 − u_2)/(2^p − 1). A ladder of two runs has no
    order of its own: with ``order`` (another rung's, as used there) it extrapolates with that, else not.
    The differences are taken at the coarser run's step times, which the finer run has too: on other
    times the linear interpolation of each run adds an O(Δt²) error of its own (on Set3 0.213 and 0.056
    RMS on L8's times against 0.173 and 0.045). The extrapolated solution is on the reference's output
    times (the finest run's without the reference's probes), as the tables are; (the lines, that
    solution or None, the order it used or NaN)."""
    runs = [Run(set_, r.rung, r.dt, r.scheme) for r in time_ladder(ref, rung)]        # 1-rank names
    have = [(r, probes[set_, r.name]) for r in runs if (set_, r.name) in probes]
    if len(have) < 2:
        return [f"- Set{set_}, time (fixed steps): needs " + ", ".join(r.name for r in runs
                                                                       if (set_, r.name) not in probes)], None, math.nan
    lines, diffs = [], []
    for (a, pa), (b, pb) in zip(have, have[1:]):
        d, m, _ = errors_against(pa, pb)      # at the coarser run's step times, which the finer one has
        diffs.append((a.dt / b.dt, d))
        lines.append(f"- Set{set_}, time (fixed steps): {a.rung} at Δt = {a.dt:g} s against Δt = {b.dt:g} s "
                     f"({fixed_steps(ref.scheme)}, {', '.join(TIME_LADDER_SOLVER)}): RMSE {d:.3f}, max {m:.3f} (measured)")
    if not all(math.isclose(r, 2.0) for r, _ in diffs):
        return lines, None, math.nan
    if len(diffs) >= 2:
        used, why = observed_ladder_order(diffs[-2][1], diffs[-1][1], SCHEME_ORDER[scheme_parts(ref.scheme)[0]])
    elif order is not None and np.isfinite(order):
        used, why = order, (f"two runs give no order of their own: extrapolated with {TIME_LADDER_RUNG}'s, p = "
                            f"{order:.2f} (assumes this rung's time error converges as that rung's)")
    else:
        return lines, None, math.nan
    if not np.isfinite(used):
        return [*lines, f"  - {why}"], None, math.nan
    lines.append(f"  - {why}; projection (Richardson, assumes the asymptotic range): the Δt = {have[-1][0].dt:g} s "
                 f"run's own time error {diffs[-1][1] / (2.0 ** used - 1.0):.3f} %-points RMS")
    times = (probes[set_, ref.name] if (set_, ref.name) in probes else have[-1][1])["time"]
    coarse, fine = (resampled(pr, times) for _, pr in have[-2:])
    u_fine = np.asarray(fine["ldf_pct"])
    return lines, {"time": fine["time"], "ldf_pct": u_fine + (u_fine - coarse["ldf_pct"]) / (2.0 ** used - 1.0)}, used


def ladder_extrapolations(probes: Mapping, set_: int, ref: Run) -> list[tuple[str, list[str], dict | None]]:
    """Every time ladder of ``set_`` (``time_ladder_rungs``, coarsest first) as (rung, lines, extrapolated
    solution or None); the finer ladders extrapolate with TIME_LADDER_RUNG's order."""
    lines, extrapolated, order = ladder_extrapolation(probes, set_, ref)
    out = [(TIME_LADDER_RUNG, lines, extrapolated)]
    for g in time_ladder_rungs(set_)[1:]:
        lines_g, extrapolated_g, _ = ladder_extrapolation(probes, set_, ref, g, order)
        out.append((g, lines_g, extrapolated_g))
    return out
