"""Space–time convergence of the phalanx (issue 18): the command line (``plan``, ``run``, ``report``).

SELECTION: ``--sets 1 2 3 --levels 0 1 ... shipped coarse refined --dt 4 2 1 --schemes
backward_euler bdf2 bdf2@0.05 --ranks 1 2``: filters of the default ladder (``runs.LADDER`` and the
reference's checks, ``runs.ladder``; each filter left out: any), or with ``--grid`` the cross product
of the dimensions given (default: all levels, Δt 4…0.25 s, both fixed-step schemes, 1 rank);
``--only-reference``, ``--without-reference``, ``--max-hours H`` (leave out the runs estimated above
H hours, the references excepted). On big meshes pass the Newton tolerance of a big mesh
(docs/solvers.md), e.g. the reference: ``run --only-reference --sets 1 --ranks 2 --set
solver.rtol=1e-7 --set solver.stol=1e-7``.
"""

from __future__ import annotations

import argparse

from .runs import (ADAPTIVE, DTS, LEVELS, NAMED_RUNGS, PUBLISHED, REF_DT, REF_LEVEL, REF_RANKS, REF_SCHEME,
                   REF_SCHEMES, Run, SCHEMES, SETS, ladder, plan, reference_of, scheme_parts, select)
from .store import RESULTS, WORK
from .execute import cmd_plan, cmd_run
from .report import cmd_report


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python3 -m benchmarks.space_time", description=__doc__.splitlines()[0])
    p.add_argument("command", choices=("plan", "run", "report"))
    p.add_argument("--sets", type=int, nargs="+", default=list(SETS), choices=SETS)
    p.add_argument("--grid", action="store_true", help="the cross product of --levels, --dt, --schemes "
                   "and --ranks (default: each one's full list, 1 rank) instead of the default ladder "
                   "(LADDER and the reference's checks) filtered by them")
    p.add_argument("--levels", nargs="+", default=None,
                   help=f"rungs: refinement levels (hxt), R<k> (rim refined) and/or {', '.join(NAMED_RUNGS)}")
    p.add_argument("--dt", type=float, nargs="+", default=None)
    p.add_argument("--schemes", nargs="+", default=None, type=_scheme,
                   help=f"{', '.join(SCHEMES)}, or SCHEME{ADAPTIVE}TOL: probe-controlled steps at TOL %%-points")
    p.add_argument("--ranks", type=int, nargs="+", default=None)
    p.add_argument("--ref-level", default=str(REF_LEVEL), help="the reference's rung (default L8)")
    p.add_argument("--ref-dt", type=float, default=REF_DT, help="the reference's Δt (its first Δt if adaptive)")
    p.add_argument("--ref-scheme", type=_scheme, default=None,
                   help=f"the references' scheme (default: each set's, {REF_SCHEME} or REF_SCHEMES: "
                   + ", ".join(f"Set{k} {v}" for k, v in REF_SCHEMES.items()) + ")")
    p.add_argument("--only-reference", action="store_true", help="only the references of the sets")
    p.add_argument("--without-reference", action="store_true", help="the selected runs without the "
                   "references (which a run selection otherwise includes)")
    p.add_argument("--max-hours", type=float, default=0.0, help="leave out the runs estimated to take "
                   "longer (not the references); 0: none left out")
    p.add_argument("--work", default=str(WORK), help="run directories (fields, checkpoints: not committed)")
    p.add_argument("--results", default=str(RESULTS), help="the small committed outputs")
    p.add_argument("--out", default="", help="report folder (default: the parent of --results)")
    p.add_argument("--budget-minutes", type=float, default=0.0, help="0: no limit")
    p.add_argument("--partial", action="store_true", help="start the next run even if it does not fit "
                   "the budget; it is stopped (checkpointed) when the budget ends")
    p.add_argument("--grace-s", type=float, default=300.0, help="time left for a stopped run to write its "
                   "checkpoint and exit before it is killed; also kept free at the budget's end")
    p.add_argument("--checkpoint-steps", type=int, default=50)
    p.add_argument("--retry-failed", action="store_true")
    p.add_argument("--set", action="append", metavar="TABLE.KEY=VALUE",
                   help="extra scenario override for every run (e.g. time.end=6 for a smoke test)")
    return p


def selection(args) -> tuple[list[Run], int]:
    """The selected runs and the references' rank count: with ``--grid`` the cross product of the
    dimensions given (the reference on the most ranks given); else the default ladder with the
    given dimensions as filters, the references always included and on REF_RANKS (``--ranks 1``
    selects the 1-rank runs, not a second reference on 1 rank)."""
    if args.grid:
        ranks = args.ranks or [1]
        return plan(args.sets, args.levels or [*map(str, LEVELS), *PUBLISHED], args.dt or DTS,
                    args.schemes or SCHEMES, ranks, args.ref_level, args.ref_dt, args.only_reference,
                    args.ref_scheme), max(ranks)
    ref_ranks = REF_RANKS
    by_set = {s: reference_of(s, args.ref_level, args.ref_dt, ref_ranks, args.ref_scheme) for s in args.sets}
    if args.only_reference:
        return list(by_set.values()), ref_ranks
    runs = list(dict.fromkeys(r for s in args.sets for r in ladder([s], by_set[s])))
    refs = set(by_set.values())
    chosen = set(select(runs, rungs=args.levels, dts=args.dt, schemes=args.schemes, ranks=args.ranks))
    return [r for r in runs if r in chosen or r in refs], ref_ranks      # the references whatever the filters


def _scheme(value: str) -> str:
    try:
        scheme_parts(value)
    except SystemExit as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return value


def main(argv=None):
    args = parser().parse_args(argv)
    runs, ref_ranks = selection(args)
    refs = {reference_of(s, args.ref_level, args.ref_dt, ref_ranks, args.ref_scheme) for s in args.sets}
    if args.without_reference:
        if args.only_reference:
            raise SystemExit("space_time: --only-reference and --without-reference exclude each other")
        runs = [r for r in runs if r not in refs]
    if args.command == "plan":
        return cmd_plan(runs, refs, args)
    if args.command == "run":
        return cmd_run(runs, refs, args)
    return cmd_report(runs, {s: reference_of(s, args.ref_level, args.ref_dt, 1, args.ref_scheme)
                             for s in args.sets}, args)
