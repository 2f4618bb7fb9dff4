"""The scalable solver (issue 17): Krylov iterations against the mesh and the ranks, weak scaling
on 1–2 ranks, and the published refined mesh's full Set1 protocol.

    bin/fenicsx python3 -m benchmarks.solver_scalability iterations [--end 10]
    bin/fenicsx python3 -m benchmarks.solver_scalability protocol [--ranks 2] [--set KEY=VALUE ...]
    bin/fenicsx python3 -m benchmarks.solver_scalability against-chord [--end 60] [--ranks 2]

``iterations``: phalanx Set1 with the ``fieldsplit`` preset over the first ``--end`` seconds
(Δt = 1 s: the inlet ramp and the start of the stabilised state) on generated meshes (all three
sizes times s = 1, 0.6, 0.45, 0.3: 1.7k to 42k cells) and the published refined mesh, on 1 and 2
ranks: Newton and Krylov iterations, Krylov iterations per Newton iteration, seconds per step,
peak memory per rank. Weak scaling: s = 0.6 on 1 rank against s = 0.45 (2.1× the unknowns) on 2.
Writes ``solver_iterations.{csv,md}``.

``against-chord``: fieldsplit and chord with the same (FAST) step control over the first ``--end``
seconds of the refined mesh's protocol: steps, iterations, wall time, memory and the largest
difference of their ldf_pct; writes ``solver_against_chord.{csv,md}``.

``protocol``: the full 855 s protocol on the refined mesh with the fieldsplit preset (plus the
``--set`` overrides: e.g. the time scheme and step control), on ``--ranks`` ranks; writes
``solver_protocol.{csv,md}`` (wall time, peak memory per rank, steps, iterations) and keeps its
probes as ``solver_protocol_probes.csv`` (small) for the comparison with other runs.

Completed runs in ``--work`` are reused unless ``--fresh``. Wall times mean something only on an
otherwise idle machine: run one benchmark at a time.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).parent / "results"
SCENARIO = ROOT / "scenarios" / "phalanx_set1_draft.toml"
REFINED = ROOT / "data" / "meshes" / "phalanx_refined.msh"
SIZES = {"size_probe": 0.5e-3, "size_inlet": 1.0e-3, "size_far": 1.5e-3}   # phalanx_set1_draft.toml
QUIET = ["output.every=0", "output.plot=false", "checkpoint.every_steps=0"]


def mesh_sets(mesh: str) -> list[str]:
    """``--set`` values of a mesh: "s=0.45" scales the generated sizes, "refined" reads the .msh."""
    if mesh == "refined":
        return [f'geometry.mesh_file="{REFINED}"']
    s = float(mesh.split("=")[1])
    return [f"geometry.{k}={v * s!r}" for k, v in SIZES.items()]


def run(out: Path, sets: list[str], ranks: int, fresh: bool) -> dict:
    """run.json of a phalanx Set1 run (reused if completed)."""
    info_path = out / "run.json"
    if not fresh and info_path.exists() and json.loads(info_path.read_text())["status"] == "completed":
        return json.loads(info_path.read_text())
    if out.exists():
        shutil.rmtree(out)
    return _poroframe(["run", str(SCENARIO), "--quiet", "--out", str(out)], QUIET + sets, ranks, info_path)


def _poroframe(args: list[str], sets: list[str], ranks: int, info_path: Path) -> dict:
    """Run ``poroframe ARGS --set ...`` (under mpirun on several ranks); the run's run.json."""
    cmd = [sys.executable, "-m", "poroframe.cli", *args]
    for s in sets:
        cmd += ["--set", s]
    if ranks > 1:
        cmd = ["mpirun", "-n", str(ranks), *cmd]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        print(proc.stderr[-3000:], file=sys.stderr)
    return json.loads(info_path.read_text())


def row(label: str, ranks: int, info: dict) -> dict:
    s = info["statistics"]
    steps, newton = max(1, s["steps"]), max(1, s["newton_iterations"])
    return {"mesh": label, "ranks": ranks, "cells": info.get("cells"), "unknowns": info.get("dofs"),
            "preset": info.get("solver_preset"), "status": info["status"], "steps": s["steps"],
            "newton": s["newton_iterations"], "krylov": s["linear_iterations"],
            "krylov_per_newton": s["linear_iterations"] / newton, "newton_per_step": s["newton_iterations"] / steps,
            "pc_builds": s["factorisations"], "step_s": s["wall_time_s"] / steps, "wall_s": s["wall_time_s"],
            "peak_memory_mb": s.get("peak_memory_mb"), **{f"{k}_s": v for k, v in s.get("profile_s", {}).items()}}


def iterations(args) -> list[dict]:
    meshes = ["s=1", "s=0.6", "s=0.45", "s=0.3", "refined"]
    plan = [(m, 1) for m in meshes] + [(m, 2) for m in ("s=0.6", "s=0.45", "refined")]
    rows = []
    for mesh, ranks in plan:
        sets = mesh_sets(mesh) + [f"time.end={args.end}", "time.dt=1.0", 'solver.preset="fieldsplit"']
        info = run(Path(args.work) / f"it_{mesh}_r{ranks}", sets, ranks, args.fresh)
        rows.append(row(mesh, ranks, info))
        print(json.dumps(rows[-1]), flush=True)
    write(rows, "solver_iterations", iterations_table(rows) + f"\nMachine: {args.machine}.\n")
    return rows


def iterations_table(rows: list[dict]) -> str:
    lines = ["| mesh | ranks | cells | unknowns | Newton/step | Krylov/Newton | PC builds | s/step | "
             "peak memory per rank [MB] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['mesh']} | {r['ranks']} | {r['cells']} | {r['unknowns']} | {r['newton_per_step']:.2f} | "
                     f"{r['krylov_per_newton']:.1f} | {r['pc_builds']} | {r['step_s']:.2f} | "
                     f"{r['peak_memory_mb'] / r['ranks']:.0f} |")
    k = sorted(r["krylov_per_newton"] for r in rows)
    middle = k[len(k) // 2]
    lines.append("")
    lines.append(f"Krylov iterations per Newton iteration: {k[0]:.1f} to {k[-1]:.1f} over "
                 f"{min(r['cells'] for r in rows)} to {max(r['cells'] for r in rows)} cells on 1 and 2 ranks, "
                 f"{100 * (k[0] / middle - 1):+.0f} % to {100 * (k[-1] / middle - 1):+.0f} % of the median "
                 f"{middle:.1f}. Peak memory per rank: the run's peak resident memory summed over ranks, "
                 "divided by the ranks.")
    weak = {(r["mesh"], r["ranks"]): r for r in rows}
    a, b = weak.get(("s=0.6", 1)), weak.get(("s=0.45", 2))
    if a and b:
        lines.append(f"Weak scaling (measured): s = 0.6 on 1 rank, {a['unknowns']} unknowns, {a['step_s']:.2f} s/step; "
                     f"s = 0.45 on 2 ranks, {b['unknowns'] / 2:.0f} unknowns per rank, {b['step_s']:.2f} s/step: "
                     f"efficiency {a['step_s'] / b['step_s'] * (b['unknowns'] / 2) / a['unknowns']:.2f} "
                     "(time per unknown per rank).")
    return "\n".join(lines) + "\n"


def protocol(args) -> dict:
    """One full-protocol run, labelled ``--label``: its row replaces the row of that label in
    solver_protocol.csv (the other configurations stay), its probes are kept as
    solver_protocol_probes[_LABEL].csv, and every row's ldf_pct is compared with the reference
    run's (solver_reference_probes.csv, see ``reference``) where that exists."""
    name = "" if args.label == "default" else f"_{args.label}"
    out = Path(args.work) / f"protocol{name}_r{args.ranks}"
    sets = mesh_sets("refined") + ['solver.preset="fieldsplit"'] + list(args.set)
    info = run(out, sets, args.ranks, args.fresh)
    r = {"label": args.label, **row("refined", args.ranks, info), "overrides": " ".join(args.set)}
    shutil.copy(out / "probes.csv", RESULTS / f"solver_protocol_probes{name}.csv")
    rows = [old for old in _read_rows("solver_protocol") if old.get("label", "default") != args.label] + [r]
    for each in rows:
        each.update(_against_reference(each.get("label", "default")))
    notes = "".join(f"- {each.get('label', 'default')}: {ROW_NOTES[each.get('label', 'default')]}\n"
                    for each in rows if each.get("label", "default") in ROW_NOTES)
    write(rows, "solver_protocol", protocol_table(rows) + f"\nMachine: {args.machine}.\n" + REFERENCE_NOTE
          + ("\nCode of each row:\n" + notes if notes else ""))
    print(json.dumps(r), flush=True)
    return r        # with its error against the reference (updated in place above)


# what code each labelled row ran (the rows of earlier versions are kept, not rerun)
ROW_NOTES = {
    "bdf2-0.4": "measured in the previous session (idle machine), commit 4878eae: Eisenstat-Walker without the safeguard, rejected steps halved, no restart at load onsets",
    "inexact": "this session, commit 1cbe9e5 with its Kelley safeguard; rejected steps halved, no restart at load onsets",
    "fast": "commit c5d0a74 and later: safeguard, rejections by the estimate's factor, restart at load onsets",
    "fast-0.2": "as fast, probe tolerance 0.2",
    "fast-sor": "commit 31cff34: as fast-0.2, with the fieldsplit preset's SOR smoother on the u block, the Jacobian lagged once per solve (JACOBIAN_LAG 2), no lifting once the iterate meets the Dirichlet values, and the AMG rebuilt when dt changed by 5x (refactor_dt_ratio)",
    "fast-sor-now": "fast-sor's options rerun on the code of 2026-12-15 (commit 1986439), beside fast-sor-p3",
    "fast-sor-p3": "as fast-sor-now, with three BoomerAMG V-cycles on the p block (fieldsplit_p_pc_hypre_boomeramg_max_iter=3), the cure of the L8 reference's Krylov growth (benchmarks/results/space_time_findings.md)",
    "p3-again": "fast-sor's options on the code of 2026-12-15 evening (the fieldsplit preset with three V-cycles on p), rerun beside p-lu",
    "p-lu": "as p3-again, the p block solved by MUMPS LU instead of BoomerAMG (the cure of the Set2 L8 reference's linear failures, benchmarks/results/space_time_findings.md); 25 s of unit tests ran beside it, so its wall time is an upper bound",
}

REFERENCE_NOTE = ("\nldf_pct against the time-converged reference on the same mesh "
                  "(solver_reference_probes.csv: BDF2, probe tolerance 0.05 %-points, dt_max 10 s, Newton rtol 1e-7), "
                  "interpolated linearly onto each run's accepted times after the stabilisation; "
                  "RMSE and largest |error| in %-points.\n")


def _read_rows(name: str) -> list[dict]:
    path = RESULTS / f"{name}.csv"
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _ldf(path: Path) -> tuple[list[float], list[float]]:
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["ldf_pct"]]
    return [float(r["time"]) for r in rows], [float(r["ldf_pct"]) for r in rows]


def _against_reference(label: str) -> dict:
    """RMSE and largest |error| of a run's ldf_pct against the reference run, %-points."""
    name = "" if label == "default" else f"_{label}"
    ref, run_ = RESULTS / "solver_reference_probes.csv", RESULTS / f"solver_protocol_probes{name}.csv"
    if not (ref.exists() and run_.exists()):
        return {"rmse_ldf_pct": "", "max_ldf_pct": ""}
    tr, vr = _ldf(ref)
    t, v = _ldf(run_)
    t, v = np.array(t), np.array(v)
    keep = (t >= tr[0]) & (t <= tr[-1])
    e = v[keep] - np.interp(t[keep], tr, vr)
    return {"rmse_ldf_pct": float(np.sqrt(np.mean(e ** 2))), "max_ldf_pct": float(np.max(np.abs(e)))}


def reference(args) -> dict:
    """The time-converged reference: the full protocol on the refined mesh with BDF2 and a small
    probe tolerance (``--set`` overrides on top); resumable (checkpoints every 25 steps: the same
    command continues an interrupted run); its probes are kept as solver_reference_probes.csv."""
    out = Path(args.work) / f"reference_r{args.ranks}"
    sets = (mesh_sets("refined") + ['solver.preset="fieldsplit"', *REFERENCE_SETS] + list(args.set))
    info = _resume_or_run(out, sets, args.ranks)
    if info["status"] == "completed":
        shutil.copy(out / "probes.csv", RESULTS / "solver_reference_probes.csv")
    print(json.dumps(row("refined", args.ranks, info)), flush=True)
    return info


# the fastest configuration measured within 1 %-point RMS of the reference (solver_protocol.md)
FAST = ['time.scheme="bdf2"', "time.adaptive=true", 'time.predictor="linear"', 'time.error_probe="ldf_pct"',
        "time.probe_tolerance=0.2", "time.dt_max=20.0", "solver.rtol=1e-5", "solver.stol=1e-5",
        "solver.refactor_dt_ratio=5.0"]

REFERENCE_SETS = ['time.scheme="bdf2"', "time.adaptive=true", 'time.predictor="linear"',
                  'time.error_probe="ldf_pct"', "time.probe_tolerance=0.05", "time.dt_max=10.0",
                  "solver.rtol=1e-7", "solver.stol=1e-7", "checkpoint.every_steps=25", "checkpoint.keep=1"]


def against_chord(args) -> list[dict]:
    """fieldsplit (FAST) and chord with the same step control on the refined mesh over the first
    ``--end`` seconds (the first loading ramp, the hold, the unloading onset), on ``--ranks``
    ranks: the step sequences and ldf_pct of the two presets compared where both have steps
    (ldf_pct of fieldsplit interpolated onto chord's accepted times), with wall time and memory."""
    rows, probes = [], {}
    for preset in ("chord", "fieldsplit"):
        out = Path(args.work) / f"window_{preset}_end{args.end:g}_r{args.ranks}"
        sets = mesh_sets("refined") + [f'solver.preset="{preset}"', *FAST, f"time.end={args.end}"]
        info = run(out, sets, args.ranks, args.fresh)
        probes[preset] = _ldf(out / "probes.csv")
        rows.append({"preset": preset, **row("refined", args.ranks, info)})
    (tc, vc), (tf, vf) = probes["chord"], probes["fieldsplit"]
    e = np.interp(tc, tf, vf) - np.asarray(vc)
    same_steps = len(tc) == len(tf) and bool(np.allclose(tc, tf, rtol=0, atol=1e-9))
    lines = ["| preset | ranks | steps | Newton | Krylov | wall [s] | peak memory per rank [MB] |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['preset']} | {r['ranks']} | {r['steps']} | {r['newton']} | {r['krylov']} | "
                     f"{float(r['wall_s']):.0f} | {float(r['peak_memory_mb']) / int(r['ranks']):.0f} |")
    text = "\n".join(lines) + (
        f"\n\nRefined mesh, Set1, t = 0-{args.end:g} s, both presets with the FAST settings ({' '.join(FAST)}). "
        f"Accepted times {'identical' if same_steps else 'different'} ({len(tc)} and {len(tf)} outputs). "
        f"ldf_pct of fieldsplit against chord over t >= 5 s: max |difference| {np.max(np.abs(e)):.2e} %-points, "
        f"RMS {np.sqrt(np.mean(e ** 2)):.2e}.\n\nMachine: {args.machine}.\n")
    for r in rows:
        r.update(max_ldf_diff=float(np.max(np.abs(e))), same_steps=same_steps)
    write(rows, "solver_against_chord", text)
    print(text, flush=True)
    return rows


def _resume_or_run(out: Path, sets: list[str], ranks: int) -> dict:
    info_path = out / "run.json"
    if info_path.exists() and json.loads(info_path.read_text())["status"] == "completed":
        return json.loads(info_path.read_text())
    if (out / "checkpoints").exists():           # an interrupted run: continue it as it was set up
        return _poroframe(["run", "--resume", str(out), "--quiet"], [], ranks, info_path)
    quiet = [q for q in QUIET if not q.startswith("checkpoint")]
    return _poroframe(["run", str(SCENARIO), "--quiet", "--out", str(out)], quiet + sets, ranks, info_path)


def protocol_table(rows: list[dict]) -> str:
    lines = ["| label | ranks | unknowns | overrides | status | steps | Newton | Krylov | wall [s] | "
             "peak memory per rank [MB] | ldf_pct RMSE [%-pt] | max [%-pt] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        rmse, top = r.get("rmse_ldf_pct", ""), r.get("max_ldf_pct", "")
        lines.append(f"| {r.get('label', 'default')} | {r['ranks']} | {r['unknowns']} | {r['overrides'] or '—'} | "
                     f"{r['status']} | {r['steps']} | {r['newton']} | {r['krylov']} | {float(r['wall_s']):.0f} | "
                     f"{float(r['peak_memory_mb']) / int(r['ranks']):.0f} | "
                     f"{'' if rmse == '' else f'{float(rmse):.3f}'} | {'' if top == '' else f'{float(top):.3f}'} |")
    return "\n".join(lines) + "\n"


def write(rows: list[dict], name: str, markdown: str) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(RESULTS / f"{name}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    (RESULTS / f"{name}.md").write_text(markdown)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    a = sub.add_parser("iterations")
    a.add_argument("--end", type=float, default=10.0)
    p = sub.add_parser("protocol")
    p.add_argument("--label", default="default", help="names the configuration's row")
    r = sub.add_parser("reference")
    c = sub.add_parser("against-chord")
    c.add_argument("--end", type=float, default=60.0)
    for q in (p, r, c):
        q.add_argument("--ranks", type=int, default=2)
    for q in (p, r):
        q.add_argument("--set", action="append", default=[])
    for q in (a, p, r, c):
        q.add_argument("--work", default="/tmp/poroframe-solver")
        q.add_argument("--fresh", action="store_true")
        q.add_argument("--machine", default="this 2-core machine, nothing else running",
                       help="how the machine was used while measuring (written under the table)")
    args = parser.parse_args(argv)
    return {"iterations": iterations, "protocol": protocol, "reference": reference,
            "against-chord": against_chord}[args.what](args)


if __name__ == "__main__":
    main()
