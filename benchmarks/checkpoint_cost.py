"""What checkpoints cost: size, write and read time per checkpoint, and the overhead on a full
protocol.

1. ``size``: phalanx Set1 on ``--mesh-file`` (the published refined mesh by default), the first
   ``--steps`` steps of 1 s on ``--ranks`` ranks with a checkpoint after every step; then the
   run's directory is copied, marked interrupted, and resumed on 1 and on 2 ranks from its newest
   checkpoint, which measures reading (mesh redistribution included) on each rank count.
2. ``overhead``: the full Set1 protocol on the generated phalanx mesh, without checkpoints and
   with one every ``--every`` steps; the overhead is the wall-time difference, and what the run
   itself accounts for (write time, and the factorisations a checkpoint restarts).

Writes ``benchmarks/results/checkpoint_cost.{csv,md}``.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "phalanx_set1_draft.toml"
REFINED = ROOT / "data" / "meshes" / "phalanx_refined.msh"
CHECKPOINT_LINE = re.compile(r"checkpoint checkpoints: step (\d+), t = \S+ s, ([\d.]+) MB in ([\d.]+) s")


def poroframe(args, ranks=1):
    cmd = [sys.executable, "-m", "poroframe.cli", *map(str, args)]
    if ranks > 1:
        cmd = ["mpirun", "-n", str(ranks), *cmd]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr[-3000:]}")


def info(out: Path) -> dict:
    return json.loads((out / "run.json").read_text())


def size(mesh_file: Path, steps: int, ranks: int, work: Path) -> list[dict]:
    out = work / "size"
    if not (out / "run.json").exists() or info(out)["status"] != "completed":
        shutil.rmtree(out, ignore_errors=True)
        poroframe(["run", SCENARIO, "--out", out, "--quiet", "--set", f'geometry.mesh_file="{mesh_file}"',
                   "--set", "time.dt=1.0", "--set", f"time.end={steps}", "--set", "output.every=0",
                   "--set", "output.plot=false", "--set", "checkpoint.every_steps=1",
                   "--set", "checkpoint.keep=100"], ranks)
    run = info(out)
    writes = [(int(s), float(mb), float(sec)) for s, mb, sec in CHECKPOINT_LINE.findall((out / "run.log").read_text())]
    rows = [{"case": "write", "ranks": ranks, "dofs": run["dofs"], "step": s, "mb": mb, "seconds": sec,
             "step_s": round(run["statistics"]["wall_time_s"] / steps, 1)} for s, mb, sec in writes]
    for read_ranks in (1, 2):
        copy = work / f"read_r{read_ranks}"
        if not (copy / "run.json").exists() or info(copy)["status"] != "completed":
            shutil.rmtree(copy, ignore_errors=True)
            shutil.copytree(out, copy)
            marked = dict(info(copy), status="interrupted", pid=0)
            (copy / "run.json").write_text(json.dumps(marked))
            poroframe(["run", "--resume", copy, "--quiet"], read_ranks)
        stats = info(copy)["statistics"]
        rows.append({"case": "read", "ranks": read_ranks, "dofs": run["dofs"],
                     "step": info(copy)["segments"][-1]["from_step"], "mb": writes[-1][1],
                     "seconds": stats["checkpoint_read_s"], "step_s": ""})
    return rows


def overhead(every: int, ranks: int, work: Path) -> list[dict]:
    rows = []
    for label, n in (("none", 0), (f"every {every} steps", every)):
        sets = ["--set", f"checkpoint.every_steps={n}", "--set", "checkpoint.every_wall=0",
                "--set", "checkpoint.every_time=0"]
        out = work / f"overhead_{n}"
        if not (out / "run.json").exists() or info(out)["status"] != "completed":
            shutil.rmtree(out, ignore_errors=True)
            poroframe(["run", SCENARIO, "--out", out, "--quiet", "--set", "output.every=0",
                       "--set", "output.plot=false", *sets], ranks)
        s = info(out)["statistics"]
        rows.append({"case": f"full protocol, {label}", "ranks": ranks, "dofs": info(out)["dofs"],
                     "steps": s["steps"], "wall_s": s["wall_time_s"], "checkpoints": s["checkpoints"],
                     "write_s": s["checkpoint_write_s"], "factorisations": s["factorisations"],
                     "mb": s["checkpoint_mb"]})
    base, with_ = rows
    with_["overhead_pct"] = round(100 * (with_["wall_s"] - base["wall_s"]) / base["wall_s"], 2)
    with_["write_pct"] = round(100 * with_["write_s"] / with_["wall_s"], 2)
    base["overhead_pct"] = base["write_pct"] = 0.0
    return rows


def table(size_rows, overhead_rows) -> str:
    lines = ["| checkpoint | ranks | unknowns | step | MB | seconds |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['case']} | {r['ranks']} | {r['dofs']} | {r['step']} | {r['mb']:.1f} | {r['seconds']:.2f} |"
              for r in size_rows]
    lines += ["", "| run | ranks | unknowns | steps | wall [s] | checkpoints | write [s] | LU | "
              "overhead (wall) | write share |", "|---|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['case']} | {r['ranks']} | {r['dofs']} | {r['steps']} | {r['wall_s']:.1f} | "
              f"{r['checkpoints']} | {r['write_s']:.2f} | {r['factorisations']} | {r['overhead_pct']:+.2f} % | "
              f"{r['write_pct']:.2f} % |" for r in overhead_rows]
    lines += ["", NOTE]
    return "\n".join(lines) + "\n"


NOTE = ("Write: phalanx Set1 on the published refined mesh, a checkpoint after each of the first "
        "steps (mesh, tags, u, p_l, p_b at two levels, porosity), 2 ranks. Read: the same checkpoint "
        "resumed on 1 and on 2 ranks (mesh redistribution included). Overhead: the full protocol on "
        "the generated mesh, 1 rank; a checkpoint also restarts the kept factorisation (the extra LU "
        "column), which is most of its cost. Measured on this machine's 2 cores.")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mesh-file", default=str(REFINED))
    parser.add_argument("--steps", type=int, default=3)
    parser.add_argument("--ranks", type=int, default=2)
    parser.add_argument("--every", type=int, default=50)
    parser.add_argument("--work", default="/tmp/poroframe-checkpoint-cost")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results"))
    parser.add_argument("--skip-overhead", action="store_true")
    args = parser.parse_args(argv)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    size_rows = size(Path(args.mesh_file).resolve(), args.steps, args.ranks, work)
    overhead_rows = [] if args.skip_overhead else overhead(args.every, 1, work)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "checkpoint_cost.csv", "w", newline="") as f:
        keys = sorted({k for r in size_rows + overhead_rows for k in r})
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(size_rows + overhead_rows)
    text = table(size_rows, overhead_rows)
    (out / "checkpoint_cost.md").write_text(text)
    print(text)
    return size_rows, overhead_rows


if __name__ == "__main__":
    main()
