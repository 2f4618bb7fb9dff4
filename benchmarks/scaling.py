"""Strong scaling on 1 and 2 ranks (time per step by phase), and a weak-scaling projection to
64 ranks from the measured costs (issue 6).

    bin/fenicsx python3 -m benchmarks.scaling [--mesh-file PATH] [--end 8] [--presets direct chord]

Each preset runs the same window of the phalanx protocol (``--end`` seconds, fixed Δt = 1 s) on
1 and 2 ranks. Per step and per phase (PETSc's event log, the slowest rank): residual assembly,
Jacobian assembly, preconditioner set-up (LU factorisation or AMG hierarchy), Krylov/triangular
solves, and the rest (probes, mesh motion, internal variables, Python). Writes
``scaling.csv``, ``scaling.png`` and ``scaling.md``. Completed runs in ``--work`` are reused
unless ``--fresh``.

The weak-scaling PROJECTION (not a measurement) keeps the unknowns per rank of the 1-rank run
and scales each measured phase cost with the textbook complexity of its algorithm for 3-D
meshes of N = P·n unknowns on P ranks: assembly and the rest O(n) per rank (constant); sparse
LU factorisation O(N²) flops shared by P ranks, so O(P) per rank at fixed n; triangular solves
O(N^{4/3})/P = O(P^{1/3}); AMG set-up and V-cycles O(n) plus a log₂P latency term whose size is
the measured 2-rank excess over 1 rank. Parallel efficiency of MUMPS is optimistic here (it
assumes ideal speed-up of the flops), so the projected direct/chord times are lower bounds.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PHASES = ("residual", "jacobian", "pc_setup", "linear_solve")
PRESET_SETS = {
    "direct": ['solver.preset="direct"'],
    "chord": ['solver.preset="chord"', "solver.max_iterations=40"],
    "lagged": ['solver.preset="lagged"'],
    "fieldsplit": ['solver.preset="fieldsplit"'],
}


def measure(preset: str, ranks: int, common: list[str], work: Path, fresh: bool = False) -> dict:
    out = work / f"{preset}_r{ranks}"
    done = (out / "run.json").exists() and json.loads((out / "run.json").read_text())["status"] == "completed"
    if fresh or not done:
        _run(preset, ranks, common, out)
    return _row(preset, ranks, out)


def _run(preset: str, ranks: int, common: list[str], out: Path) -> None:
    cmd = [sys.executable, "-m", "poroframe.cli", "run", str(ROOT / "scenarios" / "phalanx_set1_draft.toml"),
           "--quiet", "--out", str(out), "--set", "output.every=0", "--set", "output.plot=false"]
    for s in common + PRESET_SETS[preset]:
        cmd += ["--set", s]
    if ranks > 1:
        cmd = ["mpirun", "-n", str(ranks), *cmd]
    subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)


def _row(preset: str, ranks: int, out: Path) -> dict:
    info = json.loads((out / "run.json").read_text())
    s = info["statistics"]
    steps = max(1, s["steps"])
    row = {"preset": preset, "ranks": ranks, "dofs": info.get("dofs"), "status": info["status"],
           "steps": s["steps"], "newton": s["newton_iterations"], "factorisations": s["factorisations"],
           "wall_s": s["wall_time_s"], "peak_memory_mb": s.get("peak_memory_mb")}
    prof = s.get("profile_s", {})
    for p in PHASES:
        row[f"{p}_per_step_s"] = prof.get(p, 0.0) / steps
    loop = _loop_time(out)
    row["step_s"] = loop / steps
    row["other_per_step_s"] = max(0.0, row["step_s"] - sum(row[f"{p}_per_step_s"] for p in PHASES))
    return row


def _loop_time(out: Path) -> float:
    with open(out / "steps.csv") as f:
        rows = list(csv.DictReader(f))
    return float(rows[-1]["wall_s"]) if rows else 0.0


def project(one: dict, two: dict, ranks: int) -> float:
    """Projected time per step [s] at ``ranks`` ranks with the 1-rank unknowns per rank."""
    direct = one["preset"] in ("direct", "chord", "lagged")
    t = one["residual_per_step_s"] + one["jacobian_per_step_s"] + one["other_per_step_s"]
    if direct:
        t += one["pc_setup_per_step_s"] * ranks + one["linear_solve_per_step_s"] * ranks ** (1 / 3)
    else:
        latency = max(0.0, (two["pc_setup_per_step_s"] + two["linear_solve_per_step_s"]) * 2
                      - (one["pc_setup_per_step_s"] + one["linear_solve_per_step_s"]))
        t += one["pc_setup_per_step_s"] + one["linear_solve_per_step_s"] + latency * math.log2(ranks)
    return t


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mesh-file", default="")
    parser.add_argument("--end", type=float, default=8.0)
    parser.add_argument("--presets", nargs="*", default=["direct", "chord"])
    parser.add_argument("--name", default="")
    parser.add_argument("--work", default="/tmp/poroframe-scaling")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results"))
    parser.add_argument("--fresh", action="store_true", help="rerun completed runs in --work")
    args = parser.parse_args(argv)
    common = [f"time.end={args.end}", "time.dt=1.0"]
    if args.mesh_file:
        common.append(f'geometry.mesh_file="{Path(args.mesh_file).resolve()}"')
    name = args.name or ("scaling_refined" if args.mesh_file else "scaling_coarse")
    work = Path(args.work) / name
    rows = []
    for preset in args.presets:
        one = measure(preset, 1, common, work, args.fresh)
        two = measure(preset, 2, common, work, args.fresh)
        one["speedup"], two["speedup"] = 1.0, one["step_s"] / two["step_s"] if two["step_s"] else float("nan")
        for r in (one, two):
            r["projection"] = ""
            rows.append(r)
            print(json.dumps(r), flush=True)
        for p in (4, 8, 16, 32, 64):
            rows.append({"preset": preset, "ranks": p, "dofs": one["dofs"] * p, "status": "PROJECTION",
                         "step_s": project(one, two, p), "projection": "weak scaling, model"})
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(out / f"{name}.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    (out / f"{name}.md").write_text(table(rows))
    plot(rows, out / f"{name}.png", name)
    return rows


def table(rows) -> str:
    lines = ["| preset | ranks | unknowns | s/step | residual | Jacobian | PC set-up | solves | other "
             "| speed-up | memory [MB] |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["status"] == "PROJECTION":
            lines.append(f"| {r['preset']} | {r['ranks']} | {r['dofs']} | {r['step_s']:.2f} "
                         "| | | | | | PROJECTION (weak scaling) | |")
            continue
        lines.append(f"| {r['preset']} | {r['ranks']} | {r['dofs']} | {r['step_s']:.2f} | "
                     + " | ".join(f"{r[f'{p}_per_step_s']:.2f}" for p in (*PHASES, "other"))
                     + f" | {r['speedup']:.2f} | {r['peak_memory_mb']:.0f} |")
    return "\n".join(lines) + "\n"


def plot(rows, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for preset in dict.fromkeys(r["preset"] for r in rows):
        meas = [r for r in rows if r["preset"] == preset and r["status"] != "PROJECTION"]
        proj = [r for r in rows if r["preset"] == preset and r["status"] == "PROJECTION"]
        line, = ax.loglog([r["ranks"] for r in meas], [r["step_s"] for r in meas], "o-", label=f"{preset} measured")
        ax.loglog([meas[0]["ranks"]] + [r["ranks"] for r in proj], [meas[0]["step_s"]] + [r["step_s"] for r in proj],
                  "--", color=line.get_color(), label=f"{preset} weak-scaling PROJECTION")
    ax.set_xlabel("ranks")
    ax.set_ylabel("time per step [s]")
    ax.set_title(f"{title}: 1-2 ranks measured, 4-64 projected")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
