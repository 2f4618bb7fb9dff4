"""Carry a long study (calibration, sensitivity, ladder) from one session to the next: keep the
small part of its results directory under ``benchmarks/results/archive/`` (committed), and lay
it back so that the study resumes where it stopped.

    bin/fenicsx python3 -m benchmarks.archive save results/calibration_tone \
        benchmarks/results/archive/calibration_tone --columns time ldf_pct
    bin/fenicsx python3 -m benchmarks.archive restore benchmarks/results/archive/calibration_tone \
        results/calibration_tone

``save`` keeps every JSON and TOML file of the directory and, of each finished run inside it
(a folder whose run.json says completed or failed), run.json and probes.csv — with
``--columns``, only those probe columns (what the study reads). Fields, slices, checkpoints,
logs and unfinished runs are left out: an unfinished run is started again on resume. ``restore``
copies the kept files back, never over an existing file (nothing a user owns is replaced).
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import sys
from pathlib import Path

KEPT = (".json", ".toml")
SKIPPED = {"fields", "slices", "checkpoints", "checkpoint"}


def finished(run_dir: Path) -> bool:
    info = run_dir / "run.json"
    if not info.exists():
        return False
    try:
        return json.loads(info.read_text()).get("status") in ("completed", "failed")
    except json.JSONDecodeError:
        return False


def trimmed(source: Path, target: Path, columns: list[str] | None) -> None:
    """probes.csv with only ``columns`` (all when None; columns it lacks are skipped)."""
    if not columns:
        shutil.copyfile(source, target)
        return
    with open(source, newline="") as f, open(target, "w", newline="") as g:
        reader = csv.DictReader(f)
        keep = [c for c in columns if c in (reader.fieldnames or [])]
        writer = csv.DictWriter(g, fieldnames=keep, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(reader)


def save(results: Path, archive: Path, columns: list[str] | None) -> int:
    """Keep the small part of ``results`` in ``archive``; returns the number of runs kept."""
    runs = 0
    for path in sorted(results.rglob("*")):
        rel = path.relative_to(results)
        if SKIPPED & set(rel.parts) or not path.is_file():
            continue
        in_run = path.parent != results and (path.parent / "run.json").exists()
        if in_run and not finished(path.parent):
            continue
        target = archive / rel
        if path.name == "probes.csv" and in_run:
            target.parent.mkdir(parents=True, exist_ok=True)
            trimmed(path, target, columns)
            runs += 1
        elif path.suffix in KEPT:
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, target)
    return runs


def restore(archive: Path, results: Path) -> int:
    """Lay ``archive`` back into ``results`` without replacing a file; returns files copied."""
    copied = 0
    for path in sorted(archive.rglob("*")):
        if not path.is_file():
            continue
        target = results / path.relative_to(archive)
        if target.exists():
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, target)
        copied += 1
    return copied


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    s = sub.add_parser("save")
    s.add_argument("results", type=Path)
    s.add_argument("archive", type=Path)
    s.add_argument("--columns", nargs="*", default=None)
    r = sub.add_parser("restore")
    r.add_argument("archive", type=Path)
    r.add_argument("results", type=Path)
    args = parser.parse_args(argv)
    if args.what == "save":
        if not args.results.is_dir():
            print(f"archive: no results directory {args.results}", file=sys.stderr)
            return 2
        print(f"kept {save(args.results, args.archive, args.columns)} finished runs in {args.archive}")
    else:
        if not args.archive.is_dir():
            print(f"archive: no archive {args.archive}", file=sys.stderr)
            return 2
        print(f"restored {restore(args.archive, args.results)} files into {args.results}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
