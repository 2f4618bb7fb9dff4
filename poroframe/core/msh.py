"""A cheap text scan of a gmsh ``.msh`` file (MSH 2.2 or 4.1) that refuses a damaged one before
gmsh reads it: sections opened and closed, the counts of ``$Nodes`` and ``$Elements``, the
``$PhysicalNames`` table (the named regions)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from poroframe.core.geometry import Region
from poroframe.errors import ScenarioError

_MARKER = re.compile(rb"^\$(\w+)[ \t\r]*$", re.M)
VERSIONS = ("2.2", "4.1")
REQUIRED = ("MeshFormat", "PhysicalNames", "Nodes", "Elements")


class MshError(ValueError):
    """What is wrong with a ``.msh`` file, at a 1-based ``line`` (0: the whole file)."""

    def __init__(self, line: int, message: str):
        self.line = line
        super().__init__(f"line {line}: {message}" if line else message)


@dataclass(frozen=True)
class Section:
    """``$name`` … ``$Endname``: byte offsets of its body and the 1-based line of ``$name``."""

    name: str
    line: int
    start: int
    end: int


def _line(data: bytes, offset: int) -> int:
    return data.count(b"\n", 0, offset) + 1


def sections(data: bytes) -> dict[str, Section]:
    """The sections of a ``.msh`` file, each closed by its end marker (the first of a name kept)."""
    out: dict[str, Section] = {}
    open_: tuple[str, int, int] | None = None
    for m in _MARKER.finditer(data):
        name = m.group(1).decode()
        if open_ is None:
            if name.startswith("End"):
                raise MshError(_line(data, m.start()), f"${name} closes no open section")
            open_ = (name, _line(data, m.start()), m.end() + 1)
        elif name == "End" + open_[0]:
            out.setdefault(open_[0], Section(open_[0], open_[1], open_[2], m.start()))
            open_ = None
    if open_ is not None:
        raise MshError(open_[1], f"section ${open_[0]} is never closed by $End{open_[0]}: the file "
                                 "is truncated")
    return out


def _body(data: bytes, s: Section) -> list[bytes]:
    return data[s.start:s.end].split(b"\n")[:-1] if s.end > s.start else []


def _ints(line: bytes, n: int, where: str, at: int) -> list[int]:
    try:
        values = [int(v) for v in line.split()[:n]]
    except ValueError:
        values = []
    if len(values) < n:
        what = f"{n} integers" if n > 1 else "an integer"
        raise MshError(at, f"{where}: expected {what}, got {line.decode(errors='replace')[:60]!r}")
    return values


def _count(data: bytes, s: Section) -> int:
    """The number of lines of a section's body."""
    return data.count(b"\n", s.start, s.end)


def _check_counts(data: bytes, s: Section, version: str) -> None:
    """The line count of ``$Nodes`` / ``$Elements`` against the counts in their headers."""
    first = data[s.start:data.find(b"\n", s.start, s.end)] if s.end > s.start else b""
    lines = _count(data, s)
    if version == "2.2":
        (n,) = _ints(first, 1, f"${s.name}: the count", s.line + 1)
        expected = n + 1
    else:
        blocks, n = _ints(first, 2, f"${s.name}: the header (blocks, count)", s.line + 1)
        expected = 1 + blocks + (2 * n if s.name == "Nodes" else n)
    if n == 0:
        raise MshError(s.line, f"${s.name} is empty: the file has no mesh")
    if lines != expected:
        raise MshError(s.line, f"${s.name} holds {lines} lines where its header announces {expected}: "
                               "the file is damaged or truncated")


def physical_names(data: bytes, s: Section) -> dict[str, Region]:
    """The ``$PhysicalNames`` table: ``dim tag "name"`` lines after their count."""
    body = _body(data, s)
    if not body:
        raise MshError(s.line, "$PhysicalNames is empty")
    (n,) = _ints(body[0], 1, "$PhysicalNames: the count", s.line + 1)
    if n != len(body) - 1:
        raise MshError(s.line + 1, f"$PhysicalNames announces {n} names and holds {len(body) - 1}")
    regions = {}
    for i, line in enumerate(body[1:], start=s.line + 2):
        dim, tag = _ints(line, 2, "$PhysicalNames: dimension and tag", i)
        name = line.decode(errors="replace").split(maxsplit=2)[2:3]
        name = name[0].strip().strip('"') if name else ""
        if not 0 <= dim <= 3 or not name:
            raise MshError(i, f"$PhysicalNames: expected 'dim tag \"name\"' with dim 0..3, got "
                              f"{line.decode(errors='replace')[:60]!r}")
        regions[name] = Region(name, dim, tag)
    return regions


def scan(path: Path) -> dict[str, Region]:
    """The named regions of a ``.msh`` file, after checking its structure; raises MshError.

    ASCII files: every section closed, the counts of ``$Nodes`` and ``$Elements`` against their
    lines, the ``$PhysicalNames`` table. Binary files: their sections' markers only.
    """
    data = Path(path).read_bytes()
    if not data.strip():
        raise MshError(0, "the file is empty")
    if not data.lstrip().startswith(b"$MeshFormat"):
        raise MshError(1, "not a gmsh .msh file (it does not start with $MeshFormat)")
    found = sections(data)
    missing = [name for name in REQUIRED if name not in found]
    if missing:
        raise MshError(0, f"no {', '.join('$' + m for m in missing)} section"
                          + ("" if missing != ["PhysicalNames"] else ": regions must be named")
                          + (" (truncated?)" if "Elements" in missing else ""))
    head = _body(data, found["MeshFormat"])[:1] or [b""]
    fields = head[0].split()
    version = fields[0].decode(errors="replace") if fields else ""
    if version not in VERSIONS or len(fields) < 2 or fields[1] not in (b"0", b"1"):
        raise MshError(found["MeshFormat"].line + 1, f"unsupported format {head[0][:40]!r}; allowed: "
                                                     f"MSH {' or '.join(VERSIONS)}, ASCII or binary")
    regions = physical_names(data, found["PhysicalNames"])
    if fields[1] == b"0":
        for name in ("Nodes", "Elements"):
            _check_counts(data, found[name], version)
    return regions


def regions(path: Path, source: str, where: str) -> dict[str, Region]:
    """:func:`scan` of the file that scenario key ``where`` names, a damaged file refused as a
    ScenarioError naming it (and the line)."""
    try:
        return scan(path)
    except MshError as e:
        raise ScenarioError(source, where, f"{path}: {e}; expected a gmsh .msh file (MSH 2.2 or 4.1) "
                                           "with named physical groups") from None
    except OSError as e:
        raise ScenarioError(source, where, f"cannot read {path}: {e.strerror or e}") from None


def msh_physical_names(path: Path) -> dict[str, Region]:
    """Named physical groups of a gmsh ``.msh`` file (MSH 2.2 or 4.1), read as text after a check
    of its structure (:func:`scan`; raises MshError), without gmsh."""
    return scan(path)
