"""The space–time report: ``OUT/space_time.md``, ``space_time.csv`` and ``space_time_set<n>.png``.

It reads RESULTS only. The plots: error against wall time per set, the Pareto front drawn, the
published configuration (refined mesh, Δt = 1 s, backward Euler) marked. A partial reference is
measured against over its span, and the report says so (and chooses no defaults).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .runs import (DTS, FINE_TIME_LADDER_SETS, FIXED_POINT, PUBLISHED_RUN, QUICK_RUN, ROOT, Run, SETS,
                   SHIPPED, SHIPPED_RUN, TIME_LADDERS, TIME_LADDER_RUNG, fixed_point, scheme_parts)
from .metrics import STUDY_SPACING, STUDY_WINDOW, T_STABILISATION, pareto_front
from .store import INCREMENT_CHECK, capped_checks, geometry_label, load_results, newton_checks, newton_rtol, partial_references, partial_runs
from .analysis import TARGET_RMSE, cheapest_within, error_rows, mesh_table, missing_runs
from .convergence import convergence_lines, split_convergence_lines


def rmse_per_set(config: Mapping) -> str:
    """``cheapest_within``'s configuration's errors: "Set1 0.180, Set2 0.341, Set3 0.769"."""
    return ", ".join(f"Set{s} {v:.3f}" for s, v in config["rmse"].items())


CHECKS = "space_time_checks"   # beside the results folder: runs repeated with one option changed (hand-named)
TIMING_SPREAD = 0.3     # wall times of runs timed in different sessions on the shared 2-core machine vary by ±30 %


def defaults_against_cheapest(rows: Sequence[Mapping], best: Mapping | None, shipped=SHIPPED_RUN,
                              sets: Sequence[int] = SETS, key: str = "rmse") -> list[str]:
    """What the shipped defaults' run (``shipped``: rung, Δt, scheme, ranks) costs against the cheapest
    configuration within the target (``cheapest_within``'s ``best``): a difference within TIMING_SPREAD is
    not resolved by runs timed in different sessions, so the defaults do not move on it. Empty without
    ``best`` or without the defaults' run for every set."""
    rung, dt, scheme, ranks = shipped
    mine = [r for r in rows if (r["rung"], float(r["dt"]), r["scheme"], int(r["ranks"])) == (rung, float(dt), scheme, ranks)]
    own, _ = cheapest_within(mine, sets, target=math.inf, key=key)
    if best is None or own is None:
        return []
    name = Run(0, rung, dt, scheme, ranks).name
    if (best["rung"], float(best["dt"]), best["scheme"]) == (rung, float(dt), scheme):
        return [f"The shipped defaults (`scenarios/phalanx_set{{n}}.toml`, {name}) are this configuration."]
    ratio = own["wall_time_s"] / best["wall_time_s"] - 1.0
    verdict = (f"within the ±{TIMING_SPREAD:.0%} by which wall times of runs timed in different sessions vary on this "
               "machine: not resolved without a side-by-side timing, so the defaults stay" if abs(ratio) <= TIMING_SPREAD
               else f"beyond the ±{TIMING_SPREAD:.0%} spread of wall times between sessions: the defaults should move")
    return [f"The shipped defaults (`scenarios/phalanx_set{{n}}.toml`, {name}): wall {own['wall_time_s']:.0f} s over the "
            f"three sets ({ratio:+.1%}); RMSE {rmse_per_set(own)}. The difference is {verdict}."]


def corrected_cheapest_lines(rows: Sequence[Mapping], sets: Sequence[int] = SETS) -> list[str]:
    """The cheapest configuration within the target against the time-corrected references (the
    reference plus its estimated time error: the best estimate of the converged solution there is),
    and the shipped defaults against it; empty where a set has no time-corrected reference."""
    key = "rmse_time_corrected"
    if not all(any(r["set"] == s and np.isfinite(r.get(key, math.nan)) for r in rows) for s in sets):
        return []
    best, _ = cheapest_within(rows, sets, key=key)
    if best is None:
        return ["Against the time-corrected references: no configuration has all three sets' errors "
                "within 1 %-point yet."]
    lines = [f"Against the time-corrected references (their column in the ladder tables): {best['rung']}, "
             f"Δt = {best['dt']:g} s, {best['scheme']}: wall {best['wall_time_s']:.0f} s over the three sets; "
             f"RMSE {rmse_per_set(best)}. The correction is an estimate (see 'Reference convergence')."]
    against = defaults_against_cheapest(rows, best, key=key)
    return lines + (["", *against] if against else [])


def _f(v, fmt="{:.3f}") -> str:
    return "" if v is None or (isinstance(v, float) and not np.isfinite(v)) else fmt.format(v)


def ladder_md(rows: Sequence[dict], set_: int) -> list[str]:
    lines = [f"### Set{set_}", "", "| run | cells | Δt [s] | scheme | ranks | RMSE [%-pt] | max [%-pt] "
             "| RMSE at 5 s [%-pt] | RMSE, time-corrected reference [%-pt] | wall [s] | memory [MB] | steps | Newton | Krylov "
             "| Newton rtol | solver | geometry |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["set"] != set_:
            continue
        tag = " (reference)" if r["is_reference"] else " (published)" if published_runs([r]) else ""
        if r.get("status") != "completed":
            lines.append(f"| {r['name']}{tag} | {_f(r.get('cells'), '{}')} | {r['dt']:g} | {r['scheme']} "
                         f"| {r['ranks']} | {r.get('status')}: {r.get('message', '')[:80]} | | | | | | | | | | | |")
            continue
        lines.append(f"| {r['rung']}{tag} | {_f(r.get('cells'), '{}')} | {r['dt']:g} | {r['scheme']} | {r['ranks']} | "
                     f"{_f(r['rmse'])} | {_f(r['max_err'])} | {_f(r['rmse_at5'])} | {_f(r.get('rmse_time_corrected'))} | "
                     f"{_f(r['wall_time_s'], '{:.0f}')} | "
                     f"{_f(r.get('peak_memory_mb'), '{:.0f}')} | {r.get('steps')} | {r.get('newton_iterations')} | "
                     f"{r.get('linear_iterations')} | {newton_rtol(r):g} | {r.get('solver_preset') or ''} | {geometry_label(r)} |")
    return lines + [""]


SHIPPED_CONFIGURATIONS = (   # (what ships it, the run that measured it: rung, Δt, scheme, ranks)
    ("`scenarios/phalanx_set{n}.toml` (the defaults)", SHIPPED_RUN),
    ("`scenarios/phalanx_set{n}_quick.toml`", QUICK_RUN),
    ("`scenarios/phalanx_set{n}_draft.toml` (the defaults until issue 18; the oxygen scenes)", (SHIPPED, 1.0, "backward_euler", 1)),
    ("the study's configuration (not shipped)", (*PUBLISHED_RUN, 2)),
)


def shipped_md(rows: Sequence[dict]) -> list[str]:
    """Per set, the error and wall time of the run each shipped configuration is (SHIPPED_CONFIGURATIONS)."""
    lines = ["RMSE (max) [%-points] against each set's reference and wall time [s], of the ladder's run "
             "that is the configuration (`tests/benchmark_space_time/test_runs.py` checks that the scenario files "
             "and these runs agree).", "",
             "| configuration | run | " + " | ".join(f"Set{s} RMSE (max) | wall" for s in SETS) + " |",
             "|---|---|" + "---|---:|" * len(SETS)]
    done = {(r["set"], r["rung"], float(r["dt"]), r["scheme"], int(r["ranks"])): r
            for r in rows if r.get("status") == "completed" and np.isfinite(r.get("rmse", math.nan))}
    for label, (rung, dt, scheme, ranks) in SHIPPED_CONFIGURATIONS:
        cells = []
        for s in SETS:
            r = done.get((s, rung, float(dt), scheme, ranks))
            cells += [f"{r['rmse']:.2f} ({r['max_err']:.2f})", f"{r['wall_time_s']:.0f}"] if r else ["not run", ""]
        lines.append(f"| {label} | {Run(0, rung, dt, scheme, ranks).name} | " + " | ".join(cells) + " |")
    return lines


def mesh_md(table: Sequence[dict]) -> list[str]:
    lines = ["| set | rung | cells | time scheme | (1/N)·sqrt(Σe²) [%] | paper [%] | RMSE [%-pt] | N | against |",
             "|---|---|---|---|---|---|---|---|---|"]
    for t in table:
        lines.append(f"| Set{t['set']} | {t['rung']} | {_f(t['cells'], '{}')} | Δt {t['dt']:g} s {t['scheme']} | "
                     f"{_f(t['study_rmse'], '{:.4f}')} | {_f(t['paper'], '{}')} | {_f(t['rmse'])} | {t['n']} | "
                     f"{t['against']} |")
    return lines + [""]


def report_md(rows, tables, refs, best, incomplete, missing, failed, partial, converged, source: str) -> str:
    geo = {r["set"]: geometry_label(r) for r in rows if r.get("is_reference")}
    out = ["# Space–time convergence of the phalanx (issue 18)", "",
           "Generated by `bin/fenicsx python3 -m benchmarks.space_time report` from "
           f"{source}/ (see the module docstring for the plan and the metrics).", "",
           "Errors: ldf_pct [%-points] of each run, linearly interpolated onto its set's reference's output "
           f"times t ≥ {T_STABILISATION:g} s to the end of the protocol; RMSE = sqrt(mean e²), max = max |e|: "
           "ldf_pct as each run reports it, i.e. relative to its first output at or after 5 s (8 s for "
           "Δt = 4 s, 6 s for Δt = 2 s). 'RMSE at 5 s': the same with every run's LDF integral "
           "renormalised by its value at 5 s linearly interpolated in time (the shift of the normalisation "
           "removed). 'Time-corrected reference': the reference plus its time error estimated on a cheaper "
           "rung: where a fixed-step time ladder (" + "; ".join(
               f"{g} at Δt = {', '.join(f'{d:g}' for d in dts)} s" for g, dts in TIME_LADDERS.items())
           + f", the latter for Set{', Set'.join(map(str, FINE_TIME_LADDER_SETS))} only, with "
           f"{TIME_LADDER_RUNG}'s order) is in the asymptotic range, the finest such ladder's extrapolated "
           "solution minus that rung at the reference's tolerance; else the change that halving the "
           "steps (tolerance / 8) makes on the finest rung run at both tolerances (see 'Reference "
           "convergence' for how much that change depends on the mesh). "
           "'geometry': how the run updated the mesh in a step (motion = \"updated\"): "
           "'lagged', at the step's start (the published scheme), or 'fixed point (N)', solved with the step "
           f"by at most N re-solves (scheme suffix {FIXED_POINT}; from the run's recorded [solver] table). "
           "Reference: " + ", ".join(f"Set{s}: {r.name}" + (f" (geometry {geo[s]})" if s in geo else "")
                                     + (f" (**partial: not completed, up to t = {partial[s]:.0f} s; "
                                                             "every error of this set is over t ≤ that only**)"
                                                             if s in partial else "")
                                     for s, r in sorted(refs.items())) + ". Wall times: "
           "the runs' own (checkpointed work summed over segments) on the machine named in each .json "
           "(`host`); memory: peak RSS summed over ranks, maximum over segments.", ""]
    out += ["## Reference convergence", ""] + (converged or ["not measured yet (needs the reference and the "
                                                             "run with half the resolution in space and time)"]) + [""]
    out += ["## Ladder", ""]
    for s in sorted({r["set"] for r in rows}):
        out += ladder_md(rows, s)
    out += ["## The study's mesh-convergence table", "",
            f"The study's metric (1/N)·sqrt(Σ(LDF − LDF_ref)²) of ldf_pct over t ∈ [{STUDY_WINDOW[0]:g}, "
            f"{STUDY_WINDOW[1]:g}] s (its first 150 s of the experiment), sampled every {STUDY_SPACING:g} s as its "
            "outputs were (N points; each run linearly interpolated there): at Δt = 1 s backward Euler (the "
            "study's steps) against the finest rung at the same Δt, and at the reference's probe-controlled "
            "steps against the reference (so that the time error, common to the first, is small in the second); "
            "the paper's values next to the rungs taken as its 25k (coarse), 44k (refined, locally refined) and "
            "125k (L7) meshes. RMSE: the plain sqrt(mean e²).", ""]
    out += mesh_md(tables) if tables else ["no runs for it yet", ""]
    out += ["## Cheapest configuration with ≤ 1 %-point RMSE for all three sets", ""]
    completed = [r for r in rows if r.get("status") == "completed"]
    if partial:
        out.append("not determined while a reference is partial (" + ", ".join(f"Set{s}" for s in sorted(partial)) + ")")
    elif best:
        out.append(f"Against the references: {best['rung']}, Δt = {best['dt']:g} s, {best['scheme']}: wall "
                   f"{best['wall_time_s']:.0f} s over the three sets; RMSE {rmse_per_set(best)}")
        against = defaults_against_cheapest(completed, best)
        out += ["", *against] if against else []
    else:
        out.append("not determined: no configuration with all three sets' errors within 1 %-point yet"
                   + (f"; configurations lacking a set: {', '.join(incomplete[:40])}" if incomplete else ""))
    if not partial:
        out += ["", *corrected_cheapest_lines(completed)]
    out += ["", "## The shipped configurations", ""] + shipped_md(rows)
    out += ["", "## Missing runs", ""]
    out.append(f"{len(missing)} planned runs without results" + (":" if missing else "."))
    for s in sorted({r.set for r in missing}):
        out.append(f"- Set{s}: " + ", ".join(r.name for r in missing if r.set == s))
    if failed:
        out += ["", "Failed: " + "; ".join(f"set{f['set']}/{f['name']}: {f.get('message', '')[:120]}" for f in failed)]
    return "\n".join(out) + "\n"


def published_runs(rows: Sequence[dict]) -> list[dict]:
    """The rows of the study's own configuration (PUBLISHED_RUN: its refined mesh, Δt = 1 s, backward
    Euler), at any rank count: the ladder runs it on 2 ranks (its wall time is what that costs here)."""
    return [r for r in rows if (r["rung"], r["dt"], r["scheme"]) == PUBLISHED_RUN]


def plot_groups(runs: Sequence[dict]) -> dict[tuple[str, str, str, bool], list[dict]]:
    """The plot's point groups, (label, marker, colour, filled) → runs: fixed steps by scheme and Δt
    (backward Euler, BDF2 and their geometry-fixed-point variants), probe-controlled ones by scheme.
    Every run is in exactly one group."""
    groups: dict[tuple[str, str, str, bool], list[dict]] = {}
    colours = dict(zip(DTS, ("C0", "C1", "C2", "C3", "C4")))
    controlled = sorted({r["scheme"] for r in runs if scheme_parts(r["scheme"])[1] is not None})
    # the controlled schemes' colours are not the Δt colours of the fixed steps
    palette = {s: f"C{5 + i % 5}" for i, s in enumerate(controlled)}
    for r in runs:
        if r["scheme"] in palette:
            key = (f"{r['scheme']} (probe-controlled Δt)", "^", palette[r["scheme"]], True)
        else:
            marker = "o" if scheme_parts(r["scheme"])[0] == "backward_euler" else "s"
            fixed_point = r["scheme"] != scheme_parts(r["scheme"])[0]
            key = (f"Δt {r['dt']:g} s, {r['scheme']}", "D" if fixed_point else marker,
                   colours.get(r["dt"], "k"), r["scheme"] != "bdf2")
        groups.setdefault(key, []).append(r)
    return dict(sorted(groups.items(), key=lambda kv: kv[0][0]))


def plot_set(rows: Sequence[dict], set_: int, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5))
    mine = [r for r in rows if r["set"] == set_ and r.get("status") == "completed" and np.isfinite(r["rmse"])
            and not r["is_reference"]]
    for (label, marker, colour, filled), pts in plot_groups(mine).items():
        ax.loglog([r["wall_time_s"] for r in pts], [max(r["rmse"], 1e-3) for r in pts], marker,
                  color=colour, mfc=colour if filled else "none", label=label)
    for r in mine:
        ax.annotate(r["rung"], (r["wall_time_s"], max(r["rmse"], 1e-3)), fontsize=6, xytext=(2, 2),
                    textcoords="offset points")
    front = pareto_front([(r["wall_time_s"], max(r["rmse"], 1e-3)) for r in mine])
    if front:
        ax.step(*zip(*front), where="post", color="grey", lw=0.8, label="Pareto front")
    for r in published_runs(mine):
        ax.loglog(r["wall_time_s"], max(r["rmse"], 1e-3), "*", ms=16, color="k", mfc="none",
                  label=f"published: refined, Δt 1 s, BE ({r['ranks']} rank{'s' if r['ranks'] > 1 else ''})")
    ax.axhline(TARGET_RMSE, color="grey", ls="--", lw=0.8)
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("RMSE of ldf_pct against the reference [%-points]")
    ax.set_title(f"Set{set_}: speed versus error (mesh × Δt × scheme)")
    if mine:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _shown(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def cmd_report(expected: Sequence[Run], refs_all: Mapping[int, Run], args) -> dict:
    results, out = Path(args.results), Path(args.out or Path(args.results).parent)
    stats, probes = load_results(results)
    partial = partial_references(results, refs_all, probes)
    rows = error_rows(stats, probes, refs_all)
    tables = [t for s in SETS for t in mesh_table(stats, probes, s)]
    for s, ref in sorted(refs_all.items()):        # the same metric at the reference's own steps
        if (s, ref.name) in probes:
            tables += [t for t in mesh_table(stats, probes, s, ref.dt, ref.scheme, (ref.name, probes[s, ref.name]))
                       if t["rung"] != ref.rung]
    best, incomplete = cheapest_within([r for r in rows if r.get("status") == "completed"])
    missing, failed = missing_runs(expected, stats)
    out.mkdir(parents=True, exist_ok=True)
    (out / "space_time.md").write_text(report_md(rows, tables, refs_all, best, incomplete, missing, failed, partial,
                                                 convergence_lines(probes, refs_all)
                                                 + split_convergence_lines(probes, refs_all,
                                                                           partials=partial_runs(results, refs_all),
                                                                           newton=newton_checks(results.parent / CHECKS),
                                                                           increment=newton_checks(results.parent / CHECKS,
                                                                                                   INCREMENT_CHECK),
                                                                           capped=capped_checks(results.parent / CHECKS)),
                                                 _shown(results)))
    keys = ["set", "rung", "cells", "dofs", "dt", "scheme", "ranks", "status", "is_reference", "rmse", "max_err",
            "rmse_at5",
            "rmse_time_corrected", "wall_time_s", "peak_memory_mb", "steps", "newton_iterations", "linear_iterations", "segments", "host"]
    with open(out / "space_time.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    for s in sorted({r["set"] for r in rows}):
        plot_set(rows, s, out / f"space_time_set{s}.png")
    print(f"space_time: {len(rows)} runs reported, {len(missing)} missing; {out / 'space_time.md'}")
    return {"rows": rows, "tables": tables, "best": best, "missing": missing}
