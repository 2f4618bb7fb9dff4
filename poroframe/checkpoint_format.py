"""The on-disk format of a run's checkpoints and which of them is good: plain files and JSON,
without MPI or DOLFINx, so that a process that only starts runs (a benchmark driver, a job script)
can tell where a run would resume without becoming an MPI process itself.

A checkpoint ``RESULTS/checkpoints/step-NNNNNNNN/`` is good when its ``checkpoint.json`` reads,
has this poroframe's ``FORMAT``, lists every other file with its size and SHA-256 and every listed
file has them, and holds the entries a resume reads (``SHAPE``) with their JSON types. Writing and
loading checkpoints is :mod:`poroframe.run.checkpoint`'s.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

FORMAT = 2          # 2: the observers' states under "observers" (issue 16)
DIRECTORY = "checkpoints"
STATE = "state.bp"
MANIFEST = "checkpoint.json"
HISTORIES = ("probes.csv", "steps.csv")

# the entries of checkpoint.json a resume reads, and their JSON types
SHAPE = {"step": int, "time": (int, float), "problem": dict, "observers": dict, "regions": dict,
         "fingerprint": str, "plugins": dict, "layout": list, "stepper": dict}


@dataclass(frozen=True)
class Found:
    """The checkpoint a run resumes from, and the ones skipped on the way (with why)."""

    path: Path
    manifest: Mapping[str, Any]
    skipped: tuple[str, ...] = field(default=())


def sha256(path: Path) -> str:
    """The SHA-256 of the file ``path`` (hex), read in 4 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 22), b""):
            h.update(chunk)
    return h.hexdigest()


def problem_with(path: Path) -> str | None:
    """Why the checkpoint directory ``path`` is not good, or None if its files are."""
    m = path / MANIFEST
    if not m.is_file():
        return "no checkpoint.json (its write did not finish)"
    try:
        manifest = json.loads(m.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError, OSError):
        return "checkpoint.json is unreadable (not JSON)"
    if not isinstance(manifest, dict):
        return f"checkpoint.json holds a {type(manifest).__name__}, not a table"
    if "format" not in manifest:
        return "checkpoint.json: no entry 'format'"
    if manifest.get("format") != FORMAT:
        return f"checkpoint.json: format {manifest.get('format')!r}; this poroframe reads format {FORMAT}"
    wrong = wrong_files(manifest.get("files"))
    if wrong:
        return f"checkpoint.json: {wrong}"
    for rel, (size, digest) in manifest["files"].items():
        p = path / rel
        if not p.is_file():
            return f"{rel} is missing"
        if p.stat().st_size != size:
            return f"{rel} has {p.stat().st_size} bytes, {size} were written (truncated?)"
        if sha256(p) != digest:
            return f"{rel} does not match its checksum (corrupted)"
    return None


def wrong_files(files: Any) -> str | None:
    """What is wrong with checkpoint.json's ``files`` entry ({relative path: [size, sha256]}), or None."""
    if not isinstance(files, dict):
        return f"entry 'files' is {files!r}, not a table of files"
    for rel, entry in files.items():
        if not (isinstance(entry, list) and len(entry) == 2 and isinstance(entry[0], int)
                and isinstance(entry[1], str)) or not rel or Path(rel).is_absolute() or ".." in Path(rel).parts:
            return f"files entry {rel!r} is not a relative path with [size, sha256]"
    return None


def wrong_shape(manifest: Mapping[str, Any]) -> str | None:
    """What is wrong with the entries a resume reads from a (checksum-good) checkpoint.json, or None."""
    for key, kind in SHAPE.items():
        if key not in manifest:
            return f"no entry {key!r}"
        if isinstance(manifest[key], bool) or not isinstance(manifest[key], kind):
            return f"entry {key!r} is {manifest[key]!r}, of the wrong type"
    stats = manifest["observers"].get("statistics")
    if not (isinstance(stats, dict) and isinstance(stats.get("statistics"), dict)):
        return "observers.statistics is missing or not a table"
    for name, entry in manifest["regions"].items():
        if not (isinstance(entry, list) and len(entry) == 2 and all(isinstance(v, int) for v in entry)):
            return f"regions entry {name!r} is not [dim, tag]"
    return None


def newest_good(out: Path) -> Found | tuple[str, ...] | None:
    """The newest good checkpoint of the results directory ``out``; if there are checkpoints but
    none is good, why each is not (one line each, newest first); None if there are none."""
    skipped = []
    for path in sorted((Path(out) / DIRECTORY).glob("step-*"), reverse=True):
        why = problem_with(path)
        if why is None:
            manifest = json.loads((path / MANIFEST).read_text(encoding="utf-8"))
            wrong = wrong_shape(manifest)
            if wrong is None:
                return Found(path, manifest, tuple(skipped))
            why = f"checkpoint.json: {wrong}"
        skipped.append(f"{path.name}: {why}")
    return tuple(skipped) if skipped else None
