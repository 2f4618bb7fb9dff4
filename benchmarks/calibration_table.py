"""The calibration results (``fit.json`` of ``poroframe calibrate`` directories, default results/phalanx_{all,men,women}) as one Markdown table, benchmarks/results/calibration.md (``bin/fenicsx python3 -m benchmarks.calibration_table [DIR ...]``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "calibration.md"


def _fmt(v: float) -> str:
    return f"{v:.3g}" if abs(v) < 1e4 and abs(v) >= 1e-2 else f"{v:.3e}"


def _parameters(name: str, s: dict) -> list[str]:
    tg = s["target"]
    lines = [f"{s['optimiser']}, objective {s['objective']}: {s['evaluations']} model runs "
             f"({s['failed_evaluations']} failed), {s.get('wall_s_all_sessions', s['wall_s']) / 60:.1f} min wall "
             f"on this machine (the runs' own wall times add up to {s.get('run_wall_s', 0) / 60:.1f} min, "
             f"{s.get('jobs', 2)} at a time); "
             f"residual lag-1 autocorrelation {s['residuals']['rho_lag1']:.3f} "
             f"(effective samples {s['residuals']['n_effective']:.1f} of {s['residuals']['n']}).", "",
             "| parameter | fitted | value | 95 % interval | determined | curve RMS change over the range [%-pt] |",
             "|---|---|---:|---|---|---:|"]
    for p in s["parameters"]:
        ci = (f"[{_fmt(p['ci95_low'])}, {_fmt(p['ci95_high'])}]" + (" (clipped to the bounds)" if p.get(
            "ci95_clipped_to_bounds") else "") if p["fitted"] else f"fixed ({p['fixed_by']})")
        lines.append(f"| {p['parameter']} | {'yes' if p['fitted'] else 'no'} | {_fmt(p['value'])} | {ci} | "
                     f"{'yes' if p['determined'] else 'no'}{' (at a bound)' if p['at_bound'] else ''} | "
                     f"{p['curve_rms_change_over_range_pct_points']:.1f} |")
    return [f"## {name}: median of {tg['recordings']} recordings ({tg['label']}), "
            f"{tg['window_s'][0]:g}–{tg['window_s'][1]:g} s", ""] + lines


def _identifiability(s: dict) -> list[str]:
    ident = s["identifiability"]
    sv = ", ".join(f"{v:.3g}" for v in ident["singular_values_pct_points_per_range"])
    lines = ["", f"Singular values of the Jacobian over all parameters (%-points RMS per unit normalised "
                 f"range): {sv}."]
    weakest = ident["singular_vectors"][-1]
    lines.append("Weakest direction: " + ", ".join(f"{k} {v:+.2f}" for k, v in weakest.items()) + ".")
    corr = ident["correlation_all"]
    names = list(corr)
    pairs = sorted(((abs(corr[a][b]), a, b) for i, a in enumerate(names) for b in names[i + 1:]), reverse=True)
    lines.append("Largest correlations (all parameters free): " +
                 ", ".join(f"{a}–{b} {corr[a][b]:+.3f}" for _, a, b in pairs[:3]) + ".")
    return lines


def _metrics(s: dict) -> list[str]:
    levels = [k for k in s["metrics"][0] if k.endswith("_error_pct_points")]
    curve_levels = [k for k in s["metrics"][0] if k.endswith("_error_vs_median_curve_pct_points")]
    head = " | ".join(k.replace("_error_pct_points", "").replace("_", " ") for k in levels)
    lines = ["", f"| model | RMSE [%-pt] | weighted RMSE | time in IQR | {head} |",
             "|---|---:|---:|---:|" + "---:|" * len(levels)]
    for m in s["metrics"]:
        errs = " | ".join(f"{m[k]:+.1f}" for k in levels)
        lines.append(f"| {m['model']} | {m['rmse_pct_points']:.1f} | {m['weighted_rmse_pct_points']:.1f} | "
                     f"{100 * m['fraction_in_iqr']:.0f} % | {errs} |")
    lines += ["", "(level columns: simulated minus the median over the recordings of each cycle's "
                  "ischaemia level or hyperaemia peak, %-points — a median of per-recording maxima, "
                  "higher than the peak of the median curve)", ""]
    if curve_levels:
        head = " | ".join(k.split("_error")[0].replace("_", " ") for k in curve_levels)
        lines += [f"| model | {head} |", "|---|" + "---:|" * len(curve_levels)]
        for m in s["metrics"]:
            lines.append(f"| {m['model']} | " + " | ".join(f"{m[k]:+.1f}" for k in curve_levels) + " |")
        lines += ["", "(the same levels against those of the median curve, %-points)", ""]
    return lines


def table(dirs: list[Path]) -> str:
    """The Markdown of the calibrations in ``dirs`` (one section each)."""
    lines = ["# Calibration against the in-vivo LDF corridor", "",
             "Written by `benchmarks/calibration_table.py` from `poroframe calibrate` results.", ""]
    for d in dirs:
        s = json.loads((d / "fit.json").read_text())
        lines += _parameters(d.name, s) + _identifiability(s) + _metrics(s)
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="*", type=Path)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    dirs = args.dirs or [d for d in (ROOT / "results" / n for n in ("phalanx_all", "phalanx_men", "phalanx_women"))
                         if (d / "fit.json").is_file()]
    if not dirs:
        raise SystemExit("calibration_table: no calibration results (run poroframe calibrate first)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(table(dirs))
    print(f"calibration_table: {args.out}")


if __name__ == "__main__":
    main()
