"""The files of a sensitivity study: the design, the per-run table and the plots of the indices."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from poroframe.errors import ScenarioError
from poroframe.run.output import atomic_write


def write_design(path: Path, names, X, labels) -> None:
    """``samples.csv``; a study directory that holds another design is refused."""
    text = ",".join(["index", "label", *names]) + "\n" + "".join(
        ",".join([str(i), labels[i], *(repr(float(v)) for v in row)]) + "\n" for i, row in enumerate(X))
    if path.exists():
        if path.read_text() != text:
            raise ScenarioError(str(path), "", "the study directory holds another design (the study "
                                "file changed): use another --out")
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, text)        # array tasks may write it at once: never half-written


def write_runs(path: Path, names, quantity: str, X, labels, Y, statuses) -> None:
    """``runs.csv``: per sample its values, quantity and status."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", "label", *names, quantity, "status"])
        for i, row in enumerate(X):
            w.writerow([i, labels[i], *map(repr, map(float, row)), repr(float(Y[i])), statuses[i]])


def plot(out: Path, rows: list[dict], second: list[dict], title: str) -> None:
    """``indices.png`` (bars with confidence intervals) and ``second_order.png`` (heat map)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r["parameter"] for r in rows]
    _bars(plt, out / "indices.png", names, rows, title)
    if second:
        _heat_map(plt, out / "second_order.png", names, second)


def _bars(plt, path: Path, names, rows, title: str) -> None:
    keys = [k for k in ("S1", "ST", "mu_star", "S1_second_order_fit", "S1_true_x", "S1_ls", "S1_pce", "ST_pce")
            if k in rows[0]]
    fig, ax = plt.subplots(figsize=(1.2 + 1.1 * len(names) * len(keys) / 2, 3.2))
    width = 0.8 / len(keys)
    for k, key in enumerate(keys):
        vals = [r[key] for r in rows]
        conf = [r.get(f"{key}_conf", 0.0) for r in rows]
        ax.bar(np.arange(len(names)) + k * width, vals, width, yerr=conf, capsize=3, label=key)
    ax.set_xticks(np.arange(len(names)) + width * (len(keys) - 1) / 2, names)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _heat_map(plt, path: Path, names, second) -> None:
    M = np.full((len(names), len(names)), np.nan)
    for s in second:
        a, b = s["pair"].split(":")
        M[names.index(a), names.index(b)] = M[names.index(b), names.index(a)] = s.get("S2", s.get("S2_pce"))
    fig, ax = plt.subplots(figsize=(4.2, 3.6))
    image = ax.imshow(M, cmap="viridis")
    ax.set_xticks(range(len(names)), names)
    ax.set_yticks(range(len(names)), names)
    for i in range(len(names)):
        for j in range(len(names)):
            if np.isfinite(M[i, j]):
                ax.text(j, i, f"{M[i, j]:.2f}", ha="center", va="center", fontsize=7, color="w")
    fig.colorbar(image, ax=ax, label="S2")
    ax.set_title("second-order indices", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
