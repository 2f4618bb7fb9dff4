"""The ``poroframe`` command line.

Exit status: 0 success, 1 a run failed, 2 bad input (nothing written).
"""

from __future__ import annotations

import argparse
import sys

import poroframe

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _version(args: argparse.Namespace) -> int:
    from poroframe.environment import versions

    for name, value in versions().items():
        print(f"{name:10s} {value}")
    return EXIT_OK


def _not_yet(args: argparse.Namespace) -> int:
    print(f"poroframe {args.command}: not implemented yet", file=sys.stderr)
    return EXIT_BAD_INPUT


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="poroframe", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="store_true",
                        help="print the versions of poroframe, DOLFINx, PETSc, petsc4py, MPI and BLAS")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser("plugins", help="list the installed plugins and what each provides")
    p.set_defaults(func=_not_yet)
    p = sub.add_parser("check", help="validate a scenario file without running it")
    p.add_argument("file")
    p.set_defaults(func=_not_yet)
    p = sub.add_parser("run", help="run a scenario")
    p.add_argument("file")
    p.add_argument("--out", help="results directory")
    p.set_defaults(func=_not_yet)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        return _version(args)
    if args.command is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
