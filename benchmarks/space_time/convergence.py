"""The space–time report's lines on the reference's own error.

Against its half-resolution run, and split: in space, the rungs 1–4 levels coarser at its tolerance
and a finer rung where one has run (observed order, Richardson projection); in time, a cheap rung at
its tolerance and at 1/8 of it (the steps halved), the fixed-step time ladders, and how much of each
time change depends on the mesh.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from .runs import (BOTH_FIELDS, FIXED_POINT_RUNGS, HALF_TOLERANCE, Run, TIME_LADDER_RUNG, TIME_LADDERS, coarser, fixed_steps,
                   half_resolution, rung_below, rung_level, scheme_parts, time_ladder_rungs, with_fields,
                   with_tolerance)
from .metrics import T_STABILISATION, errors_against, observed_order, probe_difference, richardson_error
from .analysis import SPACE_STEPS, halved_step_rungs, ladder_extrapolations, step_change


def convergence_lines(probes: Mapping, refs: Mapping[int, Run]) -> list[str]:
    """The reference against the run with half its resolution in space (3 levels coarser) and time;
    with the runs 1 and 2 levels coarser (``coarser``) also the observed order of the difference and
    the Richardson projection of the reference's own error and of the change on halving it."""
    lines = []
    for s, ref in sorted(refs.items()):
        if rung_level(ref.rung) is None:
            continue
        half = half_resolution(ref)
        if (s, ref.name) not in probes or (s, half.name) not in probes:
            lines.append(f"- Set{s}: needs {ref.name} and {half.name}")
            continue
        rmse, emax, _ = errors_against(probes[s, ref.name], probes[s, half.name])
        ok = "meets" if rmse < 0.2 else "does NOT meet"
        lines.append(f"- Set{s}: {half.name} against {ref.name}: RMSE {rmse:.3f}, max {emax:.3f} %-points "
                     f"({ok} the < 0.2 %-point criterion)")
        if scheme_parts(ref.scheme)[1] is None:
            continue
        for k in (2, 1):
            mid = coarser(ref, k)
            if (s, mid.name) not in probes:
                lines.append(f"  - the observed order needs {mid.name} too")
                continue
            d_k = errors_against(probes[s, ref.name], probes[s, mid.name])[0]
            p = observed_order(rmse, d_k, 2.0, 2.0 ** (k / 3))
            e = richardson_error(rmse, 2.0, p)
            lines.append(f"  - {mid.name} against {ref.name}: RMSE {d_k:.3f}; observed order of the space–time "
                         f"difference (with {half.name}) p = {p:.2f}; projection (Richardson, assumes the "
                         f"asymptotic range): the reference's own error {e:.3f}, the change on halving its "
                         f"sizes and steps {e * (1 - 2.0 ** -p):.3f} %-points RMS")
    return lines


def split_convergence_lines(probes: Mapping, refs: Mapping[int, Run], criterion: float = 0.2,
                            partials: Mapping | None = None, newton: Mapping | None = None,
                            increment: Mapping | None = None, capped: Mapping | None = None) -> list[str]:
    """The change of a probe-controlled reference on halving its sizes and its steps, split: in space,
    the runs 1–4 levels coarser at the reference's own tolerance (the two finest of them give the observed
    order p and the Richardson projection of the change on halving the sizes, e·(1 − 2^-p)), and the
    rung one level finer (``finer_rung_lines``; from ``partials`` while it is interrupted); in time,
    measured on a cheaper rung run at the reference's tolerance and at 1/8 of it (Δt ∝ TOL^(1/3): the
    steps halved), taken as independent of the mesh. Their sum bounds the change of both halved
    (triangle inequality); with the finer rung completed, its projection is the space part. The
    fixed-step time ladder (``time_ladder_lines``) gives the time part without probe control's
    caveats: the reference's own time error estimated against the extrapolated fixed-step solution.
    ``newton`` (``store.newton_checks``) adds the ladder rung's controlled runs solved tighter
    (``newton_lines``), ``increment`` the same runs solved with the increment test, ``capped`` those with
    their steps capped too (``store.capped_checks``; a verdict only where the cap is halved with the
    tolerance, so that the steps are halved where ldf_pct is quiet too)."""
    lines = []
    for s, ref in sorted(refs.items()):
        tol = scheme_parts(ref.scheme)[1]
        lvl = rung_level(ref.rung)
        if tol is None or lvl is None or (s, ref.name) not in probes:
            continue
        r = probes[s, ref.name]
        space = {k: errors_against(r, probes[s, c.name])[0] for k in SPACE_STEPS
                 if (s, (c := rung_below(ref, k)).name) in probes}
        for k, d in sorted(space.items(), reverse=True):
            lines.append(f"- Set{s}, space: {ref.rung[0]}{lvl - k} at the reference's tolerance {tol:g} against it: RMSE {d:.3f}")
        change_space = math.nan
        if len(space) >= 2:
            (kb, db), (ka, da) = sorted(space.items())[:2]          # the two finest: nearest the asymptote
            p = observed_order(da, db, 2.0 ** (ka / 3), 2.0 ** (kb / 3))
            e = richardson_error(da, 2.0 ** (ka / 3), p)
            change_space = e * (1 - 2.0 ** -p) if np.isfinite(p) else math.nan
            lines.append(f"  - observed order p = {p:.2f} ({ref.rung[0]}{lvl - ka}, {ref.rung[0]}{lvl - kb}); projection (Richardson, assumes the "
                         f"asymptotic range): the reference's space error {e:.3f}, the change on halving its sizes "
                         f"{change_space:.3f} %-points RMS")
        elif space:
            lines.append("  - the observed order needs a second coarser rung at the same tolerance")
        finer, change_finer = finer_rung_lines(probes, partials or {}, s, ref)
        lines += finer
        if np.isfinite(change_finer):
            change_space = change_finer
        fine = with_tolerance(ref.scheme, tol / HALF_TOLERANCE)
        pairs = [(g, errors_against(probes[s, Run(s, g, ref.dt, fine).name], probes[s, Run(s, g, ref.dt, ref.scheme).name])[0])
                 for g in halved_step_rungs(probes, s, ref)]
        change_time = pairs[-1][1] if pairs else math.nan          # on the finest such rung
        for g, d in pairs:
            lines.append(f"- Set{s}, time: {g} at tolerance {tol:g} against {g} at {tol / HALF_TOLERANCE:g} (the steps "
                         f"halved): RMSE {d:.3f} (measured)")
        if not pairs:
            lines.append(f"- Set{s}, time: needs a rung run at tolerances {tol:g} and {tol / HALF_TOLERANCE:g}")
        if len(pairs) >= 2:          # does the time error depend on the mesh? (the change's change)
            (ga, _), (gb, _) = pairs[-2], pairs[-1]
            dd = errors_against(step_change(probes, s, ref, gb), step_change(probes, s, ref, ga))[0]
            lines.append(f"  - the change on halving the steps, {ga} against {gb}: RMSE {dd:.3f} (how much the time "
                         "error depends on the mesh)")
        if np.isfinite(change_space) and np.isfinite(change_time):
            lines.append(criterion_line(s, "the reference", change_space, change_time, criterion))
        finest = with_tolerance(ref.scheme, tol / HALF_TOLERANCE ** 2)     # the halved steps halved again
        again = [(g, errors_against(probes[s, Run(s, g, ref.dt, finest).name], probes[s, Run(s, g, ref.dt, fine).name])[0])
                 for g, _ in pairs if (s, Run(s, g, ref.dt, finest).name) in probes]
        for g, d in again:
            lines.append(f"- Set{s}, time: {g} at tolerance {tol / HALF_TOLERANCE:g} against {g} at "
                         f"{tol / HALF_TOLERANCE ** 2:g} (the halved steps halved again): RMSE {d:.3f} (measured; the "
                         "change on halving the time-corrected reference's steps)")
        if np.isfinite(change_space) and again:
            lines.append(criterion_line(s, "the time-corrected reference", change_space, again[-1][1], criterion))
        ladder_lines, time_error = time_ladder_lines(probes, s, ref)
        lines += (ladder_lines + both_estimates_lines(probes, s, ref) + fixed_step_lines(probes, s, ref)
                  + fixed_step_halving_lines(probes, s, ref))
        if np.isfinite(change_space) and np.isfinite(time_error):
            lines.append(criterion_line(s, "the reference (time part: its time error from the fixed-step ladder)",
                                        change_space, time_error, criterion))
        lines += newton_lines(probes, newton or {}, s, ref, change_space, criterion)
        lines += newton_lines(probes, increment or {}, s, ref, change_space, criterion, INCREMENT_HOW)
        lines += newton_lines(probes, capped or {}, s, ref, change_space, criterion, CAPPED_HOW)
    return lines


INCREMENT_HOW = "solved with the increment test"
CAPPED_HOW = "solved with the increment test, its steps capped"


def newton_lines(probes: Mapping, newton: Mapping, set_: int, ref: Run, space: float, criterion: float,
                 how: str = "solved tighter") -> list[str]:
    """TIME_LADDER_RUNG's probe-controlled runs at ``ref``'s tolerance, /8 and /64 repeated with Newton
    solved otherwise, as ``how`` says (``newton``: (set, name) → (probes, Newton options)): each against its run at the
    reference's options (the error of stopping each step's solve, which adds up over the steps) and
    against the extrapolated fixed-step solution (whose ladder is solved as tight); with /8 and /64, the
    change on halving the halved steps again at those options and the verdict on the time-corrected
    reference with it: that reference is corrected by the tight ladder, so this is its steps' change
    without the solves' error. Empty without such runs."""
    tol = scheme_parts(ref.scheme)[1]
    if tol is None:
        return []
    g = TIME_LADDER_RUNG
    extrapolated = next((ex for rung, _, ex in ladder_extrapolations(probes, set_, ref) if rung == g), None)
    lines, tight = [], {}
    for k in range(3):
        run = Run(set_, g, ref.dt, with_tolerance(ref.scheme, tol / HALF_TOLERANCE ** k))
        if (set_, run.name) not in newton:
            continue
        p, options = newton[set_, run.name]
        tight[k] = (p, options.get("dt_max"))
        parts = []
        if (set_, run.name) in probes:
            d, m, _ = errors_against(probes[set_, run.name], p)
            parts.append(f"against its run at the reference's options: RMSE {d:.3f}, max {m:.3f}")
        if extrapolated is not None:
            d, m, _ = errors_against(extrapolated, p)
            parts.append(f"against the extrapolated solution: RMSE {d:.3f}, max {m:.3f}")
        solved = ", ".join(f"{k_} {v:g}" for k_, v in sorted(options.items())) or "options not recorded"
        lines.append(f"- Set{set_}, Newton: {g} at tolerance {tol / HALF_TOLERANCE ** k:g} {how} ({solved}): "
                     + ("; ".join(parts) or "nothing to compare with") + " (measured)")
    if 1 not in tight or 2 not in tight:
        return lines
    (p1, cap1), (p2, cap2) = tight[1], tight[2]
    if cap1 is not None and (cap2 is None or abs(cap2 - cap1 / 2) > 1e-9 * cap1):
        caps = ", ".join("no cap" if c is None else f"{c:g} s" for c in (cap1, cap2))
        lines.append(f"  - the halved steps halved again: no verdict, the caps ({caps}) are not halved with the tolerance")
        return lines
    d = errors_against(p2, p1)[0]
    lines.append(f"  - the halved steps halved again ({tol / HALF_TOLERANCE:g} → {tol / HALF_TOLERANCE ** 2:g}) at "
                 f"those options: RMSE {d:.3f} (measured; the time-corrected reference's steps' change without the "
                 "solves' error)")
    if np.isfinite(space):
        what = ("solved as tight as the fixed-step ladder that corrects it" if how == "solved tighter"
                else f"{how}, without the error that adds up over the steps")
        lines.append(criterion_line(set_, f"the time-corrected reference (its steps' change {what})", space, d, criterion))
    return lines


def time_ladder_lines(probes: Mapping, set_: int, ref: Run) -> tuple[list[str], float]:
    """``ladder_extrapolations``' lines and, against each extrapolated solution, each probe-controlled run
    of that rung in ``ref``'s scheme (at its tolerance, /8 and /64, and with the fields' estimate held
    too: its time error, estimated; taken as the reference's, as far as the time error does not depend
    on the mesh); (the lines, that estimate for the reference's tolerance on the finest ladder that has
    it, or NaN)."""
    lines, own = [], math.nan
    tol = scheme_parts(ref.scheme)[1]
    for g, ladder_lines, extrapolated in ladder_extrapolations(probes, set_, ref):
        lines += ladder_lines
        if extrapolated is None or tol is None:
            continue
        schemes = [with_tolerance(ref.scheme, tol / HALF_TOLERANCE ** k) for k in range(3)]
        for k, sc in enumerate([*schemes, with_fields(ref.scheme, BOTH_FIELDS)]):
            run = Run(set_, g, ref.dt, sc)
            if (set_, run.name) not in probes:
                continue
            d, m, _ = errors_against(extrapolated, probes[set_, run.name])
            own = d if k == 0 else own
            what = f"tolerance {scheme_parts(sc)[1]:g}" if k < 3 else sc
            lines.append(f"  - {g} at {what} against the extrapolated solution: RMSE {d:.3f}, max {m:.3f} (its "
                         "time error, estimated)")
    return lines, own


def both_estimates_lines(probes: Mapping, set_: int, ref: Run) -> list[str]:
    """What holding the fields' estimate too (at BOTH_FIELDS) changes, on each rung run both ways in
    ``ref``'s scheme, and how much that change differs between the coarsest and the finest such rung: a
    measure of how much the time error depends on the mesh (the time-corrected reference assumes it
    does not). Empty where no rung has both runs."""
    if scheme_parts(ref.scheme)[1] is None:
        return []
    both = with_fields(ref.scheme, BOTH_FIELDS)
    pairs = [(g, Run(set_, g, ref.dt, both), Run(set_, g, ref.dt, ref.scheme)) for g in FIXED_POINT_RUNGS]
    return mesh_dependence_lines(probes, set_, pairs, f"in {both} against {{g}} in {ref.scheme} (the fields' "
                                 "estimate held too)")


def fixed_step_lines(probes: Mapping, set_: int, ref: Run) -> list[str]:
    """On each time ladder's rung, its coarsest fixed-step run against the same rung in ``ref``'s
    (adaptive) scheme, and how much that difference differs between the coarsest and the finest ladder:
    where the time error did not depend on the mesh the two differences would be the same (the
    time-corrected reference takes L3's time error as the reference's). One run a rung, so measurable
    before the finer ladders have their second run. Empty for a fixed-step reference."""
    if scheme_parts(ref.scheme)[1] is None:
        return []
    pairs = [(g, Run(set_, g, TIME_LADDERS[g][0], fixed_steps(ref.scheme)), Run(set_, g, ref.dt, ref.scheme))
             for g in time_ladder_rungs(set_)]
    return mesh_dependence_lines(probes, set_, pairs, f"at Δt = {{dt:g}} s ({fixed_steps(ref.scheme)}) against "
                                 f"{{g}} in {ref.scheme}")


def fixed_step_halving_lines(probes: Mapping, set_: int, ref: Run) -> list[str]:
    """How much the change that halving the fixed step makes (each ladder's first Δt against its second;
    the ladder's own lines give each change) differs between the coarsest and the finest time ladder
    that has both runs: the fixed-step time error's dependence on the mesh, with no step control in it
    (``fixed_step_lines`` has it in). At the coarser runs' step times, which the finer runs have too.
    Empty where fewer than two ladders have both runs."""
    fixed = fixed_steps(ref.scheme)
    changes = []
    for g in time_ladder_rungs(set_):
        if len(TIME_LADDERS[g]) < 2:
            continue
        dt, half = TIME_LADDERS[g][:2]
        a, b = (probes.get((set_, Run(set_, g, d, fixed).name)) for d in (dt, half))
        if a is not None and b is not None:
            changes.append((g, dt, half, probe_difference(a, b, times=a["time"])))
    if len(changes) < 2:
        return []
    (ga, dt, half, coarse), (gb, dt_b, half_b, fine) = changes[0], changes[-1]
    d, m, _ = errors_against(fine, coarse)
    return [f"- Set{set_}, time (fixed steps): the change from Δt = {dt:g} to {half:g} s on {ga} against the one from "
            f"{dt_b:g} to {half_b:g} s on {gb} ({fixed}): RMSE {d:.3f}, max {m:.3f} (how much the fixed-step time "
            "error depends on the mesh)"]


def mesh_dependence_lines(probes: Mapping, set_: int, pairs: Sequence[tuple[str, Run, Run]], what: str) -> list[str]:
    """For each (rung, run, base) of ``pairs`` that has both runs, run − base (``what`` says how they
    differ; ``{g}`` and ``{dt}`` stand for the rung and the run's Δt), and, between the first and the last
    such rung, how much that difference differs (RMSE, max; each run's base interpolated onto its
    times, the coarser rung's difference onto the finer's): how much the time error depends on the mesh."""
    lines, changes = [], []
    for g, run, base in pairs:
        a, b = probes.get((set_, run.name)), probes.get((set_, base.name))
        if a is None or b is None:
            continue
        changes.append((g, probe_difference(a, b)))
        lines.append(f"- Set{set_}, time: {g} " + what.format(g=g, dt=run.dt)
                     + f": RMSE {errors_against(b, a)[0]:.3f} (measured)")
    if len(changes) >= 2:
        (ga, coarse), (gb, fine) = changes[0], changes[-1]
        d, m, _ = errors_against(fine, coarse)
        lines.append(f"  - that change, {ga} against {gb}: RMSE {d:.3f}, max {m:.3f} (how much the time error "
                     "depends on the mesh)")
    return lines


def criterion_line(set_: int, what: str, space: float, time: float, criterion: float) -> str:
    """The verdict on halving both sizes and steps of ``what``: the sum of the two parts against ``criterion``."""
    total = space + time
    ok = "meets" if total < criterion else "does NOT meet"
    return (f"- Set{set_}: halving both changes {what} by at most {space:.3f} + {time:.3f} = {total:.3f} %-points "
            f"RMS (space part projected; {ok} the < {criterion:g} criterion)")


def finer_rung_lines(probes: Mapping, partials: Mapping, set_: int, ref: Run) -> tuple[list[str], float]:
    """The rung one level finer than the reference at its tolerance, against it (measured) — over the
    times it has reached while it is interrupted (its probes in ``partials``) — and, with the finest coarser
    rung at the same tolerance against that finer run over the same times, the observed order p and the
    Richardson projection of the reference's space error e and of the change on halving its sizes,
    e·(1 − 2^-p), with the finer run as the finest (it is the space part of the criterion once the
    finer run is completed); (the lines, that change or NaN while partial or without an order)."""
    finer = rung_below(ref, -1)
    done = (set_, finer.name) in probes
    f = probes.get((set_, finer.name)) if done else partials.get((set_, finer.name))
    if f is None:
        return [], math.nan
    r = probes[set_, ref.name]
    reached = float(np.asarray(f["time"])[-1])
    d_b, m_b, n = errors_against(f, r, t_to=reached)
    span = "" if done else f" over t = {T_STABILISATION:g}–{reached:.0f} s (partial: it has reached t = {reached:.0f} of {float(r['time'][-1]):.0f} s)"
    lines = [f"- Set{set_}, space: {finer.rung} (one rung finer, twice the cells) at tolerance "
             f"{scheme_parts(ref.scheme)[1]:g} against the reference{span}: RMSE {d_b:.3f}, max {m_b:.3f} (measured, "
             f"{n} times)"]
    coarse = sorted(k for k in SPACE_STEPS if (set_, rung_below(ref, k).name) in probes)
    if not coarse or not np.isfinite(d_b):
        return lines, math.nan
    k = coarse[0]                                   # the finest coarser rung: nearest the asymptote
    c = rung_below(ref, k)
    d_a = errors_against(f, probes[set_, c.name], t_to=reached)[0]
    p = observed_order(d_a, d_b, 2.0 ** ((k + 1) / 3), 2.0 ** (1 / 3))
    e = richardson_error(d_b, 2.0 ** (1 / 3), p) * 2.0 ** (p / 3) if np.isfinite(p) else math.nan   # L_lvl's own
    change = e * (1 - 2.0 ** -p) if np.isfinite(p) else math.nan
    lines.append(f"  - {c.rung} against {finer.rung} over the same times: RMSE {d_a:.3f}; observed order p = {p:.2f}; "
                 f"projection (Richardson, assumes the asymptotic range): the reference's space error {e:.3f}, the "
                 f"change on halving its sizes {change:.3f} %-points RMS" + ("" if done else " (over those times only)"))
    return lines, change if done else math.nan
