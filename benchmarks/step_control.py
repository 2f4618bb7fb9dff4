"""Step control by the LDF probe over the full protocol (issue 17): how large an ldf_pct error a
probe tolerance buys, and what restarting the step at the onsets of the load ramps is worth.

    bin/fenicsx python3 -m benchmarks.step_control [--scenario scenarios/phalanx_set1_draft.toml]
        [--mesh-file PATH] [--ranks N] [--work DIR] [--fresh]

Every configuration of :data:`CONFIGS` is one ``poroframe run`` of the scenario's full protocol
(its solver preset; chord on the 1.7k-cell default mesh). The truth is BDF2 at a fixed
Δt = 0.5 s (its error is below 0.01 %-points: BDF2 at 1 s was 0.019 from the time-converged
solution over 0–300 s, benchmarks/results/time_schemes_phalanx_set1_end300.md). Each run's error
is the RMSE and the largest |error| of ldf_pct at its own accepted times after the stabilisation,
against the truth interpolated linearly. ``probe-0.05`` holds the settings of the refined mesh's
reference run (benchmarks/solver_scalability.py ``reference``), so its row is that reference's
own time error on this mesh. Writes ``step_control[_NAME].{csv,md}`` under benchmarks/results/.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from benchmarks.solver_pareto import ROOT, _stabilisation, read_probes, run_one
from benchmarks.time_schemes import error_against

RESULTS = Path(__file__).parent / "results"
TRUTH = "bdf2-0.5"
BDF2 = ['time.scheme="bdf2"', 'time.predictor="linear"']
PROBE = [*BDF2, "time.adaptive=true", 'time.error_probe="ldf_pct"']


def _probe(tol: float, dt_max: float = 20.0, rtol: float = 1e-6, onsets: bool = True) -> list[str]:
    return [*PROBE, f"time.probe_tolerance={tol}", f"time.dt_max={dt_max}", f"solver.rtol={rtol}",
            f"solver.stol={rtol}", f"time.restart_at_onsets={str(onsets).lower()}"]


# label: (what it is, --set options)
CONFIGS = {
    TRUTH: ("BDF2, fixed dt = 0.5 s (the truth)", [*BDF2, "time.dt=0.5", "solver.rtol=1e-7", "solver.stol=1e-7"]),
    "probe-0.05": ("tol 0.05, dt_max 10 s, rtol 1e-7 (the refined reference's settings)",
                   _probe(0.05, 10.0, 1e-7, onsets=False)),
    "probe-0.4-no-onsets": ("tol 0.4, no restart at the load onsets", _probe(0.4, onsets=False)),
    "probe-0.4": ("tol 0.4", _probe(0.4)),
    "probe-0.3": ("tol 0.3", _probe(0.3)),
    "probe-0.2": ("tol 0.2", _probe(0.2)),
    "probe-0.3-rtol-1e-5": ("tol 0.3, Newton rtol = stol = 1e-5", _probe(0.3, rtol=1e-5)),
}


def row(label: str, info: dict, work: Path, truth: dict, t_from: float) -> dict:
    s = info.get("statistics", {})
    ok = info.get("status") == "completed"
    rmse, top = error_against(truth, read_probes(work / label), t_from) if ok else (float("nan"),) * 2
    return {"label": label, "what": CONFIGS[label][0], "status": info.get("status"), "steps": s.get("steps"),
            "rejected": s.get("rejected_steps"), "newton": s.get("newton_iterations"),
            "wall_s": s.get("wall_time_s"), "rmse_ldf_pct": rmse, "max_err_ldf_pct": top}


def table(rows: list[dict], name: str, ranks: int) -> str:
    lines = [f"# Step control by ldf_pct: {name}, full protocol, {ranks} rank(s)\n",
             "| run | what | steps (rejected) | Newton | wall [s] | RMSE ldf_pct [%-pt] | max [%-pt] |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['label']} | {r['what']} | {r['steps']} ({r['rejected']}) | {r['newton']} | "
                     f"{r['wall_s']:.1f} | {r['rmse_ldf_pct']:.3f} | {r['max_err_ldf_pct']:.3f} |")
    lines.append(f"\nErrors against {TRUTH} at each run's accepted times after the stabilisation. All "
                 "adaptive runs: BDF2, linear predictor, dt_max 20 s unless said.")
    return "\n".join(lines) + "\n"


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "scenarios" / "phalanx_set1_draft.toml"))
    parser.add_argument("--mesh-file", default="")
    parser.add_argument("--ranks", type=int, default=1)
    parser.add_argument("--work", default="/tmp/poroframe-bench-steps")
    parser.add_argument("--machine", default="this 2-core machine, nothing else running")
    parser.add_argument("--fresh", action="store_true")
    args = parser.parse_args(argv)
    scenario = Path(args.scenario).resolve()
    common = ["checkpoint.every_steps=0"]
    if args.mesh_file:
        common.append(f'geometry.mesh_file="{Path(args.mesh_file).resolve()}"')
    name = scenario.stem + ("_refined" if args.mesh_file else "")
    work = Path(args.work) / f"{name}_r{args.ranks}"
    infos = {label: run_one(label, scenario, common + sets, work, args.ranks, args.fresh)
             for label, (_, sets) in CONFIGS.items()}
    if infos[TRUTH].get("status") != "completed":
        raise SystemExit(f"the truth run failed: {infos[TRUTH].get('message')}")
    truth, t_from = read_probes(work / TRUTH), _stabilisation(work / TRUTH)
    rows = [row(label, info, work, truth, t_from) for label, info in infos.items()]
    stem = RESULTS / ("step_control" + (f"_{name}" if name != "phalanx_set1_draft" else ""))
    with open(stem.with_suffix(".csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    stem.with_suffix(".md").write_text(table(rows, name, args.ranks) + f"\nMachine: {args.machine}.\n")
    for r in rows:
        print(r, flush=True)
    return rows


if __name__ == "__main__":
    main()
