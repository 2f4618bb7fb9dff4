"""Sensitivity studies: ``poroframe sensitivity STUDY.toml``.

A study names a base scenario, the parameters (any scenario key) with their ranges, the
quantity of interest (a probe reduced over time: mean, min, max, final value, or the study's
mean ratio to the base run's curve) and the method:

- ``study``: the method of Lavigne et al. section 2.7: one-at-a-time and pairwise random
  perturbations δ ∈ [−95 %, +900 %] of the base values (clipped to the ranges); the response
  Var = mean over time of R(t)/R_0(t); the fits Var = 1 + Σ θ_i x_i (first order) and
  Var = 1 + Σ θ_i x_i + Σ θ_ij x_i x_j (second order, over the pair runs), x the relative
  variation; indices S_i = θ_i²/Σθ², and S_i, S_ij = θ²/(Σθ_i² + Σθ_ij²).
- ``saltelli``: Saltelli sampling, Sobol first-, total- and second-order indices with bootstrap
  confidence intervals (SALib).
- ``morris``: Morris elementary effects (μ*, σ; SALib), the cheap screening.

Runs are independent: each sample is a results directory ``runs/NNNNN`` (the scenario with
that sample's ``--set`` values), executed ``jobs`` at a time as subprocesses (``ranks`` MPI
ranks each), or in this process with ``jobs = 0``. A study resumes where it stopped: completed
and failed samples are not re-run (a killed one is). Failed samples are reported and excluded
explicitly: for Saltelli and Morris the whole block of the sample (its base row and its
radial/trajectory rows) is dropped, which keeps the estimators valid. For a cluster, one sample
per array task: ``poroframe sensitivity STUDY --only I`` (docs/sensitivity.md).

Outputs: ``samples.csv`` (the design), ``runs.csv`` (per sample: values, quantity, status),
``indices.csv`` (and ``second_order.csv``), ``indices.png`` (bars with confidence intervals)
and ``second_order.png`` (heat map).
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import sys
import time as _time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from poroframe.core import scenario as sc
from poroframe.studies.batch import run_point, status_of, wall_of
from poroframe.errors import ScenarioError
from poroframe.run.output import atomic_write
from poroframe.core.parameter import REQUIRED, Parameter, validate_table

STUDY = (
    Parameter("name", "-", REQUIRED, "name of the study (default results directory)", str),
    Parameter("scenario", "-", REQUIRED, "base scenario file, relative to the study file", str),
    Parameter("method", "-", "saltelli", "sampling and estimator", str, choices=("study", "saltelli", "morris")),
    Parameter("samples", "-", 8, "saltelli: base samples N (runs N(2D+2) with second order, N(D+2) "
              "without); morris: trajectories (runs N(D+1)); study: perturbations per parameter",
              int, 1, 100000),
    Parameter("pair_samples", "-", 2, "study: perturbations per parameter pair", int, 0, 100000),
    Parameter("second_order", "-", True, "saltelli: also second-order indices", bool),
    Parameter("levels", "-", 4, "morris: grid levels", int, 2, 100),
    Parameter("seed", "-", 1, "random seed of the design and of the bootstrap", int, 0, None),
    Parameter("jobs", "-", 2, "runs at once on this machine (0: one by one in this process)", int, 0, 1024),
    Parameter("ranks", "-", 1, "MPI ranks per run", int, 1, 4096),
    Parameter("quantity", "-", "", "the [quantities.NAME] analysed (default: the first)", str),
    Parameter("surrogate_degree", "-", 0, "also Sobol indices of a polynomial-chaos surrogate fitted to the "
              "completed runs, of total degree up to this (chosen by leave-one-out error; 0: none)", int, 0, 8),
)
STUDY_EXTRA = ("set",)
PARAMETER = (
    Parameter("key", "-", REQUIRED, "scenario key, dotted (phases.solid.E)", str),
    Parameter("minimum", "unit of the key", REQUIRED, "lower end of the range", float),
    Parameter("maximum", "unit of the key", REQUIRED, "upper end of the range", float),
    Parameter("base", "unit of the key", math.nan, "base value (default: the scenario's)", float),
    Parameter("log", "-", False, "sample log10 of the value uniformly (for permeabilities)", bool),
)
QUANTITY = (
    Parameter("probe", "-", REQUIRED, "probe (column of probes.csv)", str),
    Parameter("reduce", "-", "mean", "over the time window: mean, min, max, final, or mean_ratio "
              "(mean of the curve divided by the base run's curve, the study's Var)", str,
              choices=("mean", "min", "max", "final", "mean_ratio")),
    Parameter("start", "s", -math.inf, "window start", float),
    Parameter("end", "s", math.inf, "window end", float),
)
STUDY_DELTA = (-0.95, 9.0)          # the study's perturbation range (relative)


@dataclass(frozen=True)
class Study:
    source: Path
    table: dict
    scenario: Path
    sets: tuple[str, ...]
    names: tuple[str, ...]
    parameters: tuple[dict, ...]
    quantities: dict
    quantity: str


def load(path: Path) -> Study:
    path = Path(path)
    raw = sc.read_toml(path)
    where = str(path)
    for key in raw:
        if key not in ("study", "parameters", "quantities"):
            raise ScenarioError(where, key, "unknown table; allowed: study, parameters, quantities")
    table = validate_table(STUDY, raw.get("study", {}), where, "study", extra=STUDY_EXTRA)
    sets = table.get("set", [])
    if not isinstance(sets, list) or not all(isinstance(s, str) and "=" in s for s in sets):
        raise ScenarioError(where, "study.set", "expected a list of \"TABLE.KEY=VALUE\" strings")
    scenario = (path.parent / table["scenario"]).resolve()
    if not scenario.is_file():
        raise ScenarioError(where, "study.scenario", f"no such scenario file: {scenario}")
    params = raw.get("parameters", {})
    if not params:
        raise ScenarioError(where, "parameters", "no parameter: add [parameters.NAME] key/minimum/maximum")
    parameters = []
    for name, p in params.items():
        p = validate_table(PARAMETER, p, where, f"parameters.{name}")
        if not p["minimum"] < p["maximum"] or (p["log"] and p["minimum"] <= 0):
            raise ScenarioError(where, f"parameters.{name}", "needs minimum < maximum (and > 0 with log)")
        parameters.append(dict(p, name=name))
    quantities = {n: validate_table(QUANTITY, q, where, f"quantities.{n}") for n, q in raw.get("quantities", {}).items()}
    if not quantities:
        raise ScenarioError(where, "quantities", "no quantity: add [quantities.NAME] probe/reduce")
    quantity = table["quantity"] or next(iter(quantities))
    if quantity not in quantities:
        raise ScenarioError(where, "study.quantity", f"unknown quantity {quantity!r}; defined: {', '.join(quantities)}")
    return Study(path, table, scenario, tuple(sets), tuple(p["name"] for p in parameters),
                 tuple(parameters), quantities, quantity)


def scenario_value(scenario, key: str) -> float | None:
    """The numeric value of a dotted key in a loaded scenario (a phase parameter left at its
    default: the parsed phase's), or None."""
    node: Any = scenario.raw
    for k in key.split("."):
        node = node.get(k) if isinstance(node, dict) else None
    if node is None:
        parts = key.split(".")
        spec = next((s for s in scenario.phases if parts[:2] == ["phases", s.name]), None)
        node = spec.parameters.get(parts[2]) if spec is not None and len(parts) == 3 else None
    return float(node) if isinstance(node, (int, float)) and not isinstance(node, bool) else None


def base_values(study: Study, registry) -> list[float]:
    """Each parameter's base value: given, else the scenario's (validated through a load)."""
    scenario = sc.load(study.scenario, registry, list(study.sets))
    out = []
    for p in study.parameters:
        value = p["base"] if not math.isnan(p["base"]) else scenario_value(scenario, p["key"])
        if value is None:
            raise ScenarioError(str(study.source), f"parameters.{p['name']}.base",
                                f"{p['key']} has no numeric value in the scenario; give base")
        out.append(value)
    return out


# ----------------------------------------------------------------------------- designs
def salib_problem(study: Study) -> dict:
    bounds = [[math.log10(p["minimum"]), math.log10(p["maximum"])] if p["log"] else [p["minimum"], p["maximum"]]
              for p in study.parameters]
    return {"num_vars": len(study.parameters), "names": list(study.names), "bounds": bounds}


def to_values(study: Study, X: np.ndarray) -> np.ndarray:
    logs = np.array([p["log"] for p in study.parameters])
    return np.where(logs, 10.0 ** X, X)


def design(study: Study, base: Sequence[float]) -> tuple[np.ndarray, list[str]]:
    """(sample values, one row per run; a label per row). Row 0 is the base point."""
    t = study.table
    D = len(study.parameters)
    lo = np.array([p["minimum"] for p in study.parameters])
    hi = np.array([p["maximum"] for p in study.parameters])
    rows, labels = [np.asarray(base, dtype=float)], ["base"]
    if t["method"] == "study":
        rng = np.random.default_rng(t["seed"])
        for i in range(D):
            for _ in range(t["samples"]):
                v = np.array(base, dtype=float)
                v[i] = np.clip(base[i] * (1 + rng.uniform(*STUDY_DELTA)), lo[i], hi[i])
                rows.append(v)
                labels.append(f"oat:{study.names[i]}")
        for i, j in itertools.combinations(range(D), 2):
            for _ in range(t["pair_samples"]):
                v = np.array(base, dtype=float)
                for k in (i, j):
                    v[k] = np.clip(base[k] * (1 + rng.uniform(*STUDY_DELTA)), lo[k], hi[k])
                rows.append(v)
                labels.append(f"pair:{study.names[i]}:{study.names[j]}")
    elif t["method"] == "saltelli":
        from SALib.sample import sobol as sobol_sample

        X = sobol_sample.sample(salib_problem(study), t["samples"], calc_second_order=t["second_order"],
                                seed=t["seed"])
        rows += list(to_values(study, X))
        labels += ["saltelli"] * len(X)
    else:
        from SALib.sample import morris as morris_sample

        X = morris_sample.sample(salib_problem(study), t["samples"], num_levels=t["levels"], seed=t["seed"])
        rows += list(to_values(study, X))
        labels += ["morris"] * len(X)
    return np.array(rows), labels


# ----------------------------------------------------------------------------- running
def _sets(study: Study, values: Sequence[float]) -> list[str]:
    return list(study.sets) + [f"{p['key']}={float(v)!r}" for p, v in zip(study.parameters, values)]


def run_sample(study: Study, index: int, values: Sequence[float], out: Path, registry=None) -> str:
    """Run sample ``index`` into ``out/runs/NNNNN`` unless it already ended; its final status."""
    return run_point(study.scenario, _sets(study, values), out / "runs" / f"{index:05d}",
                     in_process=study.table["jobs"] == 0 and registry is not None,
                     ranks=study.table["ranks"], registry=registry)


def probe_curve(study: Study, run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """(times, values) of the study's probe in a run's probes.csv."""
    from poroframe.run.output import read_csv

    probe = study.quantities[study.quantity]["probe"]
    header, data = read_csv(run_dir / "probes.csv")
    if probe not in header:
        raise ScenarioError(str(study.source), f"quantities.{study.quantity}.probe",
                            f"no probe {probe!r} in the runs; probes: {', '.join(header[1:])}")
    return data[:, 0], data[:, header.index(probe)]


def quantity(study: Study, run_dir: Path, base_curve) -> float:
    """The study's quantity of one completed run (NaN if it did not complete); ``base_curve``
    is the base run's (times, values), used by ``mean_ratio``."""
    if status_of(run_dir) != "completed":
        return math.nan
    q = study.quantities[study.quantity]
    t, y = probe_curve(study, run_dir)
    keep = (t >= q["start"]) & (t <= q["end"]) & np.isfinite(y)
    t, y = t[keep], y[keep]
    if q["reduce"] == "mean_ratio":
        return float(np.mean(y / np.interp(t, *base_curve)))
    return float({"mean": np.mean, "min": np.min, "max": np.max, "final": lambda a: a[-1]}[q["reduce"]](y))


# ----------------------------------------------------------------------------- estimators
def study_fit(labels: Sequence[str], X: np.ndarray, Y: np.ndarray, base: Sequence[float], names) -> dict:
    """The study's regressions on relative variations x = v/base − 1 (rows with NaN dropped).

    First order: Var = 1 + θ_i x_i on each parameter's one-at-a-time rows (least squares with the
    intercept fixed at 1). Second order: Var = 1 + Σθ_i x_i + Σθ_ij x_i x_j on all one-at-a-time
    and pair rows at once.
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


def blocks(n_rows: int, size: int, Y: np.ndarray) -> np.ndarray:
    """Mask of the rows in complete blocks (no NaN) of ``size`` consecutive rows."""
    good = np.isfinite(Y[: n_rows]).reshape(-1, size).all(axis=1)
    return np.repeat(good, size)


# ----------------------------------------------------------------------------- the command
def execute(path: Path, out: Path | None = None, only: int | None = None, analyse_only: bool = False,
            registry=None, quiet: bool = False) -> dict:
    """Run (what is not done yet) and analyse a study; return the summary."""
    from poroframe.core.plugin import load_registry

    study = load(path)
    registry = registry or load_registry()
    out = Path(out) if out else Path("results") / study.table["name"]
    (out / "runs").mkdir(parents=True, exist_ok=True)
    base = base_values(study, registry)
    X, labels = design(study, base)
    _write_design(out / "samples.csv", study, X, labels)
    t0 = _time.perf_counter()
    indices = [only] if only is not None else range(len(X))
    if only is not None and not 0 <= only < len(X):
        raise ScenarioError("--only", "", f"sample index {only} not in 0..{len(X) - 1}")
    if not analyse_only:
        todo = [i for i in indices if status_of(out / "runs" / f"{i:05d}") not in ("completed", "failed")]
        if not quiet:
            print(f"poroframe sensitivity: {study.table['method']}, {len(X)} runs, {len(X) - len(todo)} done, "
                  f"{len(todo)} to run ({max(study.table['jobs'], 1)} at a time)", flush=True)
        if 0 in todo:                        # the base run first: mean_ratio needs it
            run_sample(study, 0, X[0], out, registry)
            todo.remove(0)
        if study.table["jobs"] == 0:
            for i in todo:
                run_sample(study, i, X[i], out, registry)
        else:
            with ThreadPoolExecutor(study.table["jobs"]) as pool:
                list(pool.map(lambda i: run_sample(study, i, X[i], out), todo))
    if only is not None:
        return {"sample": only, "status": status_of(out / "runs" / f"{only:05d}")}
    return analyse(study, out, X, labels, base, _time.perf_counter() - t0)


def _write_design(path: Path, study: Study, X, labels) -> None:
    text = ",".join(["index", "label", *study.names]) + "\n" + "".join(
        ",".join([str(i), labels[i], *(repr(float(v)) for v in row)]) + "\n" for i, row in enumerate(X))
    if path.exists():
        if path.read_text() != text:
            raise ScenarioError(str(path), "", "the study directory holds another design (the study "
                                "file changed): use another --out")
        return
    atomic_write(path, text)        # array tasks may write it at once: never half-written


def analyse(study: Study, out: Path, X, labels, base, wall: float) -> dict:
    base_dir, base_curve = out / "runs" / f"{0:05d}", None
    if study.quantities[study.quantity]["reduce"] == "mean_ratio":
        if status_of(base_dir) != "completed":
            raise ScenarioError(str(base_dir), "", "the base run (sample 0) did not complete: the "
                                "mean_ratio quantity needs its curve")
        tb, yb = probe_curve(study, base_dir)               # read once, not once per sample
        base_curve = (tb[np.isfinite(yb)], yb[np.isfinite(yb)])
    Y = np.array([quantity(study, out / "runs" / f"{i:05d}", base_curve) for i in range(len(X))])
    statuses = [status_of(out / "runs" / f"{i:05d}") or "missing" for i in range(len(X))]
    with open(out / "runs.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", "label", *study.names, study.quantity, "status"])
        for i, row in enumerate(X):
            w.writerow([i, labels[i], *map(repr, map(float, row)), repr(float(Y[i])), statuses[i]])
    failed = [i for i, s in enumerate(statuses) if s != "completed"]
    method = study.table["method"]
    summary = {"method": method, "runs": len(X), "failed_or_missing": failed, "wall_s": round(wall, 1),
               "run_wall_s": round(sum(wall_of(out / "runs" / f"{i:05d}") for i in range(len(X))), 1),
               "quantity": study.quantity, "base": dict(zip(study.names, base))}
    rows, second = [], []
    if method == "study":
        fit = study_fit(labels, X, Y, base, study.names)
        for i, n in enumerate(study.names):
            rows.append({"parameter": n, "theta": fit["theta1"][i], "S1": fit["S1"][i],
                         "theta_second_order_fit": fit["theta2"][i], "S1_second_order_fit": fit["S1_second_order_fit"][i]})
        second = [{"pair": f"{a}:{b}", "S2": v} for (a, b), v in fit["S2"].items()]
    else:
        from SALib.analyze import morris as morris_analyze, sobol as sobol_analyze

        problem = salib_problem(study)
        D = problem["num_vars"]
        Xs, Ys = X[1:], Y[1:]
        size = (2 * D + 2 if study.table["second_order"] else D + 2) if method == "saltelli" else D + 1
        keep = blocks(len(Ys), size, Ys)
        summary["excluded_blocks"] = int((~keep).sum() // size)
        if keep.sum() == 0:
            raise ScenarioError(str(out), "", "no complete block of runs to analyse")
        if method == "saltelli":
            r = sobol_analyze.analyze(problem, Ys[keep], calc_second_order=study.table["second_order"],
                                      seed=study.table["seed"], print_to_console=False)
            for i, n in enumerate(study.names):
                rows.append({"parameter": n, "S1": r["S1"][i], "S1_conf": r["S1_conf"][i],
                             "ST": r["ST"][i], "ST_conf": r["ST_conf"][i]})
            if study.table["second_order"]:
                for i, j in itertools.combinations(range(D), 2):
                    second.append({"pair": f"{study.names[i]}:{study.names[j]}", "S2": r["S2"][i][j],
                                   "S2_conf": r["S2_conf"][i][j]})
        else:
            logs = np.array([p["log"] for p in study.parameters])
            Xm = np.where(logs, np.log10(np.where(logs, Xs, 1.0)), Xs)
            r = morris_analyze.analyze(problem, Xm[keep], Ys[keep], num_levels=study.table["levels"],
                                       seed=study.table["seed"], print_to_console=False)
            for i, n in enumerate(study.names):
                rows.append({"parameter": n, "mu_star": r["mu_star"][i], "mu_star_conf": r["mu_star_conf"][i],
                             "sigma": r["sigma"][i], "mu": r["mu"][i]})
    if study.table["surrogate_degree"] > 0:
        summary["surrogate"] = _surrogate(study, X, Y, rows, second)
    _write_rows(out / "indices.csv", rows)
    if second:
        _write_rows(out / "second_order.csv", second)
    summary["indices"] = rows
    summary["second_order"] = second
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float) + "\n")
    try:
        plot(out, rows, second, f"{study.table['name']}: {method}, quantity {study.quantity}")
    except Exception as e:  # a plot must not hide the numbers
        print(f"poroframe sensitivity: plot failed: {e}", file=sys.stderr)
    return summary


def _surrogate(study: Study, X, Y, rows: list[dict], second: list[dict]) -> dict:
    """PCE indices from every completed run (poroframe.studies.surrogate), added to ``rows`` and
    ``second`` as S1_pce, ST_pce, S2_pce (with _conf)."""
    from poroframe.studies import surrogate

    problem = salib_problem(study)
    lo, hi = np.array(problem["bounds"]).T
    logs = np.array([p["log"] for p in study.parameters])
    ok = np.isfinite(Y)
    x = np.where(logs, np.log10(np.where(logs, X, 1.0)), X)[ok]
    try:
        r = surrogate.sobol(2 * (x - lo) / (hi - lo) - 1, Y[ok], list(study.names),
                            max_degree=study.table["surrogate_degree"], seed=study.table["seed"])
    except ValueError as e:
        return {"error": str(e)}
    for row in rows:
        n = row["parameter"]
        row.update(S1_pce=r["S1"][n], S1_pce_conf=r["S1_conf"][n], ST_pce=r["ST"][n], ST_pce_conf=r["ST_conf"][n])
    pairs = {s["pair"]: s for s in second}
    for (a, b), v in r["S2"].items():
        pairs.setdefault(f"{a}:{b}", {"pair": f"{a}:{b}"}).update(S2_pce=v, S2_pce_conf=r["S2_conf"][(a, b)])
    second[:] = list(pairs.values())
    return {k: r[k] for k in ("degree", "terms", "runs", "loo_rms", "loo_r2", "variance")} | {
        "loo_by_degree": {str(k): v for k, v in r["loo_by_degree"].items()}}


def _write_rows(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))
        w.writeheader()
        w.writerows({k: (repr(float(v)) if isinstance(v, (float, np.floating)) else v) for k, v in r.items()}
                    for r in rows)


def plot(out: Path, rows: list[dict], second: list[dict], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r["parameter"] for r in rows]
    keys = [k for k in ("S1", "ST", "mu_star", "S1_second_order_fit", "S1_pce", "ST_pce") if k in rows[0]]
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
    fig.savefig(out / "indices.png", dpi=110)
    plt.close(fig)
    if second:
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
        fig.savefig(out / "second_order.png", dpi=110)
        plt.close(fig)
