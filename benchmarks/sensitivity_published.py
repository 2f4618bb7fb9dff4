"""The published sensitivity table beside what its design gives here, as benchmarks/results/sensitivity_published.md.

After (or during: a partial set is analysed and said to be so) the study
``bin/fenicsx poroframe sensitivity scenarios/studies/phalanx_published_design.toml --out
results/phalanx_published_design``, run ``bin/fenicsx python3 -m benchmarks.sensitivity_published``.
It reads the runs' probes (Var_k from each run directory), applies both estimators of
poroframe.studies.sensitivity.published, fits a polynomial-chaos surrogate to the same runs, and
puts them beside the paper's tables (Lavigne et al. tables "First-order sobol indices" and
"Second-order sobol indices") and the variance-based indices of benchmarks/results/sensitivity.csv.
A ``## Findings`` section already in the output file is kept (it is written by hand).
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# the paper's tables (θ [-], S [%]); first order, then the second-order table's S_i and S_ij
PUBLISHED_THETA = {"E": 2.00e-1, "alpha": -1.74e-1, "K": 5.83e-2, "L_l": 4.68e-2, "L_b": -2.07e-3,
                   "E:alpha": -7.90e-1, "alpha:K": -6.90e-1, "E:K": 1.86e-1, "E:L_l": 1.08e-1,
                   "L_b:alpha": -4.76e-2, "L_b:K": -8.94e-3, "L_l:L_b": -5.80e-3, "L_l:K": 3.83e-3,
                   "L_l:alpha": 2.22e-3, "E:L_b": -1.19e-3}
PUBLISHED_S1 = {"E": 52.78, "alpha": 39.87, "K": 4.46, "L_l": 2.88, "L_b": 5.64e-3}
PUBLISHED_S2 = {"E:alpha": 50.9, "alpha:K": 38.9, "E": 3.28, "E:K": 2.81, "alpha": 2.48, "E:L_l": 0.94,
                "K": 0.27, "L_b:alpha": 0.19, "L_l": 0.17, "L_b:K": 6.53e-3, "L_l:L_b": 2.75e-3,
                "L_l:K": 1.19e-3, "L_l:alpha": 4.03e-4, "L_b": 3.50e-4, "E:L_b": 1.16e-4}


def quantities(study, out: Path) -> tuple[np.ndarray, list[str], float]:
    """(Var_k per run, NaN where not completed; statuses; summed run wall [s])."""
    from poroframe.studies.batch import status_of, wall_of
    from poroframe.studies.sensitivity.quantity import base_curve, quantity

    dirs = [out / "runs" / f"{i:05d}" for i in range(len(study.design.runs))]
    base = base_curve(study, dirs[0])
    return (np.array([quantity(study, d, base) for d in dirs]), [status_of(d) or "missing" for d in dirs],
            sum(wall_of(d) for d in dirs))


def pce_same_runs(study, Y: np.ndarray) -> dict | None:
    """PCE Sobol indices (degree ≤ 2) fitted to the design's completed runs, on the study's
    ranges (log10 for the permeabilities), the analysed parameters only."""
    from poroframe.studies import surrogate

    d = study.design
    cols = [study.names.index(n) for n in d.analysed]
    ranges = [study.parameters[i] for i in cols]
    theta = np.array([[r.theta(v) for r, v in zip(ranges, row[cols])] for row in d.values])
    lo, hi = np.array([r.bounds for r in ranges]).T
    ok = np.isfinite(Y)
    try:
        return surrogate.sobol(2 * (theta[ok] - lo) / (hi - lo) - 1, Y[ok], list(d.analysed), max_degree=2)
    except ValueError:
        return None


def saltelli_pce(path: Path) -> dict:
    """S1_pce, ST_pce (and S2_pce) of the Saltelli study in benchmarks/results/sensitivity.csv."""
    if not path.exists():
        return {}
    return {r["parameter"]: r for r in csv.DictReader(open(path)) if r["method"] == "saltelli"}


def pct(v) -> str:
    if v in ("", None) or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    v = float(v)
    return f"{v:.3g}" if abs(v) < 0.1 else f"{v:.1f}"


def est(r: dict, suffix: str, share: str) -> str:
    """``θ / S [%]`` of one estimator; ``–`` without completed runs, ``undefined`` where the
    published estimator's denominator Σx (Σx_i x_j) is zero."""
    theta = r[f"theta{suffix}"]
    if not r["runs"]:
        return "–"
    if not math.isfinite(theta):
        return "undefined (Σx = 0)"
    return f"{theta:.3g} / {pct(100 * r[share + suffix])}"


def first_order(rows, pce, salt) -> list[str]:
    lines = ["| parameter | published θ | published S_i [%] | published estimator, written x: θ / S_i [%] | "
             "published estimator, true x: θ / S_i [%] | least squares: θ / S_i [%] | PCE of the same runs: "
             "S1 / ST [%] | PCE of the Saltelli runs (other quantity): S1 / ST [%] |", "|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: -PUBLISHED_S1[r["parameter"]]):
        n = r["parameter"]
        same = f"{pct(100 * pce['S1'][n])} / {pct(100 * pce['ST'][n])}" if pce else "–"
        other = (f"{pct(100 * float(salt[n]['S1_pce']))} / {pct(100 * float(salt[n]['ST_pce']))}"
                 if n in salt else "–")
        lines.append(f"| {n} | {PUBLISHED_THETA[n]:.3g} | {pct(PUBLISHED_S1[n])} | {est(r, '', 'S1')} | "
                     f"{est(r, '_true_x', 'S1')} | {est(r, '_ls', 'S1')} | {same} | {other} |")
    return lines


def second_order(rows, second, pce) -> list[str]:
    lines = ["| parameter or pair | runs | published θ | published S [%] | published estimator, written x: θ / S [%] | "
             "published estimator, true x: θ / S [%] | least squares: θ / S [%] | PCE of the same runs: S1 or S2 [%] |",
             "|---|---|---|---|---|---|---|---|"]
    entries = [(r["parameter"], r, "S1_second_order") for r in rows] + [(s["pair"], s, "S2") for s in second]
    for name, r, s in sorted(entries, key=lambda e: -PUBLISHED_S2.get(e[0], 0.0)):
        key = "S1" if s == "S1_second_order" else "S2"
        p = (pce[key].get(name if key == "S1" else tuple(name.split(":")), math.nan) if pce else math.nan)
        lines.append(f"| {name} | {r['runs']} | {PUBLISHED_THETA.get(name, math.nan):.3g} | {pct(PUBLISHED_S2.get(name, ''))} | "
                     f"{est(r, '', s)} | {est(r, '_true_x', s)} | {est(r, '_ls', s)} | {pct(100 * p)} |")
    return lines


def per_run(study, Y, statuses) -> list[str]:
    d = study.design
    lines = ["| # | run | label | written x | Var_k | status |", "|---|---|---|---|---|---|"]
    for k, run in enumerate(d.runs):
        w = "; ".join(f"{n}={x:g}" for n, x in zip(study.names, d.written[k]) if math.isfinite(x))
        lines.append(f"| {k} | {run} | {d.labels[k]} | {w} | {Y[k]:.5f} | {statuses[k]} |")
    return lines


def report(study_path: Path, out: Path, target: Path) -> str:
    from poroframe.studies.sensitivity import load, published

    study = load(study_path)
    Y, statuses, wall = quantities(study, out)
    rows, second = published.estimate(study.design, study.names, Y, written=True)
    pce = pce_same_runs(study, Y)
    salt = saltelli_pce(ROOT / "benchmarks" / "results" / "sensitivity.csv")
    done = int(np.isfinite(Y).sum())
    n = len(Y)
    partial = "" if done == n else (f" **Partial set: {done} of {n} runs completed** (the indices below use "
                                    "those; resume the study to complete it).")
    lines = ["# The published sensitivity design, reproduced (issue 21)", "",
             f"Study `{study_path.relative_to(ROOT)}`: REF (Set1) + the 54 runs of MODEL.md "
             f"(`{study.design.source.name}`), inlet pressure rescaled with L_b as published. Reduced "
             "configuration: the half-resolution generated phalanx mesh (3,403 unknowns), the full 855 s "
             "protocol. Var_k = mean over 5-855 s of LDF_k/LDF_REF, LDF = √2·|q_b,z| (probe `ldf_z_pct`), "
             f"in % of its value at 5 s. {done}/{n} runs completed ({wall / 60:.0f} min of run wall time, one at a "
             f"time, shared machine).{partial}", "",
             "Estimators on the same runs (`poroframe.studies.sensitivity.published`): **published** "
             "θ_i = Σ(Var_k − 1)/Σx_k (θ_ij = Σ(Var_k − 1)/Σx_i x_j), with the relative variations as the "
             "published implementation wrote them (10 runs, MODEL.md) and with the true ones; **least "
             "squares** θ_i = Σx_k(Var_k − 1)/Σx_k² on the true variations, θ_ij the least-squares slope "
             "on x_i x_j of what the first order leaves. S_i = θ_i²/Σθ_i²; second order "
             "S = θ²/(Σθ_i² + Σθ_ij²). **PCE of the same runs**: a Legendre chaos (degree ≤ 2 by "
             "leave-one-out) fitted to these runs on the paper's ranges (log10 for L_l, L_b), Sobol indices "
             "from its coefficients" + (f" (degree {pce['degree']}, {pce['terms']} terms, leave-one-out "
                                        f"R² = {pce['loo_r2']:.3f})" if pce else " (too few runs)") + ". "
             "**PCE of the Saltelli runs**: benchmarks/results/sensitivity.md (91 Saltelli runs, the "
             "|ε_b(v_b − v_s)| LDF, 5-300 s, inlet not rescaled: another quantity, given for the ranking).", "",
             "## First order (the paper's first table)", "", *first_order(rows, pce, salt), "",
             "## Second order (the paper's second table)", "", *second_order(rows, second, pce), ""]
    lines += ["## Findings", "", *_kept_findings(target), "", "## Var_k per run", "", *per_run(study, Y, statuses), ""]
    return "\n".join(lines)


def _kept_findings(target: Path) -> list[str]:
    """The hand-written ``## Findings`` section of an earlier report, else a placeholder."""
    if target.exists():
        text = target.read_text()
        if "## Findings" in text:
            body = text.split("## Findings", 1)[1].split("\n## ", 1)[0].strip("\n")
            return body.splitlines()
    return ["(to be written from the tables above)"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--study", type=Path, default=ROOT / "scenarios" / "studies" / "phalanx_published_design.toml")
    p.add_argument("--dir", type=Path, default=ROOT / "results" / "phalanx_published_design")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "sensitivity_published.md")
    a = p.parse_args()
    text = report(a.study.resolve(), a.dir, a.out)
    a.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
