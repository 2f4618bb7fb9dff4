"""The sensitivity methods — the study's regressions, the published design, Saltelli/Sobol, Morris — each a design and an estimator, registered by name."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from poroframe.errors import ScenarioError
from poroframe.studies import ranges
from poroframe.studies.sensitivity import published

STUDY_DELTA = (-0.95, 9.0)          # the study's perturbation range (relative)


@dataclass(frozen=True)
class Indices:
    """What an estimator found: a row per parameter, a row per pair, and summary entries."""

    rows: list[dict]
    second: list[dict]
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Method:
    """A sensitivity method, selected by ``[study] method = NAME``.

    ``design(study, base)`` gives the sample values after the base point (rows, a label each);
    ``analyse(study, X, labels, Y, base, where)`` the indices from every row's quantity ``Y``
    (NaN: the sample failed), row 0 being the base point (``where``: the study directory, named
    by errors).
    """

    name: str
    description: str
    design: Callable[..., tuple[list[np.ndarray], list[str]]]
    analyse: Callable[..., Indices]


def salib_problem(study) -> dict:
    """The SALib problem of a study: its parameters' ranges in transformed coordinates."""
    return {"num_vars": len(study.parameters), "names": list(study.names),
            "bounds": [list(p.bounds) for p in study.parameters]}


# ----------------------------------------------------------------------------- the study's method
def _perturbed(base, rng, keys, lo, hi) -> np.ndarray:
    v = np.array(base, dtype=float)
    for k in keys:
        v[k] = np.clip(base[k] * (1 + rng.uniform(*STUDY_DELTA)), lo[k], hi[k])
    return v


def study_design(study, base: Sequence[float]):
    """One-at-a-time and pairwise random perturbations δ ∈ [−95 %, +900 %] of the base values,
    clipped to the ranges (Lavigne et al. section 2.7)."""
    t = study.table
    lo = np.array([p.minimum for p in study.parameters])
    hi = np.array([p.maximum for p in study.parameters])
    rng = np.random.default_rng(t["seed"])
    rows, labels = [], []
    for i, name in enumerate(study.names):
        for _ in range(t["samples"]):
            rows.append(_perturbed(base, rng, (i,), lo, hi))
            labels.append(f"oat:{name}")
    for i, j in itertools.combinations(range(len(study.names)), 2):
        for _ in range(t["pair_samples"]):
            rows.append(_perturbed(base, rng, (i, j), lo, hi))
            labels.append(f"pair:{study.names[i]}:{study.names[j]}")
    return rows, labels


def study_fit(labels: Sequence[str], X: np.ndarray, Y: np.ndarray, base: Sequence[float], names) -> dict:
    """The study's regressions on relative variations x = v/base − 1 (rows with NaN dropped).

    First order: Var = 1 + θ_i x_i on each parameter's one-at-a-time rows (least squares with the
    intercept fixed at 1), S_i = θ_i²/Σθ². Second order: Var = 1 + Σθ_i x_i + Σθ_ij x_i x_j on all
    one-at-a-time and pair rows at once, S_i, S_ij = θ²/(Σθ_i² + Σθ_ij²).
    """
    D = len(names)
    x = X / np.asarray(base, dtype=float) - 1.0
    ok = np.isfinite(Y)
    theta1 = np.full(D, np.nan)
    for i, n in enumerate(names):
        rows = np.array([lab == f"oat:{n}" for lab in labels]) & ok
        xi, yi = x[rows, i], Y[rows] - 1.0
        if len(xi) and np.dot(xi, xi) > 0:
            theta1[i] = np.dot(xi, yi) / np.dot(xi, xi)
    first = theta1 ** 2 / np.nansum(theta1 ** 2)
    pairs = list(itertools.combinations(range(D), 2))
    rows = np.array([lab.startswith(("oat:", "pair:")) for lab in labels]) & ok
    A = np.hstack([x[rows], np.column_stack([x[rows, i] * x[rows, j] for i, j in pairs])]) if pairs else x[rows]
    coef = np.linalg.lstsq(A, Y[rows] - 1.0, rcond=None)[0] if rows.any() else np.full(D + len(pairs), np.nan)
    total = np.sum(coef ** 2)
    return {"theta1": theta1, "S1": first, "theta2": coef[:D], "S1_second_order_fit": coef[:D] ** 2 / total,
            "S2": {(names[i], names[j]): coef[D + k] ** 2 / total for k, (i, j) in enumerate(pairs)},
            "runs": int(ok.sum())}


def study_analyse(study, X, labels, Y, base, where: str = "") -> Indices:
    fit = study_fit(labels, X, Y, base, study.names)
    rows = [{"parameter": n, "theta": fit["theta1"][i], "S1": fit["S1"][i],
             "theta_second_order_fit": fit["theta2"][i], "S1_second_order_fit": fit["S1_second_order_fit"][i]}
            for i, n in enumerate(study.names)]
    return Indices(rows, [{"pair": f"{a}:{b}", "S2": v} for (a, b), v in fit["S2"].items()])


# ----------------------------------------------------------------------------- the published design
def published_design(study, base: Sequence[float]):
    """The runs of the study's design file after REF, whose values must be the base point's."""
    d = study.design
    bad = [n for n, v, b in zip(study.names, d.values[0], base) if abs(v - b) > published.SAME * abs(b)]
    if bad:
        raise ScenarioError(str(d.source), "REF", f"REF's {', '.join(bad)} differ from the base point "
                            f"({', '.join(f'{n} = {b:g}' for n, b in zip(study.names, base))}, × the "
                            "design's scale): the relative variations would not be about the base run")
    return list(d.values[1:]), list(d.labels[1:])


def published_analyse(study, X, labels, Y, base, where: str = "") -> Indices:
    """The published estimator (with the written variations if ``[design] written_variations``)
    and least squares, on the same runs (poroframe.studies.sensitivity.published)."""
    rows, second = published.estimate(study.design, study.names, Y, study.written_variations)
    runs = {r.get("parameter", r.get("pair")): r.pop("runs") for r in rows + second}   # rows: numbers only
    return Indices(rows, second, {"written_variations": study.written_variations, "completed_runs_of": runs,
                                  "design_file": str(study.design.source)})


# ----------------------------------------------------------------------------- SALib methods
def blocks(n_rows: int, size: int, Y: np.ndarray) -> np.ndarray:
    """Mask of the rows in complete blocks (no NaN) of ``size`` consecutive rows."""
    good = np.isfinite(Y[: n_rows]).reshape(-1, size).all(axis=1)
    return np.repeat(good, size)


def _complete_blocks(Xs, Ys, size: int, where: str):
    """The rows (after the base point) in complete blocks of ``size``: (X, Y, blocks dropped)."""
    keep = blocks(len(Ys), size, Ys)
    excluded = int((~keep).sum() // size)
    if keep.sum() == 0:
        raise ScenarioError(where, "", "no complete block of runs to analyse")
    return Xs[keep], Ys[keep], excluded


def saltelli_design(study, base):
    """Saltelli's sampling of the ranges (uniform, in log10 for log parameters; SALib)."""
    from SALib.sample import sobol as sobol_sample

    X = sobol_sample.sample(salib_problem(study), study.table["samples"],
                            calc_second_order=study.table["second_order"], seed=study.table["seed"])
    return list(ranges.design_values(study.parameters, X)), ["saltelli"] * len(X)


def saltelli_analyse(study, X, labels, Y, base, where: str = "") -> Indices:
    """Sobol first-, total- (and second-) order indices with bootstrap intervals (SALib)."""
    from SALib.analyze import sobol as sobol_analyze

    second_order = study.table["second_order"]
    D = len(study.parameters)
    _, Yk, excluded = _complete_blocks(X[1:], Y[1:], 2 * D + 2 if second_order else D + 2, where)
    r = sobol_analyze.analyze(salib_problem(study), Yk, calc_second_order=second_order,
                              seed=study.table["seed"], print_to_console=False)
    rows = [{"parameter": n, "S1": r["S1"][i], "S1_conf": r["S1_conf"][i], "ST": r["ST"][i],
             "ST_conf": r["ST_conf"][i]} for i, n in enumerate(study.names)]
    second = [{"pair": f"{study.names[i]}:{study.names[j]}", "S2": r["S2"][i][j], "S2_conf": r["S2_conf"][i][j]}
              for i, j in itertools.combinations(range(D), 2)] if second_order else []
    return Indices(rows, second, {"excluded_blocks": excluded})


def morris_design(study, base):
    """Morris trajectories on a ``levels`` grid of the ranges (SALib)."""
    from SALib.sample import morris as morris_sample

    X = morris_sample.sample(salib_problem(study), study.table["samples"], num_levels=study.table["levels"],
                             seed=study.table["seed"])
    return list(ranges.design_values(study.parameters, X)), ["morris"] * len(X)


def morris_analyse(study, X, labels, Y, base, where: str = "") -> Indices:
    """Morris elementary effects μ*, σ, μ (SALib)."""
    from SALib.analyze import morris as morris_analyze

    Xk, Yk, excluded = _complete_blocks(ranges.design_thetas(study.parameters, X[1:]), Y[1:],
                                        len(study.parameters) + 1, where)
    r = morris_analyze.analyze(salib_problem(study), Xk, Yk, num_levels=study.table["levels"],
                               seed=study.table["seed"], print_to_console=False)
    rows = [{"parameter": n, "mu_star": r["mu_star"][i], "mu_star_conf": r["mu_star_conf"][i],
             "sigma": r["sigma"][i], "mu": r["mu"][i]} for i, n in enumerate(study.names)]
    return Indices(rows, [], {"excluded_blocks": excluded})


METHODS = {m.name: m for m in (
    Method("study", "one-at-a-time and pairwise perturbations, regression indices (Lavigne et al.)",
           study_design, study_analyse),
    Method("saltelli", "Saltelli sampling, Sobol indices with confidence intervals (SALib)",
           saltelli_design, saltelli_analyse),
    Method("morris", "Morris elementary effects, the cheap screening (SALib)", morris_design, morris_analyse),
    Method("published", "the published design read from a file ([design]), the published estimator "
           "and least squares on its runs (Lavigne et al. section 2.7)", published_design, published_analyse),
)}
