"""CSV tables of result rows (one dict a row), floats written exactly (repr)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np


def cell(value):
    """A value as written: floats as their repr, anything else as it is."""
    return repr(float(value)) if isinstance(value, (float, np.floating)) else value


def write_rows(path: Path, rows: list[dict]) -> None:
    """``rows`` as CSV, the header the union of their keys in first-seen order; nothing if empty."""
    if not rows:
        return
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows({k: cell(v) for k, v in r.items()} for r in rows)
