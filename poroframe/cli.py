"""The ``poroframe`` command line: the core commands and those the plugins register, exiting 0 on success, 1 when a run failed, 2 on bad input (nothing written) and 3 when a run was stopped by SIGTERM/SIGUSR1 (resumable with ``poroframe run --resume DIR``)."""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from poroframe.errors import PluginError, PoroframeError, ScenarioError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_STOPPED = 0, 1, 2, 3
_LABELS = {2: "error", 3: "stopped"}
EXIT_CODES = ("exit status: 0 done; 1 a run failed (a solve did not converge: its results directory "
              "keeps what was computed); 2 bad input (a scenario, option or file refused, nothing "
              "written); 3 interrupted by SIGTERM/SIGUSR1 (resumable with poroframe run --resume DIR "
              "when a checkpoint was written)")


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
    from poroframe.run import check

    registry, scenarios = _load(args)
    for label, sc in scenarios:
        model = check(sc, registry)
        print(f"{args.file}{' [' + label + ']' if label else ''}: ok — phases "
              f"{', '.join(p.name for p in model.phases)}; fields {', '.join(f.name for f in model.fields)}; "
              f"{len(model.dirichlet)} Dirichlet and {len(model.natural)} natural conditions; "
              f"{len(sc.probes)} probes")
    return EXIT_OK


def cmd_run(args) -> int:
    if args.out is not None and not args.out.strip():
        raise ScenarioError("--out", "", "an empty results directory name; give a folder, or leave --out "
                                         "out for results/<metadata.name>")
    if args.resume is not None:
        return _resume(args)
    if not args.file:
        raise ScenarioError("poroframe run", "", "give a scenario file, or --resume DIR")
    from mpi4py import MPI

    from poroframe.run import default_out, run

    registry, scenarios = _load(args)
    out = Path(args.out) if args.out is not None else default_out(scenarios[0][1])
    if len(scenarios) > 1 or scenarios[0][0]:
        return _sweep(args, registry, scenarios, out)
    info = run(scenarios[0][1], registry, out, quiet=args.quiet, overwrite=args.overwrite)
    if MPI.COMM_WORLD.rank == 0:
        print(f"poroframe: {info['status']} in {info['statistics']['wall_time_s']:.1f} s; results in {out}/")
        plots = sorted(out.glob("*.png")) + sorted(out.glob("*/*.png"))
        if plots:
            print("plots: " + ", ".join(str(p) for p in plots))
        if (out / "fields").is_dir() and any((out / "fields").iterdir()):
            print(f"fields (ParaView, VTX): {out / 'fields'}/")
    return EXIT_OK


def _resume(args) -> int:
    from mpi4py import MPI

    from poroframe.run import resume_run

    if args.out is not None:
        raise ScenarioError("--out", "", "--resume continues in its own directory; leave --out out")
    if args.overwrite:
        raise ScenarioError("--overwrite", "", "--resume continues its directory; it replaces nothing")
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


def _sweep(args, registry, scenarios, out: Path) -> int:
    """Every variant checked (model, PETSc options) before anything is written; an existing
    sweep directory replaced only with --overwrite."""
    import shutil

    from mpi4py import MPI

    from poroframe.run import check
    from poroframe.run.output import check_out_dir
    from poroframe.studies.sweep import run_sweep

    comm = MPI.COMM_WORLD
    clear = check_out_dir(out, comm, args.overwrite)
    for _, s in scenarios:
        check(s, registry)
    if clear and comm.rank == 0:
        shutil.rmtree(out)
    comm.barrier()
    summary = run_sweep(scenarios, registry, out, quiet=args.quiet)
    if comm.rank == 0:
        print(f"poroframe: sweep {summary['status']} ({len(scenarios)} variants); results in {out}/, "
              f"all variants in {out}/sweep.png")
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


def cmd_sensitivity(args) -> int:
    from poroframe.studies import sensitivity

    summary = sensitivity.execute(Path(args.file), Path(args.out) if args.out else None, only=args.only,
                                  analyse_only=args.analyse_only)
    if args.only is not None:
        print(f"poroframe sensitivity: sample {summary['sample']}: {summary['status']}")
        return EXIT_STOPPED if summary["status"] == "interrupted" else EXIT_OK
    if "submitted" in summary:                      # [scheduler] wait = false
        print(f"poroframe sensitivity: {summary['runs']} runs: Slurm array job {summary['submitted']}, "
              f"analysis job {summary['analysis_job']} after it")
        return EXIT_OK
    print(f"poroframe sensitivity: {summary['method']}, {summary['runs']} runs "
          f"({len(summary['failed_or_missing'])} failed or missing, excluded), {summary['wall_s']:.0f} s")
    for row in summary["indices"]:
        print("  " + "  ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{v!s:10}" for k, v in row.items()))
    for row in summary["second_order"]:
        print("  " + "  ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{v!s:10}" for k, v in row.items()))
    return EXIT_OK


def cmd_calibrate(args) -> int:
    from poroframe.studies import calibration

    out = Path(args.out) if args.out else None
    summary = calibration.execute(Path(args.file), out)
    print(f"poroframe calibrate: {summary['optimiser']}, {summary['evaluations']} evaluations "
          f"({summary['failed_evaluations']} failed"
          + (f", {summary['unrun_evaluations']} never run: withdrawn or stopped" if summary.get("unrun_evaluations") else "")
          + f"), {summary['wall_s']:.0f} s; objective RMS "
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


@dataclass(frozen=True)
class Command:
    """A ``poroframe`` sub-command (the core's, or one a plugin registers through
    ``poroframe_register_commands``): ``add_arguments(parser)`` declares its arguments,
    ``run(args)`` does it and returns the exit status."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    description: str = ""


def _scenario_arguments(p: argparse.ArgumentParser, optional: bool = False) -> None:
    p.add_argument("file", nargs="?" if optional else None,
                   help="scenario TOML file" + (" (with --resume: optional, then checked against the run's)"
                                                if optional else ""))
    p.add_argument("--set", action="append", metavar="TABLE.KEY=VALUE",
                   help="override a scenario key (repeatable); VALUE is read as TOML")


def _run_arguments(p: argparse.ArgumentParser) -> None:
    _scenario_arguments(p, optional=True)
    p.add_argument("--out", help="results directory (default results/<metadata.name>); new or empty, "
                   "or an existing results directory with --overwrite")
    p.add_argument("--overwrite", action="store_true", help="replace the results directory if it holds "
                   "a finished (completed, failed or interrupted) run; never one holding files that are "
                   "not poroframe's, nor a live run")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument("--resume", metavar="DIR", help="continue the killed, stopped or failed run "
                   "in results directory DIR from its newest good checkpoint (any number of "
                   "ranks; --set may change [solver] and [checkpoint] keys only)")


def _sensitivity_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="study TOML file")
    p.add_argument("--out", help="study directory (default results/<study.name>)")
    p.add_argument("--only", type=int, metavar="I", help="run sample I only (one task of a job array)")
    p.add_argument("--analyse-only", action="store_true", help="analyse the runs there are; run nothing")


def _calibrate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="calibration TOML file")
    p.add_argument("--out", help="calibration directory (default results/<calibration.name>)")


def _no_arguments(p: argparse.ArgumentParser) -> None:
    pass


CORE_COMMANDS = (
    Command("plugins", "list the installed plugins and what each provides", _no_arguments, cmd_plugins),
    Command("schema", "print the reference of every scenario key (Markdown)", _no_arguments, cmd_schema),
    Command("sensitivity", "run and analyse a sensitivity study (study, published design, Saltelli/Sobol, Morris)",
            _sensitivity_arguments, cmd_sensitivity,
            "Runs the samples of STUDY.toml that are not done yet (resumable), then writes indices.csv, "
            "second_order.csv and plots (see docs/sensitivity.md)."),
    Command("calibrate", "fit scenario parameters to a target curve (least squares, multi-start, "
            "differential evolution)", _calibrate_arguments, cmd_calibrate,
            "Fits the parameters of CALIBRATION.toml to the median curve of a target (a plugin's "
            "target kind); resumable; writes the fitted parameters with uncertainty, identifiability, "
            "fit metrics, fit.png and fitted.toml (see docs/calibration.md)."),
    Command("check", "validate a scenario without building anything", _scenario_arguments, cmd_check),
    Command("run", "run a scenario", _run_arguments, cmd_run),
)


def commands(registry) -> tuple[Command, ...]:
    """The core commands, then those the plugins registered; a plugin's command with a core
    command's name is an error naming the plugin."""
    core = {c.name for c in CORE_COMMANDS}
    for name in registry.commands:
        if name in core:
            raise PluginError(f"command {name!r} is registered twice: by poroframe (a core command) and by "
                              f"plugin {registry.provider[('command', name)]!r}")
    return CORE_COMMANDS + tuple(registry.commands[n] for n in sorted(registry.commands))


def build_parser(registry=None) -> argparse.ArgumentParser:
    """The argument parser of every command (the plugins' from ``registry``, default: the installed ones)."""
    parser = argparse.ArgumentParser(prog="poroframe", description=__doc__.split(":", 1)[0] + ".",
                                     epilog=EXIT_CODES)
    parser.add_argument("--version", action="store_true",
                        help="print the versions of poroframe, DOLFINx, PETSc, petsc4py, MPI and BLAS")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command in commands(registry or _registry()):
        p = sub.add_parser(command.name, help=command.help, description=command.description or command.help,
                           epilog=EXIT_CODES)
        command.add_arguments(p)
        p.set_defaults(func=command.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        parser = build_parser()
    except PoroframeError as e:          # plugins that cannot be loaded together
        print(f"poroframe: error: {e}", file=sys.stderr)
        return e.exit_code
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
    except KeyboardInterrupt:           # Ctrl-C: the run's status says interrupted too
        print(f"poroframe {args.command}: stopped: interrupted by the user", file=sys.stderr)
        return EXIT_STOPPED


if __name__ == "__main__":
    sys.exit(main())
