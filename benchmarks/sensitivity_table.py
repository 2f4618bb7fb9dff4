"""The sensitivity results on the phalanx next to the study's published indices, as benchmarks/results/sensitivity.{md,csv} (``bin/fenicsx python3 -m benchmarks.sensitivity_table`` after the studies)."""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PUBLISHED_S1 = {"E": 52.78, "alpha": 39.87, "K": 4.46, "L_l": 2.88, "L_b": 0.006}      # %
PUBLISHED_S2 = {"E:alpha": 50.9, "alpha:K": 38.9}                                    # %, the top pairs


def curve(run: Path, probe: str = "ldf_pct"):
    from poroframe.run.output import read_csv

    header, data = read_csv(run / "probes.csv")
    return data[:, 0], data[:, header.index(probe)]


def study_section(study_dir: Path, lines: list, rows: list) -> None:
    """The study's method beside the published first- and second-order values."""
    study = json.loads((study_dir / "summary.json").read_text())
    s2 = {r["pair"]: r["S2"] for r in study["second_order"]}
    lines += ["## The study's method (Lavigne et al. §2.7), reproduced", "",
              f"{study['runs']} runs ({len(study['failed_or_missing'])} failed), {study['wall_s']:.0f} s wall on 2 cores; "
              "quantity: Var = mean over 5-300 s of LDF/LDF_0.", "",
              "| parameter | θ (first-order fit) | S_i first order [%] | published [%] | S_i second-order fit [%] |",
              "|---|---|---|---|---|"]
    for r in study["indices"]:
        n = r["parameter"]
        lines.append(f"| {n} | {r['theta']:.4g} | {100 * r['S1']:.2f} | {PUBLISHED_S1.get(n, float('nan')):.3g} | "
                     f"{100 * r['S1_second_order_fit']:.2f} |")
        rows.append({"method": "study", "parameter": n, "S1": r["S1"], "published_S1": PUBLISHED_S1.get(n, "")})
    lines += ["", "| pair | S_ij [%] | published [%] |", "|---|---|---|"]
    for pair, v in sorted(s2.items(), key=lambda kv: -kv[1]):
        lines.append(f"| {pair} | {100 * v:.2f} | {PUBLISHED_S2.get(pair, '')} |")
        rows.append({"method": "study", "parameter": pair, "S2": v, "published_S2": PUBLISHED_S2.get(pair, "")})


def saltelli_section(salt_dir: Path, lines: list, rows: list) -> None:
    """Saltelli and polynomial-chaos Sobol indices with their 95 % intervals."""
    salt = json.loads((salt_dir / "summary.json").read_text())
    D = len(salt["indices"])
    done = salt["runs"] - len(salt["failed_or_missing"])
    blocks = (salt["runs"] - 1) // (D + 2) - salt.get("excluded_blocks", 0)
    lines += ["", "## Variance-based indices: Saltelli / Sobol (SALib) and a polynomial-chaos surrogate", "",
              f"Design: {salt['runs']} runs (N = {(salt['runs'] - 1) // (D + 2)} base samples, first and total "
              f"indices); {done} completed ({salt.get('run_wall_s', 0) / 60:.0f} min of run wall time, two "
              f"runs at a time on 2 cores), the first {blocks} complete blocks analysed (a stopped study "
              f"resumes: `poroframe sensitivity scenarios/studies/phalanx_saltelli.toml`). Saltelli estimator "
              "with 95 % bootstrap intervals; PCE: Legendre chaos fitted by least squares to the same "
              "completed runs, indices from its coefficients, 95 % intervals from 500 bootstrap refits."]
    pce = salt.get("surrogate")
    if pce and "degree" in pce:
        lines.append(f"PCE: total degree {pce['degree']} ({pce['terms']} terms, chosen by leave-one-out error), "
                     f"{pce['runs']} runs, leave-one-out R² = {pce['loo_r2']:.3f} "
                     f"(RMS error {pce['loo_rms']:.3g} on a quantity of standard deviation {pce['variance'] ** 0.5:.3g}).")
    lines += ["", "| parameter | S1 (Saltelli) | ST (Saltelli) | S1 (PCE) | ST (PCE) | published S1 (study's method) [%] |",
              "|---|---|---|---|---|---|"]
    for r in salt["indices"]:
        n = r["parameter"]
        p1 = f"{r['S1_pce']:.3f} ± {r['S1_pce_conf']:.3f}" if "S1_pce" in r else ""
        pt = f"{r['ST_pce']:.3f} ± {r['ST_pce_conf']:.3f}" if "ST_pce" in r else ""
        lines.append(f"| {n} | {r['S1']:.3f} ± {r['S1_conf']:.3f} | {r['ST']:.3f} ± {r['ST_conf']:.3f} | {p1} | {pt} | "
                     f"{PUBLISHED_S1.get(n, float('nan')):.3g} |")
        rows.append({"method": "saltelli", "parameter": n, **{k: r[k] for k in (
            "S1", "S1_conf", "ST", "ST_conf", "S1_pce", "S1_pce_conf", "ST_pce", "ST_pce_conf") if k in r}})
    if salt["second_order"]:
        key = "S2" if "S2" in salt["second_order"][0] else "S2_pce"
        lines += ["", f"| pair | {key} | published S_ij [%] |", "|---|---|---|"]
        for r in sorted(salt["second_order"], key=lambda r: -r[key])[:6]:
            lines.append(f"| {r['pair']} | {r[key]:.3f} ± {r[key + '_conf']:.3f} | {PUBLISHED_S2.get(r['pair'], '')} |")
            rows.append({"method": "saltelli", "parameter": r["pair"], key: r[key], key + "_conf": r[key + "_conf"]})


def full_section(base_run: Path, full: Path, lines: list) -> None:
    """The reduced configuration's base run against the full configuration's (the LDF curve)."""
    t1, y1 = curve(base_run)
    t2, y2 = curve(full)
    keep = np.isfinite(y1) & (t1 >= 5)
    y2i = np.interp(t1[keep], t2[np.isfinite(y2)], y2[np.isfinite(y2)])
    rmse = float(np.sqrt(np.mean((y1[keep] - y2i) ** 2)))
    lines += ["", "## Reduced against full configuration at the base point", "",
              "| configuration | unknowns | mean LDF 5-300 s [%] | lowest LDF, cycle 1 / 2 [%] | wall [s] |",
              "|---|---|---|---|---|"]
    for label, run, t, y in (("reduced (half-resolution mesh)", base_run, t1, y1),
                             ("full (generated mesh of the scenarios)", full, t2, y2)):
        info = json.loads((run / "run.json").read_text())
        c1 = np.nanmin(y[(t > 5) & (t < 172)])
        c2 = np.nanmin(y[(t > 172) & (t <= 300)])
        lines.append(f"| {label} | {info['dofs']} | {np.nanmean(y[t >= 5]):.1f} | {c1:.1f} / {c2:.1f} | "
                     f"{info['statistics']['wall_time_s']:.0f} |")
    lines += ["", f"RMSE between the two LDF curves over 5-300 s: {rmse:.2f} %-points."]


def main(argv=None) -> str:
    """Read the study directories written by ``poroframe sensitivity scenarios/studies/*.toml`` and a
    full-configuration run of the base point; write ``benchmarks/results/sensitivity.{md,csv}``:
    the study's method beside the published first- and second-order values, Saltelli first, total
    and second-order Sobol indices with 95 % confidence intervals, and the reduced configuration
    against the full one at the base point (61 + 57 runs of the reduced configuration, about 25 s
    each, 2 at a time)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", default=str(ROOT / "results" / "phalanx_study_method"))
    parser.add_argument("--saltelli", default=str(ROOT / "results" / "phalanx_saltelli"))
    parser.add_argument("--full", default=str(ROOT / "results" / "base_full_300"),
                        help="the base point on the full mesh, same window")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = parser.parse_args(argv)
    lines, rows = [], []
    study_section(Path(args.study), lines, rows)
    if (Path(args.saltelli) / "summary.json").exists():
        saltelli_section(Path(args.saltelli), lines, rows)
    if (Path(args.full) / "probes.csv").exists():
        full_section(Path(args.study) / "runs" / "00000", Path(args.full), lines)
    text = "# Sensitivity of the phalanx LDF response\n\n" + "\n".join(lines) + "\n"
    out = Path(args.out)
    (out / "sensitivity.md").write_text(text)
    with open(out / "sensitivity.csv", "w", newline="") as f:
        keys = sorted({k for r in rows for k in r})
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    print(text)
    return text


if __name__ == "__main__":
    main()
