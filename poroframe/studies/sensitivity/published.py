"""The published sensitivity design (Lavigne et al. section 2.7; MODEL.md "Facts of the published
sensitivity analysis"): a design file of absolute parameter values, one run per row, and the two
estimators of its regression slopes θ.

Design file (CSV; lines starting with ``#`` are comments)::

    run,E,L_l,L_b,alpha,K,p_inlet,written_x
    REF,2e5,1e-14,1e-9,3,1000,4000,
    L_b=5e-9,2e5,1e-14,5e-9,3,1000,800,L_b=9

``run``: a unique name, the first row ``REF`` (the base point); one column per ``[parameters.*]``
of the study holding the value *as written* (the scenario key's value is ``scale`` × it, the
study's ``[design.scale]``); ``written_x`` (optional): ``NAME=x; NAME=x``, the relative variation
the published implementation wrote for that parameter of that run instead of
x = (p − p_REF)/p_REF. A run varies one analysed parameter (first order, label ``oat:NAME``) or
two (a pair, ``pair:A:B``); ``coupled`` parameters (the inlet pressure ∝ 1/L_b) are set with them
and not analysed.

Estimators on the relative variations x and r_k = Var_k − 1:

* ``published`` (as implemented): θ_i = Σ_k r_k / Σ_k x_k over the runs of parameter i (the
  solution of the *scalar* equation Σ_k (r_k − θ_i x_k) = 0), θ_ij = Σ_k r_k / Σ_k x_i x_j over
  the runs of the pair; undefined (NaN, left out of the sums of θ²) where the denominator is
  zero — the E×α, L_b×α and α×K pairs of the published design, whose α = 2 and 4 variations
  (∓1/3) cancel;
* ``ls`` (least squares): θ_i = Σ x_k r_k / Σ x_k², and θ_ij the least-squares slope of the
  pair's residual r_k − θ_i x_i − θ_j x_j on x_i x_j.

Indices: S_i = θ_i²/Σθ_i² (first order) and S_i, S_ij = θ²/(Σθ_i² + Σθ_ij²) (second order).
"""

from __future__ import annotations

import csv
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from poroframe.errors import ScenarioError

RUN, WRITTEN = "run", "written_x"
SAME = 1e-9          # relative difference below which a value is REF's
ZERO = 1e-9          # |Σx| / Σ|x| below which the published estimator's denominator is zero


@dataclass(frozen=True)
class Design:
    """A published design read from its file.

    Attributes:
        source: the design file.
        runs: the run names, ``REF`` first.
        values: (runs, parameters) values of the scenario keys [their units] (written × scale).
        written: (runs, parameters) the written relative variations; NaN where none is written.
        analysed: the names of the analysed parameters (the study's, less the coupled ones).
        labels: per run ``base``, ``oat:NAME`` or ``pair:A:B``.
    """

    source: Path
    runs: tuple[str, ...]
    values: np.ndarray
    written: np.ndarray
    analysed: tuple[str, ...]
    labels: tuple[str, ...]


def read_design(path: Path, ranges, scale: Mapping[str, float], coupled: Sequence[str]) -> Design:
    """Read and check a design file against the study's parameter ranges (``ranges``: their
    names, keys and bounds); every error names the file, the run and the column."""
    path = Path(path)
    names = [r.name for r in ranges]
    header, rows = _read_rows(path)
    missing = [n for n in names if n not in header]
    unknown = [h for h in header if h not in (RUN, WRITTEN, *names)]
    if RUN not in header or missing or unknown or len(set(header)) != len(header):
        raise ScenarioError(str(path), "header", f"columns {header}; expected {RUN!r}, one per study "
                            f"parameter ({', '.join(names)}) and optionally {WRITTEN!r}"
                            + (f"; missing {missing}" if missing else "") + (f"; unknown {unknown}" if unknown else ""))
    runs = tuple(row[RUN].strip() for row in rows)
    if not runs or runs[0] != "REF":
        raise ScenarioError(str(path), "REF", "the first run must be named REF (the base point)")
    twice = sorted({r for r in runs if runs.count(r) > 1 or not r})
    if twice:
        raise ScenarioError(str(path), "run", f"run names must be unique and not empty: {twice}")
    factors = np.array([scale.get(n, 1.0) for n in names])
    values = np.array([[_number(path, row, n) for n in names] for row in rows]) * factors
    for k, r in itertools.product(range(len(runs)), range(len(ranges))):
        if not ranges[r].minimum * (1 - SAME) <= values[k, r] <= ranges[r].maximum * (1 + SAME):
            raise ScenarioError(str(path), f"{runs[k]}.{names[r]}", f"{values[k, r] / factors[r]:g} (× scale "
                                f"{factors[r]:g}) is outside the study's range [{ranges[r].minimum:g}, "
                                f"{ranges[r].maximum:g}] of parameters.{names[r]}")
    analysed = tuple(n for n in names if n not in coupled)
    labels = tuple(_label(path, runs[k], values[k], values[0], names, analysed) for k in range(len(runs)))
    written = np.array([_written(path, runs[k], row.get(WRITTEN) or "", labels[k], names)
                        for k, row in enumerate(rows)])
    return Design(path, runs, values, written, analysed, labels)


def _read_rows(path: Path) -> tuple[list[str], list[dict]]:
    try:
        lines = [line for line in path.read_text().splitlines() if line.strip() and not line.lstrip().startswith("#")]
    except OSError as e:
        raise ScenarioError(str(path), "", f"cannot read the design file: {e}") from None
    if not lines:
        raise ScenarioError(str(path), "", "an empty design file")
    reader = csv.reader(lines)
    header = [h.strip() for h in next(reader)]
    rows = []
    for n, cells in enumerate(reader, start=2):
        if len(cells) != len(header):
            raise ScenarioError(str(path), f"row {n}", f"{len(cells)} cells for {len(header)} columns {header}")
        rows.append(dict(zip(header, cells)))
    return header, rows


def _number(path: Path, row: dict, name: str) -> float:
    text = row[name].strip()
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value <= 0:
        raise ScenarioError(str(path), f"{row[RUN].strip()}.{name}", f"{text!r} is not a positive finite number")
    return value


def _label(path: Path, run: str, v: np.ndarray, ref: np.ndarray, names, analysed) -> str:
    """``base``, ``oat:NAME`` or ``pair:A:B`` from the analysed parameters that differ from REF's."""
    varied = [n for i, n in enumerate(names) if n in analysed and abs(v[i] - ref[i]) > SAME * abs(ref[i])]
    if run == "REF":
        return "base"
    if len(varied) not in (1, 2):
        raise ScenarioError(str(path), run, f"varies {varied or 'no parameter'}; a run varies one or two of "
                            f"{', '.join(analysed)} from REF")
    return ("oat:" if len(varied) == 1 else "pair:") + ":".join(varied)


def _written(path: Path, run: str, text: str, label: str, names) -> list[float]:
    """One run's written relative variations (NaN: none), from ``NAME=x; NAME=x``."""
    out = [math.nan] * len(names)
    varied = label.split(":")[1:]
    for item in filter(None, (s.strip() for s in text.split(";"))):
        name, _, value = (s.strip() for s in item.partition("="))
        try:
            x = float(value)
        except ValueError:
            x = math.nan
        if name not in varied or not math.isfinite(x):
            raise ScenarioError(str(path), f"{run}.{WRITTEN}", f"{item!r}: expected NAME=x with NAME one of "
                                f"the parameters this run varies ({', '.join(varied) or 'none'}) and x a number")
        out[names.index(name)] = x
    return out


# ----------------------------------------------------------------------------- estimators
def variations(design: Design, written: bool) -> np.ndarray:
    """(runs, parameters) relative variations (p − p_REF)/p_REF; with ``written``, those of the
    written_x column where given."""
    x = (design.values - design.values[0]) / design.values[0]
    return np.where(np.isfinite(design.written), design.written, x) if written else x


def _slope(kind: str, x: np.ndarray, r: np.ndarray) -> float:
    """θ of r ≈ θ x: ``published`` Σr/Σx, ``ls`` Σxr/Σx²; NaN without runs, and NaN where the
    denominator vanishes (Σx = 0 to rounding: variations that cancel, as α = 2 and 4 about 3)."""
    den = np.sum(x) if kind == "published" else np.dot(x, x)
    num = np.sum(r) if kind == "published" else np.dot(x, r)
    if not len(x) or abs(den) <= ZERO * np.sum(np.abs(x) if kind == "published" else x * x):
        return math.nan
    return float(num / den)


def fit(kind: str, labels: Sequence[str], x: np.ndarray, Y: np.ndarray, names: Sequence[str],
        analysed: Sequence[str]) -> tuple[dict, dict]:
    """(θ_i by name, θ_ij by (a, b)) of estimator ``kind`` (``published`` or ``ls``) from the
    relative variations ``x`` (columns: ``names``) and the quantities ``Y`` (NaN: dropped); the
    pairs are those the labels name, in the order of ``analysed``."""
    labels, ok = np.asarray(labels), np.isfinite(Y)
    col = {n: names.index(n) for n in analysed}
    theta1 = {}
    for n in analysed:
        rows = (labels == f"oat:{n}") & ok
        theta1[n] = _slope(kind, x[rows, col[n]], Y[rows] - 1.0)
    theta2 = {}
    for a, b in itertools.combinations(analysed, 2):
        if not (labels == f"pair:{a}:{b}").any():
            continue                          # a pair the design does not have
        rows = (labels == f"pair:{a}:{b}") & ok
        xa, xb, r = x[rows, col[a]], x[rows, col[b]], Y[rows] - 1.0
        if kind == "ls":                  # the interaction: what the first-order parts leave
            r = r - theta1[a] * xa - theta1[b] * xb
        theta2[(a, b)] = _slope(kind, xa * xb, r)
    return theta1, theta2


def shares(theta1: Mapping[str, float], theta2: Mapping[tuple, float]) -> tuple[dict, dict, dict]:
    """(S_i first order θ_i²/Σθ_i², S_i and S_ij of the second order θ²/(Σθ_i² + Σθ_ij²))."""
    s1 = sum(t ** 2 for t in theta1.values() if math.isfinite(t))
    total = s1 + sum(t ** 2 for t in theta2.values() if math.isfinite(t))
    return ({n: t ** 2 / s1 for n, t in theta1.items()}, {n: t ** 2 / total for n, t in theta1.items()},
            {p: t ** 2 / total for p, t in theta2.items()})


def estimate(design: Design, names: Sequence[str], Y: np.ndarray, written: bool) -> tuple[list[dict], list[dict]]:
    """Rows per analysed parameter and per pair: the published estimator (``theta``, ``S1``,
    ``S1_second_order``, ``S2``; with the written variations if ``written``, and then also with
    the true ones, suffix ``_true_x``) and least squares on the true variations (suffix ``_ls``)."""
    variants = [("", "published", written)] + ([("_true_x", "published", False)] if written else []) + \
        [("_ls", "ls", False)]
    ok = np.isfinite(Y)
    labels = np.asarray(design.labels)
    rows = [{"parameter": n, "runs": int(((labels == f"oat:{n}") & ok).sum())} for n in design.analysed]
    pairs = [(a, b) for a, b in itertools.combinations(design.analysed, 2) if (labels == f"pair:{a}:{b}").any()]
    second = [{"pair": f"{a}:{b}", "runs": int(((labels == f"pair:{a}:{b}") & ok).sum())} for a, b in pairs]
    for suffix, kind, use_written in variants:
        t1, t2 = fit(kind, design.labels, variations(design, use_written), Y, list(names), design.analysed)
        s1, s1_2, s2 = shares(t1, t2)
        for row in rows:
            n = row["parameter"]
            row.update({f"theta{suffix}": t1[n], f"S1{suffix}": s1[n], f"S1_second_order{suffix}": s1_2[n]})
        for row, p in zip(second, pairs):
            row.update({f"theta{suffix}": t2[p], f"S2{suffix}": s2[p]})
    return rows, second
