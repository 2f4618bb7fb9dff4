"""Linear-solver variants on the state of a real run: each variant resumes its own copy of an
interrupted run's newest checkpoint for a few steps, and the table gives the Krylov iterations and
wall time of each step against the run's own options (issue 18: the L8 reference's Krylov growth).

    bin/fenicsx python3 -m benchmarks.preconditioner_variants RUN_DIR --steps 2 --ranks 2 \\
        --variant baseline \\
        --variant 'p_amg=fieldsplit_p_pc_type="hypre",fieldsplit_p_pc_hypre_type="boomeramg"' \\
        --variant 'u_sor2=fieldsplit_u_mg_levels_ksp_max_it=2,ksp_max_it=100' \\
        --work /work/keep/pc_variants --out benchmarks/results/preconditioner_variants_L8

A variant is ``NAME`` (the run's options as they are) or ``NAME=OPTION=VALUE,...``: raw PETSc
options of ``[solver.petsc]`` (VALUE read as TOML), passed with ``poroframe run --resume --set``.
RUN_DIR is never written: each variant's copy is ``WORK/NAME`` (replaced on every call). A copy
is stopped with SIGUSR1 once its steps.csv holds ``--steps`` new rows (poroframe stops after the
step; mpirun forwards the signal to every rank). Every variant restarts from the same checkpoint,
so each starts with a freshly built preconditioner. Run it on an idle machine: the variants run one
after another and their wall times are compared. Writes OUT.md and OUT.csv.
"""

from __future__ import annotations

import argparse
import csv
import os
import shutil
import signal
import subprocess
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from benchmarks.space_time.execute import resume_command
from poroframe.checkpoint_format import newest_good

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Variant:
    """A name and the raw PETSc options (``key=value`` in TOML) laid over the run's own."""

    name: str
    options: tuple[str, ...] = ()

    def overrides(self) -> list[str]:
        return [f"solver.petsc.{o}" for o in self.options]


def parse_variant(text: str) -> Variant:
    """``NAME`` or ``NAME=OPTION=VALUE,OPTION=VALUE``."""
    name, _, rest = text.partition("=")
    options = tuple(o.strip() for o in rest.split(",") if o.strip()) if rest else ()
    if not name or any("=" not in o for o in options):
        raise SystemExit(f"variant {text!r}: expected NAME or NAME=OPTION=VALUE[,OPTION=VALUE...]")
    return Variant(name, options)


def step_rows(steps_csv: Path) -> list[dict]:
    if not steps_csv.exists():
        return []
    with open(steps_csv) as f:
        return list(csv.DictReader(f))


def checkpoint_steps(d: Path) -> int:
    """The steps where a resume of the copy ``d`` starts: the steps.csv of the checkpoint the
    resume takes (the newest good one, :func:`poroframe.checkpoint_format.newest_good`), copied
    over the copy's (the run's steps.csv may be ahead of it, with steps made after the checkpoint,
    which the resume computes again and which must not count as the variant's)."""
    found = newest_good(d)
    if isinstance(found, tuple):
        raise SystemExit(f"{d}: no good checkpoint to resume from: " + "; ".join(found))
    if found is not None:
        shutil.copyfile(found.path / "steps.csv", d / "steps.csv")
    return len(step_rows(d / "steps.csv"))


def new_steps(rows: Sequence[dict], before: int) -> list[dict]:
    """The steps after the first ``before`` rows, each with its own wall time [s] (steps.csv's
    ``wall_s`` is cumulative; the first new step's includes the resumed run's set-up)."""
    out, prev = [], float(rows[before - 1]["wall_s"]) if before else 0.0
    for r in rows[before:]:
        w = float(r["wall_s"])
        out.append({"time": float(r["time"]), "dt": float(r["dt"]), "newton": int(r["newton"]),
                    "krylov": int(r["krylov"]), "factorisations": int(r["factorisations"]),
                    "step_wall_s": w - prev})
        prev = w
    return out


def run_variant(source: Path, v: Variant, work: Path, steps: int, ranks: int, grace_s: float) -> list[dict]:
    d = work / v.name
    if d.exists():
        shutil.rmtree(d)
    shutil.copytree(source, d, ignore=shutil.ignore_patterns("*.driver.log"))
    before = checkpoint_steps(d)
    cmd = resume_command(d, ranks, v.overrides())
    with open(d / "variant.log", "w") as log:
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                env=dict(os.environ, OMP_NUM_THREADS="1"))
        signalled = None
        while proc.poll() is None:
            if signalled is None and len(step_rows(d / "steps.csv")) >= before + steps:
                os.killpg(proc.pid, signal.SIGUSR1)
                signalled = _time.monotonic()
            elif signalled is not None and _time.monotonic() - signalled > grace_s:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            _time.sleep(1.0)
    rows = new_steps(step_rows(d / "steps.csv"), before)
    if not rows:
        raise SystemExit(f"variant {v.name}: no step was computed (exit {proc.returncode}); see {d / 'variant.log'}")
    return rows[:steps]


def table(results: dict[str, list[dict]], variants: Sequence[Variant], source: Path, ranks: int) -> str:
    names = list(results)
    n = max(len(r) for r in results.values())
    lines = [f"# Linear-solver variants on the state of `{source.name}`", "",
             f"Each variant resumed its own copy of `{source}`'s newest checkpoint on {ranks} rank(s) "
             "(a fresh preconditioner) and computed the same steps; Krylov iterations summed over "
             "the step's Newton iterations; wall: the step's own (the first includes the resume's set-up). "
             f"Generated by `benchmarks/preconditioner_variants.py` on {os.uname().nodename}, one variant at "
             "a time.", "", "Options:", ""]
    for v in variants:
        lines.append(f"- `{v.name}`: " + (", ".join(f"`{o}`" for o in v.options) or "the run's own"))
    lines += ["", "| step | t [s] | Δt [s] | " + " | ".join(f"{k} Krylov | {k} wall [s]" for k in names) + " |",
              "|---:|---:|---:|" + "---:|---:|" * len(names)]
    base = results[names[0]]
    for i in range(n):
        cells = []
        for k in names:
            r = results[k][i] if i < len(results[k]) else None
            cells += [str(r["krylov"]), f"{r['step_wall_s']:.1f}"] if r else ["", ""]
        lines.append(f"| {i + 1} | {base[i]['time']:.2f} | {base[i]['dt']:.3g} | " + " | ".join(cells) + " |")
    totals = [(k, sum(r["krylov"] for r in results[k]), sum(r["step_wall_s"] for r in results[k])) for k in names]
    lines += ["", "| variant | Krylov, all steps | wall, all steps [s] | wall / first variant's |", "|---|---:|---:|---:|"]
    lines += [f"| {k} | {kr} | {w:.1f} | {w / totals[0][2]:.2f} |" for k, kr, w in totals]
    return "\n".join(lines) + "\n"


def write_csv(results: dict[str, list[dict]], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["variant", "step", "time", "dt", "newton", "krylov", "factorisations", "step_wall_s"])
        for k, rows in results.items():
            for i, r in enumerate(rows):
                w.writerow([k, i + 1, r["time"], r["dt"], r["newton"], r["krylov"], r["factorisations"],
                            f"{r['step_wall_s']:.3f}"])


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", type=Path, help="an interrupted run's results directory (not written)")
    ap.add_argument("--variant", action="append", required=True, help="NAME or NAME=OPTION=VALUE,...")
    ap.add_argument("--steps", type=int, default=2)
    ap.add_argument("--ranks", type=int, default=1)
    ap.add_argument("--work", type=Path, required=True, help="where the copies go (replaced per variant)")
    ap.add_argument("--out", type=Path, required=True, help="OUT.md and OUT.csv are written")
    ap.add_argument("--grace-s", type=float, default=300.0)
    args = ap.parse_args(argv)
    variants = [parse_variant(t) for t in args.variant]
    if len({v.name for v in variants}) != len(variants):
        raise SystemExit("variant names must differ")
    if not (args.source / "checkpoints").is_dir():
        raise SystemExit(f"{args.source}: no checkpoints/ to resume from")
    if args.work.resolve() == args.source.resolve() or args.source.resolve() in args.work.resolve().parents:
        raise SystemExit("--work must not be the run's directory or inside it")
    args.work.mkdir(parents=True, exist_ok=True)
    results = {}
    for v in variants:
        results[v.name] = run_variant(args.source, v, args.work, args.steps, args.ranks, args.grace_s)
        print(f"{v.name}: " + ", ".join(f"{r['krylov']} Krylov {r['step_wall_s']:.1f} s" for r in results[v.name]),
              flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".md").write_text(table(results, variants, args.source, args.ranks))
    write_csv(results, args.out.with_suffix(".csv"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
