"""Compare two runs' probes.csv column by column: the largest absolute and relative difference.

    python3 -m benchmarks.compare_probes RUN_A RUN_B [--tolerance 1e-12]

Exit 0 when every value agrees to ``tolerance`` relative to its column's largest magnitude
(the same times, the same columns, blanks in the same places), 1 otherwise.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path


def read(path: Path) -> tuple[list[str], list[list[float | None]]]:
    with open(path / "probes.csv" if path.is_dir() else path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    return rows[0], [[float(v) if v != "" else None for v in row] for row in rows[1:]]


def compare(a: Path, b: Path) -> list[tuple[str, float, float]]:
    """[(column, max absolute difference, max difference relative to the column's scale)]."""
    ha, ra = read(a)
    hb, rb = read(b)
    if ha != hb or len(ra) != len(rb):
        raise SystemExit(f"different tables: {len(ha)}x{len(ra)} vs {len(hb)}x{len(rb)} "
                         f"(columns {'equal' if ha == hb else 'differ'})")
    out = []
    for j, name in enumerate(ha):
        pairs = [(x[j], y[j]) for x, y in zip(ra, rb)]
        if any((p is None) != (q is None) for p, q in pairs):
            out.append((name, math.inf, math.inf))
            continue
        values = [(p, q) for p, q in pairs if p is not None]
        scale = max([abs(p) for p, _ in values] + [1e-300])
        diff = max([abs(p - q) for p, q in values] + [0.0])
        out.append((name, diff, diff / scale))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", type=Path)
    parser.add_argument("b", type=Path)
    parser.add_argument("--tolerance", type=float, default=1e-12)
    args = parser.parse_args(argv)
    rows = compare(args.a, args.b)
    print(f"| probe | max abs. difference | max rel. difference |\n|---|---:|---:|")
    for name, d, r in rows:
        print(f"| `{name}` | {d:.3g} | {r:.3g} |")
    worst = max(r for _, _, r in rows)
    print(f"\nlargest relative difference {worst:.3g} (tolerance {args.tolerance:g}): "
          f"{'identical to tolerance' if worst <= args.tolerance else 'DIFFERENT'}")
    return 0 if worst <= args.tolerance else 1


if __name__ == "__main__":
    sys.exit(main())
