"""Speed versus error of the solver presets and time-step policies (issue 6): the Pareto table.

    bin/fenicsx python3 -m benchmarks.solver_pareto [--scenario scenarios/phalanx_set1_draft.toml]
        [--mesh-file PATH] [--end SECONDS] [--jobs N] [--ranks N] [--only LABEL ...] [--work DIR]

Every configuration of CONFIGS is one run of the scenario (``poroframe run --set ...`` in a
subprocess, so that peak memory is per run). The error of each run is the RMSE and the maximum
of ``ldf_pct`` [%-points] over t >= the stabilisation end, against the time-converged solution
of the same discrete model: the Richardson extrapolation v* = v_{Δt/4} + (v_{Δt/4} − v_{Δt})/3 of
the ``reference`` run (Δt/4 fixed steps, Newton rtol 1e-10) and the published ``direct-fixed``
run (backward Euler is first order in Δt), on the latter's times (each run linearly
interpolated onto them). The reference run itself then shows the error of Δt/4. Writes
``<name>_speed_error.csv``, ``.png`` (wall time against error) and ``.md`` (the table) under
``--out``. Runs are kept in ``--work``; a completed run there is reused (``--fresh`` reruns).

With ``--jobs 2`` two runs share the two cores: their wall times are then those of a loaded
machine (memory bandwidth is shared); the table says so.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

ADAPTIVE = ["time.adaptive=true", "time.predictor=\"linear\"", "time.dt_max=20"]
# label: (what it is, --set options). "reference" is the converged solution.
CONFIGS = {
    "reference": ("chord, fixed dt/4, rtol 1e-10",
                  ["solver.preset=\"chord\"", "solver.max_iterations=60", "solver.rtol=1e-10",
                   "time.dt=0.25", "time.predictor=\"linear\""]),
    "direct-fixed": ("published: LU every iteration, fixed dt", ["solver.preset=\"direct\""]),
    "chord-fixed": ("chord (kept J and LU), fixed dt",
                    ["solver.preset=\"chord\"", "solver.max_iterations=40"]),
    "chord-fixed-0.5": ("chord, fixed dt/2",
                        ["solver.preset=\"chord\"", "solver.max_iterations=40", "time.dt=0.5",
                         "time.predictor=\"linear\""]),
    "chord-fixed-q2": ("chord, fixed dt, quadrature degree 2",
                       ["solver.preset=\"chord\"", "solver.max_iterations=40",
                        "discretisation.quadrature_degree=2"]),
    "lagged-adaptive": ("GMRES + kept LU, adaptive tol 1e-2",
                        ["solver.preset=\"lagged\"", "time.error_tolerance=1e-2", *ADAPTIVE]),
    "chord-adaptive-3e-3": ("chord, adaptive tol 3e-3",
                            ["solver.preset=\"chord\"", "solver.max_iterations=40",
                             "time.error_tolerance=3e-3", *ADAPTIVE]),
    "chord-adaptive-1e-2": ("chord, adaptive tol 1e-2",
                            ["solver.preset=\"chord\"", "solver.max_iterations=40",
                             "time.error_tolerance=1e-2", *ADAPTIVE]),
    "fieldsplit-fixed": ("block AMG (no LU), fixed dt", ["solver.preset=\"fieldsplit\""]),
}
QUANTITY = "ldf_pct"


def run_one(label: str, scenario: Path, extra: list[str], work: Path, ranks: int, fresh: bool) -> dict:
    out = work / label
    info_path = out / "run.json"
    if not fresh and info_path.exists():
        info = json.loads(info_path.read_text())
        if info.get("status") == "completed" and info.get("bench_sets", extra) == extra:
            return info
    cmd = [sys.executable, "-m", "poroframe.cli", "run", str(scenario), "--quiet", "--out", str(out),
           "--set", "output.every=0", "--set", "output.plot=false"]
    for s in extra:
        cmd += ["--set", s]
    if ranks > 1:
        cmd = ["mpirun", "-n", str(ranks), *cmd]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT,
                          env=dict(os.environ, OMP_NUM_THREADS="1"))
    info = json.loads(info_path.read_text()) if info_path.exists() else {"status": "failed"}
    if proc.returncode != 0:
        info.setdefault("message", proc.stderr[-500:])
        info["status"] = "failed"
    info["bench_sets"] = extra
    info_path.parent.mkdir(parents=True, exist_ok=True)
    info_path.write_text(json.dumps(info, indent=2, default=str))
    return info


def read_probes(directory: Path) -> dict[str, np.ndarray]:
    with open(directory / "probes.csv", newline="") as f:
        rows = list(csv.reader(f))
    data = np.array([[float(v) if v else np.nan for v in r] for r in rows[1:]])
    return {k: data[:, i] for i, k in enumerate(rows[0])}


def richardson(fine: dict, coarse: dict) -> dict:
    """Time-converged values at the coarse run's times from backward Euler's first order:
    v* = v_fine + (v_fine − v_coarse)/(r − 1), r = Δt_coarse/Δt_fine = 4 here."""
    t = coarse["time"]
    dt_f, dt_c = np.median(np.diff(fine["time"])), np.median(np.diff(t))
    r = dt_c / dt_f
    out = {"time": t}
    for k in (QUANTITY,):
        vf = np.interp(t, fine["time"], fine[k])
        out[k] = vf + (vf - coarse[k]) / (r - 1)
    return out


def error_against(reference: dict, probes: dict, t_from: float) -> tuple[float, float]:
    """(RMSE, max |error|) of QUANTITY on the reference's times >= t_from."""
    t = reference["time"]
    keep = t >= t_from
    if probes["time"][-1] < t[keep][-1] - 1e-9:
        return float("nan"), float("nan")       # did not reach the end
    e = np.interp(t[keep], probes["time"], probes[QUANTITY]) - reference[QUANTITY][keep]
    return float(np.sqrt(np.mean(e ** 2))), float(np.max(np.abs(e)))


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "scenarios" / "phalanx_set1_draft.toml"))
    parser.add_argument("--mesh-file", default="", help="geometry.mesh_file (e.g. the refined mesh)")
    parser.add_argument("--end", type=float, default=0.0, help="time.end [s] (0: the scenario's)")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--ranks", type=int, default=1)
    parser.add_argument("--only", nargs="*", default=None, help="labels to run (reference always)")
    parser.add_argument("--name", default="")
    parser.add_argument("--work", default="/tmp/poroframe-bench")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results"))
    parser.add_argument("--fresh", action="store_true")
    args = parser.parse_args(argv)

    scenario = Path(args.scenario).resolve()
    # the published quadrature degree unless a configuration says otherwise
    common = ["discretisation.quadrature_degree=4"]
    if args.mesh_file:
        common.append(f"geometry.mesh_file=\"{Path(args.mesh_file).resolve()}\"")
    if args.end:
        common.append(f"time.end={args.end}")
    name = args.name or scenario.stem + ("_refined" if args.mesh_file else "")
    work = Path(args.work) / f"{name}_r{args.ranks}"
    labels = [k for k in CONFIGS if args.only is None or k in args.only or k == "reference"]

    def job(label):
        return label, run_one(label, scenario, common + CONFIGS[label][1], work, args.ranks, args.fresh)

    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        infos = dict(pool.map(job, labels))
    if infos["reference"].get("status") != "completed":
        sys.exit(f"the reference run failed: {infos['reference'].get('message')}")
    reference = read_probes(work / "reference")
    t_from = _stabilisation(work / "reference")
    how = "the dt/4 run"
    if infos.get("direct-fixed", {}).get("status") == "completed":
        reference, how = richardson(reference, read_probes(work / "direct-fixed")), \
            "Richardson extrapolation of the dt/4 and dt runs"
    print(f"converged solution: {how}")
    rows = []
    for label in labels:
        info = infos[label]
        stats = info.get("statistics", {})
        prof = stats.get("profile_s", {})
        ok = info.get("status") == "completed"
        rmse, emax = error_against(reference, read_probes(work / label), t_from) if ok else (np.nan, np.nan)
        rows.append({
            "label": label, "what": CONFIGS[label][0], "status": info.get("status"),
            "ranks": args.ranks, "dofs": info.get("dofs"), "wall_s": stats.get("wall_time_s"),
            "peak_memory_mb": stats.get("peak_memory_mb"), "steps": stats.get("steps"),
            "rejected": stats.get("rejected_steps"), "newton": stats.get("newton_iterations"),
            "krylov": stats.get("linear_iterations"), "factorisations": stats.get("factorisations"),
            "residual_s": prof.get("residual"), "jacobian_s": prof.get("jacobian"),
            "pc_setup_s": prof.get("pc_setup"), "linear_solve_s": prof.get("linear_solve"),
            f"rmse_{QUANTITY}": rmse, f"max_err_{QUANTITY}": emax,
            "message": (info.get("message") or "")[:200].replace("\n", " "),
        })
        r = rows[-1]
        print(f"{label:24s} {r['status']:9s} wall {r['wall_s'] or 0:8.1f} s  steps {r['steps']}  "
              f"newton {r['newton']}  LU/PC {r['factorisations']}  rmse {rmse:.3g}  max {emax:.3g}", flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"{name}_r{args.ranks}_speed_error"
    with open(stem.with_suffix(".csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    stem.with_suffix(".md").write_text(table(rows, args.jobs))
    plot(rows, stem.with_suffix(".png"), name)
    return rows


def _stabilisation(run_dir: Path) -> float:
    import tomllib

    raw = tomllib.loads((run_dir / "scenario.toml").read_text())
    time = raw.get("time", {})
    return float(time.get("start", 0.0)) + float(time.get("stabilisation", 0.0))


def table(rows, jobs: int) -> str:
    head = ("| run | what | wall [s] | memory [MB] | steps (rejected) | Newton | Krylov | LU/PC set-ups "
            "| assembly F/J [s] | PC set-up [s] | Krylov [s] | RMSE ldf [%-pt] | max [%-pt] |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        def f(k, fmt="{:.1f}"):
            return "" if r[k] is None else fmt.format(r[k])
        if r["status"] != "completed":
            lines.append(f"| {r['label']} | {r['what']} | {f('wall_s')} | | failed: {r['message'][:90]} "
                         "| | | | | | | | |")
            continue
        lines.append(f"| {r['label']} | {r['what']} | {f('wall_s')} | {f('peak_memory_mb', '{:.0f}')} | "
                     f"{r['steps']} ({r['rejected']}) | {r['newton']} | {r['krylov']} | {r['factorisations']} | "
                     f"{f('residual_s')}/{f('jacobian_s')} | {f('pc_setup_s')} | {f('linear_solve_s')} | "
                     f"{r['rmse_ldf_pct']:.3f} | {r['max_err_ldf_pct']:.3f} |")
    note = ("\nWall times with two runs at once on the two cores (shared memory bandwidth).\n"
            if jobs > 1 else "\n")
    return head + "\n".join(lines) + "\n" + note


def plot(rows, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for r in rows:
        if r["status"] != "completed":
            continue
        err = max(r["rmse_ldf_pct"], 1e-4)
        ax.loglog(r["wall_s"], err, "o")
        ax.annotate(r["label"], (r["wall_s"], err), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.axhline(1.0, color="grey", ls="--", lw=0.8)
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("RMSE of ldf_pct against the reference [%-points]")
    ax.set_title(f"{title}: speed versus error")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
