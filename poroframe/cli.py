"""The ``poroframe`` command line.

Exit status: 0 success, 1 a run failed, 2 bad input (nothing written), 3 a run stopped by
SIGTERM/SIGUSR1 (resumable with ``poroframe run --resume DIR``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from poroframe.errors import PoroframeError, ScenarioError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
_LABELS = {2: "error", 3: "stopped"}


def _registry():
    from poroframe.core.plugin import load_registry

    return load_registry()


def _load(args):
    """The registry and the validated scenarios [(label, Scenario)] (one unless [sweep])."""
    from poroframe.studies.sweep import load_all

    registry = _registry()
    return registry, load_all(args.file, registry, args.set or ())


def cmd_version(args) -> int:
    from poroframe.environment import versions

    for name, value in versions().items():
        print(f"{name:10s} {value}")
    return EXIT_OK


def cmd_plugins(args) -> int:
    registry = _registry()
    print("plugins (entry-point group 'poroframe'):")
    for name, dist in registry.plugins:
        print(f"  {name:28s} {dist}")
        provided = [f"{what} {label}" for (what, label), plugin in sorted(registry.provider.items())
                    if plugin == name]
        for item in provided:
            print(f"      provides {item}")
    return EXIT_OK


def cmd_check(args) -> int:
    from poroframe.core.model import prepare

    registry, scenarios = _load(args)
    for label, sc in scenarios:
        model = prepare(sc, registry)
        print(f"{args.file}{' [' + label + ']' if label else ''}: ok — phases "
              f"{', '.join(p.name for p in model.phases)}; fields {', '.join(f.name for f in model.fields)}; "
              f"{len(model.dirichlet)} Dirichlet and {len(model.natural)} natural conditions; "
              f"{len(sc.probes)} probes")
    return EXIT_OK


def cmd_run(args) -> int:
    from poroframe.run import default_out, resume_run, run

    from mpi4py import MPI

    from poroframe.studies.sweep import run_sweep

    if args.resume:
        if args.out:
            raise ScenarioError("--out", "", "--resume continues in its own directory; leave --out out")
        before = _status(args.resume)
        info = resume_run(Path(args.resume), _registry(), overrides=args.set or (),
                          scenario_file=Path(args.file) if args.file else None, quiet=args.quiet)
        if MPI.COMM_WORLD.rank == 0:
            if before == "completed":
                print(f"poroframe: {args.resume} is a completed run; nothing to resume")
            else:
                seg = info["segments"][-1]
                print(f"poroframe: resumed from step {seg['from_step']} ({seg['checkpoint']}); "
                      f"{info['status']} in {info['statistics']['wall_time_s']:.1f} s; results in {args.resume}/")
        return EXIT_OK
    if not args.file:
        raise ScenarioError("poroframe run", "", "give a scenario file, or --resume DIR")
    registry, scenarios = _load(args)
    out = Path(args.out) if args.out else default_out(scenarios[0][1])
    if len(scenarios) > 1 or scenarios[0][0]:
        summary = run_sweep(scenarios, registry, out, quiet=args.quiet)
        if MPI.COMM_WORLD.rank == 0:
            print(f"poroframe: sweep {summary['status']} ({len(scenarios)} variants); results in {out}/, "
                  f"all variants in {out}/sweep.png")
        return EXIT_OK
    info = run(scenarios[0][1], registry, out, quiet=args.quiet)
    if MPI.COMM_WORLD.rank == 0:
        print(f"poroframe: {info['status']} in {info['statistics']['wall_time_s']:.1f} s; results in {out}/")
        plots = sorted(out.glob("*.png")) + sorted(out.glob("*/*.png"))
        if plots:
            print("plots: " + ", ".join(str(p) for p in plots))
        if (out / "fields").is_dir() and any((out / "fields").iterdir()):
            print(f"fields (ParaView, VTX): {out / 'fields'}/")
    return EXIT_OK


def _status(out) -> str | None:
    from mpi4py import MPI

    from poroframe.run.output import read_info

    status = None
    if MPI.COMM_WORLD.rank == 0:
        try:
            status = read_info(Path(out)).get("status")
        except PoroframeError:
            status = None
    return MPI.COMM_WORLD.bcast(status, root=0)


def cmd_experiment(args) -> int:
    from poroframe_ldf import experiment

    result = experiment.report(Path(args.data), Path(args.out), args.simulations or ())
    print(f"{'quantity':34s} {'poroframe':>18s} {'study':>18s}")
    for key, (median, iqr, n) in result["levels"].items():
        study = experiment.STUDY.get(key)
        ref = f"{study[0]:7.1f} ± {study[1]:6.1f}" if study else ""
        print(f"{key:34s} {median:7.1f} ± {iqr:6.1f}  {ref:>18s}   (n = {n})")
    for group, (median, iqr) in result["basal_pu"].items():
        s = experiment.STUDY_BASAL[group]
        print(f"{'basal flow ' + group + ' [AU]':34s} {median:7.1f} ± {iqr:6.1f}  {s[0]:7.1f} ± {s[1]:6.1f}")
    for key, (stat, p) in result["ranksums"].items():
        ref = experiment.STUDY_RANKSUMS_P.get(key)
        print(f"{'rank-sum ' + key:34s} t = {stat:5.2f}, p = {p:.2g}" + (f"   (study p = {ref})" if ref else ""))
    sd = result["sex_difference"]
    print(f"{'men vs women median curves':34s} RMS {sd['rms_pct_points']:.1f} %-points, permutation p = "
          f"{sd['p_value']:.2f} (sexes reassigned among {sd['subjects']['men'] + sd['subjects']['women']} subjects)")
    for row in result.get("simulations", []):
        print(f"{row['simulation']}: RMSE {row['rmse_pct_points']:.1f} %-points against the median, "
              f"{100 * row['fraction_in_iqr']:.0f} % of the time inside the IQR")
    print(f"poroframe: experiment written to {args.out}/")
    return EXIT_OK


def cmd_sensitivity(args) -> int:
    from poroframe.studies import sensitivity

    summary = sensitivity.execute(Path(args.file), Path(args.out) if args.out else None, only=args.only,
                                  analyse_only=args.analyse_only)
    if args.only is not None:
        print(f"poroframe sensitivity: sample {summary['sample']}: {summary['status']}")
        return EXIT_OK
    print(f"poroframe sensitivity: {summary['method']}, {summary['runs']} runs "
          f"({len(summary['failed_or_missing'])} failed or missing, excluded), {summary['wall_s']:.0f} s")
    for row in summary["indices"]:
        print("  " + "  ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{v:10s}" for k, v in row.items()))
    for row in summary["second_order"]:
        print("  " + "  ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{v:10s}" for k, v in row.items()))
    return EXIT_OK


def cmd_calibrate(args) -> int:
    from poroframe.studies import calibration

    out = Path(args.out) if args.out else None
    summary = calibration.execute(Path(args.file), out)
    print(f"poroframe calibrate: {summary['optimiser']}, {summary['evaluations']} evaluations "
          f"({summary['failed_evaluations']} failed), {summary['wall_s']:.0f} s; objective RMS "
          f"{summary['objective_rms_pct_points']:.2f} %-points")
    for p in summary["parameters"]:
        if p["fitted"]:
            ci = f"95 % [{p['ci95_low']:.4g}, {p['ci95_high']:.4g}]"
            state = ("determined" if p["determined"] else "NOT determined") + (", at a bound" if p["at_bound"] else "")
        else:
            ci, state = "fixed", p["fixed_by"]
        print(f"  {p['parameter']:8s} {p['value']:12.5g}  {ci:34s} {state}")
    for m in summary["metrics"]:
        print(f"  {m['model']:16s} RMSE {m['rmse_pct_points']:6.1f} %-points, {100 * m['fraction_in_iqr']:3.0f} % "
              "of the time inside the IQR")
    print(f"poroframe calibrate: results in {summary['out']}/ "
          "(fit.json, parameters.csv, fit_metrics.csv, fit.png, fitted.toml)")
    return EXIT_OK


def cmd_schema(args) -> int:
    from poroframe.core.schema import reference

    print(reference(_registry()))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="poroframe", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="store_true",
                        help="print the versions of poroframe, DOLFINx, PETSc, petsc4py, MPI and BLAS")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser("plugins", help="list the installed plugins and what each provides")
    p.set_defaults(func=cmd_plugins)
    p = sub.add_parser("schema", help="print the reference of every scenario key (Markdown)")
    p.set_defaults(func=cmd_schema)
    p = sub.add_parser("experiment", help="analyse the in-vivo LDF recordings; compare simulations",
                       description="Median/IQR corridors, ischaemia and hyperaemia levels, Wilcoxon "
                                   "rank-sum tests between sexes (see poroframe_ldf.experiment), and with "
                                   "--simulations the comparison figure and fit metrics.")
    p.add_argument("data", help="folder of LDF recordings with index.csv (e.g. data/ldf)")
    p.add_argument("--out", default="results/experiment", help="output folder")
    p.add_argument("--simulations", nargs="*", metavar="RUN", help="results directories with an ldf_pct probe")
    p.set_defaults(func=cmd_experiment)
    p = sub.add_parser("sensitivity", help="run and analyse a sensitivity study (study, Saltelli/Sobol, Morris)",
                       description="Runs the samples of STUDY.toml that are not done yet (resumable), then "
                                   "writes indices.csv, second_order.csv and plots (see docs/sensitivity.md).")
    p.add_argument("file", help="study TOML file")
    p.add_argument("--out", help="study directory (default results/<study.name>)")
    p.add_argument("--only", type=int, metavar="I", help="run sample I only (one task of a job array)")
    p.add_argument("--analyse-only", action="store_true", help="analyse the runs there are; run nothing")
    p.set_defaults(func=cmd_sensitivity)
    p = sub.add_parser("calibrate", help="fit scenario parameters to LDF recordings (least squares, "
                       "multi-start, differential evolution)",
                       description="Fits the parameters of CALIBRATION.toml to the median LDF curve of a "
                                   "group of recordings; resumable; writes the fitted parameters with "
                                   "uncertainty, identifiability, fit metrics, fit.png and fitted.toml "
                                   "(see docs/calibration.md).")
    p.add_argument("file", help="calibration TOML file")
    p.add_argument("--out", help="calibration directory (default results/<calibration.name>)")
    p.set_defaults(func=cmd_calibrate)
    for name, func, text in (("check", cmd_check, "validate a scenario without building anything"),
                             ("run", cmd_run, "run a scenario")):
        p = sub.add_parser(name, help=text, description=text)
        if name == "run":
            p.add_argument("file", nargs="?", help="scenario TOML file (with --resume: optional, then "
                                                   "checked against the run's)")
        else:
            p.add_argument("file", help="scenario TOML file")
        p.add_argument("--set", action="append", metavar="TABLE.KEY=VALUE",
                       help="override a scenario key (repeatable); VALUE is read as TOML")
        p.set_defaults(func=func)
        if name == "run":
            p.add_argument("--out", help="results directory (default results/<metadata.name>)")
            p.add_argument("--quiet", action="store_true", help="no progress line")
            p.add_argument("--resume", metavar="DIR", help="continue the killed, stopped or failed run "
                           "in results directory DIR from its newest good checkpoint (any number of "
                           "ranks; --set may change [solver] and [checkpoint] keys only)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        return cmd_version(args)
    if args.command is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return args.func(args)
    except PoroframeError as e:
        print(f"poroframe {args.command}: {_LABELS.get(e.exit_code, 'failed')}: {e}", file=sys.stderr)
        return e.exit_code


if __name__ == "__main__":
    sys.exit(main())
