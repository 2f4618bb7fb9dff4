"""Fewer, cheaper steps (issue 17): backward Euler and BDF2, fixed steps and probe error control,
on the phalanx protocol.

    bin/fenicsx python3 -m benchmarks.time_schemes [--scenario scenarios/phalanx_set1_draft.toml]
        [--mesh-file PATH] [--end SECONDS] [--jobs N] [--ranks N] [--only LABEL ...]
        [--work DIR] [--out DIR] [--fresh]

Every configuration of :data:`CONFIGS` is one ``poroframe run`` of the scenario (a subprocess,
so that the statistics are per run; the scenario's own solver preset). The error of a run is
the RMSE and the largest |error| of ``ldf_pct`` [%-points] at the run's own accepted times
t ≥ the stabilisation end, against the time-converged solution of the same discrete model:
the Richardson extrapolation v* = v_{1/4} + (v_{1/4} − v_1)/3 of backward Euler at Δt = 0.25 s
and 1 s (first order) on the 1-s grid, linearly interpolated onto the run's times (the
interpolation error of a 1-s grid is far below the differences shown). The two backward-Euler
runs' own errors are then those of Richardson's estimate. BDF2 runs at Δt = 2 and 4 s are
adaptive runs with growth 1 (constant Δt that still lands on every load-curve breakpoint and on
the reference time of ``ldf_pct``, as a fixed grid would not). Writes ``time_schemes.csv`` and
``time_schemes.md`` (the table) under ``--out``; runs are kept in ``--work`` and a completed one
is reused (``--fresh`` reruns). "Jacobians" counts the factorisations (chord, direct, lagged)
or preconditioner set-ups reported by the run (``statistics.factorisations``).
"""

from __future__ import annotations

import argparse
import csv
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from benchmarks.solver_pareto import ROOT, _stabilisation, read_probes, run_one

QUANTITY = "ldf_pct"
BDF2 = ['time.scheme="bdf2"', 'time.predictor="linear"']
LANDING = ["time.adaptive=true", "time.growth=1.0"]          # constant Δt, must-points landed


def _probe(tol: float) -> list[str]:
    return ["time.adaptive=true", 'time.predictor="linear"', "time.dt_max=20", f'time.error_probe="{QUANTITY}"',
            f"time.probe_tolerance={tol}"]


TOLERANCES = (0.03, 0.1, 0.3)       # %-points of ldf_pct per step
# label: (what it is, --set options)
CONFIGS = {
    "be-1": ("backward Euler, fixed dt = 1 s (the reference configuration)", []),
    "be-0.25": ("backward Euler, fixed dt = 0.25 s (time reference)", ["time.dt=0.25"]),
    "bdf2-1": ("BDF2, fixed dt = 1 s", [*BDF2]),
    "bdf2-2": ("BDF2, dt = 2 s on the must-points", [*BDF2, *LANDING, "time.dt=2"]),
    "bdf2-4": ("BDF2, dt = 4 s on the must-points", [*BDF2, *LANDING, "time.dt=4"]),
    **{f"be-probe-{tol:g}": (f"backward Euler, ldf_pct error control, tol {tol:g} %-pt", _probe(tol))
       for tol in TOLERANCES},
    **{f"bdf2-probe-{tol:g}": (f"BDF2, ldf_pct error control, tol {tol:g} %-pt", [*BDF2, *_probe(tol)])
       for tol in TOLERANCES},
}
REFERENCE = ("be-0.25", "be-1")


def converged(fine: dict, coarse: dict) -> dict:
    """Richardson's v* = v_fine + (v_fine − v_coarse)/3 at the coarse (1 s) run's times."""
    t = coarse["time"]
    v_fine = np.interp(t, fine["time"], fine[QUANTITY])
    return {"time": t, QUANTITY: v_fine + (v_fine - coarse[QUANTITY]) / 3}


def error_against(reference: dict, probes: dict, t_from: float) -> tuple[float, float]:
    """(RMSE, max |error|) of QUANTITY at the run's times >= t_from (NaN if it did not finish)."""
    t = probes["time"]
    if t[-1] < reference["time"][-1] - 1e-9:
        return float("nan"), float("nan")
    keep = t >= t_from - 1e-9
    e = probes[QUANTITY][keep] - np.interp(t[keep], reference["time"], reference[QUANTITY])
    return float(np.sqrt(np.mean(e ** 2))), float(np.max(np.abs(e)))


def row(label: str, info: dict, work: Path, reference: dict, t_from: float, ranks: int) -> dict:
    stats = info.get("statistics", {})
    ok = info.get("status") == "completed"
    rmse, emax = error_against(reference, read_probes(work / label), t_from) if ok else (np.nan, np.nan)
    steps = stats.get("steps")
    jacobians = stats.get("jacobians", stats.get("factorisations"))
    return {"label": label, "what": CONFIGS[label][0], "status": info.get("status"), "ranks": ranks,
            "dofs": info.get("dofs"), "steps": steps, "rejected": stats.get("rejected_steps"),
            "newton": stats.get("newton_iterations"), "jacobians": jacobians,
            "jacobians_per_step": jacobians / steps if ok and steps and jacobians is not None else None,
            "wall_s": stats.get("wall_time_s"), f"rmse_{QUANTITY}": rmse, f"max_err_{QUANTITY}": emax,
            "message": (info.get("message") or "")[:200].replace("\n", " ")}


def table(rows: list[dict], jobs: int, end: float) -> str:
    head = ("| run | what | steps (rejected) | Newton | Jacobians (per step) | wall [s] | RMSE ldf_pct [%-pt] "
            "| max [%-pt] |\n|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        if r["status"] != "completed":
            lines.append(f"| {r['label']} | {r['what']} | failed: {r['message'][:90]} | | | | | |")
            continue
        per = "" if r["jacobians_per_step"] is None else f" ({r['jacobians_per_step']:.2f})"
        lines.append(f"| {r['label']} | {r['what']} | {r['steps']} ({r['rejected']}) | {r['newton']} | "
                     f"{r['jacobians']}{per} | {r['wall_s']:.1f} | {r['rmse_ldf_pct']:.3f} | "
                     f"{r['max_err_ldf_pct']:.3f} |")
    notes = [f"\nErrors against Richardson's extrapolation of backward Euler at 0.25 s and 1 s, at each run's own "
             f"accepted times after the stabilisation{f'; shortened to t = {end:g} s' if end else ''}."]
    if jobs > 1:
        notes.append(f"Wall times with {jobs} runs at once (shared cores and memory bandwidth).")
    return head + "\n".join(lines) + "\n" + "\n".join(notes) + "\n"


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "scenarios" / "phalanx_set1_draft.toml"))
    parser.add_argument("--mesh-file", default="", help="geometry.mesh_file (e.g. the refined mesh)")
    parser.add_argument("--end", type=float, default=0.0, help="time.end [s] (0: the scenario's)")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--ranks", type=int, default=1)
    parser.add_argument("--only", nargs="*", default=None, help="labels to run (the two references always)")
    parser.add_argument("--work", default="/tmp/poroframe-bench-time")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results"))
    parser.add_argument("--fresh", action="store_true")
    args = parser.parse_args(argv)

    scenario = Path(args.scenario).resolve()
    common = [f"geometry.mesh_file=\"{Path(args.mesh_file).resolve()}\""] if args.mesh_file else []
    common += [f"time.end={args.end}"] if args.end else []
    common.append("checkpoint.every_steps=0")
    name = scenario.stem + ("_refined" if args.mesh_file else "") + (f"_end{args.end:g}" if args.end else "")
    work = Path(args.work) / f"{name}_r{args.ranks}"
    labels = [k for k in CONFIGS if args.only is None or k in args.only or k in REFERENCE]

    def job(label):
        return label, run_one(label, scenario, common + CONFIGS[label][1], work, args.ranks, args.fresh)

    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        infos = dict(pool.map(job, labels))
    for label in REFERENCE:
        if infos[label].get("status") != "completed":
            sys.exit(f"the reference run {label} failed: {infos[label].get('message')}")
    reference = converged(*(read_probes(work / label) for label in REFERENCE))
    t_from = _stabilisation(work / REFERENCE[1])
    rows = [row(label, infos[label], work, reference, t_from, args.ranks) for label in labels]
    for r in rows:
        print(f"{r['label']:16s} {r['status']:9s} steps {r['steps']}  newton {r['newton']}  jacobians "
              f"{r['jacobians']}  wall {r['wall_s'] or 0:7.1f} s  rmse {r['rmse_ldf_pct']:.3g}  "
              f"max {r['max_err_ldf_pct']:.3g}", flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / ("time_schemes" + (f"_{name}" if name != "phalanx_set1_draft" else ""))
    with open(stem.with_suffix(".csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    stem.with_suffix(".md").write_text(f"# Time schemes: {name}, {args.ranks} rank(s)\n\n"
                                       + table(rows, args.jobs, args.end))
    return rows


if __name__ == "__main__":
    main()
