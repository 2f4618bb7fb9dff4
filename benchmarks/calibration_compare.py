"""The calibrations of issue 21 side by side — the 3-parameter fit, the 4-parameter stage-2 fit and
the vascular-tone model — as one Markdown table, benchmarks/results/calibration_compare.md, and the
tone model's figure against the corridor, docs/figures/calibration_tone.png
(``bin/fenicsx python3 -m benchmarks.calibration_compare [NAME=DIR ...]``).

Each fit is read from its ``poroframe calibrate`` directory: ``results/DIR`` first, else its
archived form ``benchmarks/results/archive/DIR`` (``benchmarks/archive.py save ... --columns time
ldf_pct``), so that a later session needs nothing else: the table reads only ``fit.json``; the
figure reads ``fit.json``, ``evals/*.json`` (to find the optimum's run) and that run's ``run.json``,
``scenario.toml`` (the stabilisation shift) and ``probes.csv`` columns ``time`` and ``ldf_pct``. A
fit with no directory is listed as missing; one with evaluations but no ``fit.json`` as in
progress; no number is made up for either.

The information criteria are given twice: each fit's own (``fit.json`` ``information_criteria``,
computed from its residuals where an older ``fit.json`` lacks them), and on one common effective
sample size — the smallest n_eff of the fits (the most correlated residuals), as
:func:`poroframe.studies.calibration.analysis.information_criteria` asks for a comparison — with
the differences to the first fit. Lower is better; a difference above 10 is decisive.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from poroframe.studies.calibration.analysis import information_criteria

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "calibration_compare.md"
FIGURE = ROOT / "docs" / "figures" / "calibration_tone.png"
ARCHIVE = ROOT / "benchmarks" / "results" / "archive"
DATA = ROOT / "data" / "ldf"
PROBE = "ldf_pct"
CYCLES = range(4)
LEVEL_NAMES = [f"{kind} {c + 1}" for c in CYCLES for kind in ("ischaemia", "hyperaemia")]

# (name, what, results directory under results/ and under the archive[, why it was stopped]): the
# comparison's fits; a stopped fit (evaluations, no fit.json, a reason) is listed, not tabulated
FITS = (("phalanx_all", "3-parameter fit (E, α, K)", "phalanx_all"),
        ("phalanx_all_stage2", "4-parameter stage-2 fit (E, α, K, L_l)", "phalanx_all_stage2"),
        ("phalanx_all_tone", "vascular-tone model (E, α, K, g, τ, P_ref)", "calibration_tone",
         "its gain went to the lower bound (the tone raised the ischaemic plateaus with the peaks); "
         "superseded by the gated form, phalanx_all_tone_gated"),
        ("phalanx_all_tone_gated", "vascular-tone model, openness gate m = 8 (E, α, K, g, τ, P_ref)",
         "calibration_tone_gated"),
        ("phalanx_all_tone_stage2", "vascular-tone model, gate m = 8, from the stage-2 optimum "
         "(E, α, K, L_l, g, τ, P_ref)", "calibration_tone_stage2"))
TONES = ("phalanx_all_tone", "phalanx_all_tone_gated", "phalanx_all_tone_stage2")   # the figure: the best of these
# (name, what, directory): refits of the selected model on finer discretisations (issue 18), not
# rivals in the model choice (their residuals are of another discretisation): listed apart
REFITS = (("phalanx_all_tone_corrected", "phalanx_all_tone_stage2's model with the defaults' steps on the draft "
           "mesh (1,733 cells), corrected by quick-mesh runs (9,488 cells) to fit as quick does",
           "calibration_tone_steps"),)
NAMES = tuple(n for n, *_ in FITS + REFITS)         # what NAME=DIR accepts


@dataclass(frozen=True)
class Fit:
    """One calibration of the comparison: where it was found and its ``fit.json`` (None unless
    ``status`` is ``fitted``)."""

    name: str
    what: str
    directory: Path | None
    status: str                     # fitted | in progress | missing
    note: str = ""
    summary: dict | None = None


def locate(name: str, what: str, candidates: list[Path], stopped: str = "") -> Fit:
    """The fit in the first candidate directory that holds a ``fit.json``; else in progress (or
    ``stopped``, with that reason) in the first one holding evaluations; else missing."""
    for d in candidates:
        if (d / "fit.json").is_file():
            s = _read_fit(d / "fit.json")
            on_disk = len(list((d / "evals").glob("*.json")))
            stale = "" if on_disk <= s.get("evaluations", on_disk) else (
                f"{on_disk} evaluations on disk, fit.json reports {s['evaluations']}: a resumed fit may be "
                "running (its fit.json is rewritten at its end)")
            return Fit(name, what, d, "fitted", stale, s)
    for d in candidates:
        points = sorted((d / "evals").glob("*.json")) if d.is_dir() else []
        if points:
            done = sum(_status(d / "evals" / p.stem) == "completed" for p in points)
            count = f"{len(points)} evaluations on disk ({done} completed)"
            if stopped:
                return Fit(name, what, d, "stopped", f"{count}, no fit.json: {stopped}")
            return Fit(name, what, d, "in progress", f"{count}, no fit.json yet")
    return Fit(name, what, None, "missing", "no results in " + " or ".join(_rel(d) for d in candidates))


REQUIRED = ("target", "objective_rms_pct_points", "parameters", "residuals", "identifiability", "metrics")


def _read_fit(path: Path) -> dict:
    """A fit.json with the keys the comparison reads; ValueError naming the file otherwise."""
    try:
        s = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not JSON ({e})") from e
    missing = [k for k in REQUIRED if k not in s]
    if missing or not any(m.get("model") == "fit" for m in s.get("metrics", [])):
        raise ValueError(f"{path}: not a poroframe calibrate fit.json (missing {', '.join(missing) or 'metrics fit'})")
    return s


def _status(run_dir: Path) -> str:
    try:
        return json.loads((run_dir / "run.json").read_text()).get("status", "")
    except (OSError, json.JSONDecodeError):
        return ""


def _rel(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(ROOT))
    except ValueError:
        return str(p)


def default_fits(overrides: dict[str, Path], fits=FITS) -> list[Fit]:
    """The fits of the comparison (or ``fits``: REFITS), from ``overrides`` (name -> directory) or
    their default places (results/DIR, then benchmarks/results/archive/DIR)."""
    return [locate(name, what, [overrides[name]] if name in overrides else
                   [ROOT / "results" / d, ARCHIVE / d], *stopped) for name, what, d, *stopped in fits]


# ---------------------------------------------------------------- numbers read from fit.json

def fit_row(s: dict) -> dict:
    """The metrics row of the fit itself (fit.json ``metrics``, model ``fit``)."""
    return next(m for m in s["metrics"] if m["model"] == "fit")


def fitted_count(s: dict) -> int:
    return sum(bool(p["fitted"]) for p in s["parameters"])


def criteria(s: dict, rho: float | None = None) -> dict:
    """AIC/AICc/BIC of a fit: its own (``fit.json``, or from its residuals if it predates them),
    or with the lag-1 autocorrelation ``rho`` of another fit (a common n_eff)."""
    own = s.get("information_criteria")
    if own is not None and rho is None:
        return own
    mean_square = own["sigma2"] if own else s["objective_rms_pct_points"] ** 2
    n = own["n"] if own else s["residuals"]["n"]
    return information_criteria(n, mean_square, fitted_count(s),
                                s["residuals"]["rho_lag1"] if rho is None else rho)


def relative_se(p: dict) -> float:
    """1.96·SE as a fraction of the parameter's range (transformed units: log10 for a log
    parameter) — the report's ``determined`` test is this below 0.25; the SE with every
    parameter free for a fixed one."""
    se = p.get("se_log10", p.get("se")) if p["fitted"] else p["se_if_fitted_with_all"]
    span = math.log10(p["maximum"] / p["minimum"]) if p["log"] else p["maximum"] - p["minimum"]
    return 1.96 * se / span if span > 0 else math.nan


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return str(v)
    return f"{v:.3g}" if 1e-2 <= abs(v) < 1e4 else f"{v:.3e}"


# ---------------------------------------------------------------- the Markdown

def status_lines(fits: list[Fit]) -> list[str]:
    lines = ["| fit | model | status | where |", "|---|---|---|---|"]
    for f in fits:
        where = _rel(f.directory) if f.directory else ""
        lines.append(f"| {f.name} | {f.what} | {f.status}{': ' + f.note if f.note else ''} | {where} |")
    return lines + [""]


def parameter_lines(fits: list[Fit]) -> list[str]:
    """Every parameter of any fit: value, 95 % interval and whether the data determine it."""
    names = list(dict.fromkeys(p["parameter"] for f in fits for p in f.summary["parameters"]))
    lines = ["| parameter | " + " | ".join(f.name for f in fits) + " |", "|---|" + "---|" * len(fits)]
    for name in names:
        cells = []
        for f in fits:
            p = next((q for q in f.summary["parameters"] if q["parameter"] == name), None)
            cells.append("—" if p is None else _parameter_cell(p))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines + ["", "(fitted: value [95 % interval, linearised with the AR(1) correction; * clipped "
                        "to the bounds]; determined: 1.96·SE below 25 % of the range, shown as a "
                        "percentage; for a fixed parameter, what it would be if freed)", ""]


def _parameter_cell(p: dict) -> str:
    rel = f"{100 * relative_se(p):.0f} %"
    if not p["fitted"]:
        return f"{_fmt(p['value'])} fixed (if freed: {'determined' if p['determined'] else 'not determined'}, {rel})"
    clip = "*" if p.get("ci95_clipped_to_bounds") else ""
    bound = ", at a bound" if p.get("at_bound") else ""
    return (f"**{_fmt(p['value'])}** [{_fmt(p['ci95_low'])}, {_fmt(p['ci95_high'])}]{clip}; "
            f"{'determined' if p['determined'] else 'NOT determined'} ({rel}{bound})")


def metric_lines(fits: list[Fit]) -> list[str]:
    """RMSE, time in the IQR and the per-cycle level errors of each fit (reduced configuration,
    as fitted)."""
    head = " | ".join(LEVEL_NAMES)
    lines = [f"| fit | parameters | RMSE [%-pt] | weighted RMSE | time in IQR | {head} |",
             "|---|---:|---:|---:|---:|" + "---:|" * len(LEVEL_NAMES)]
    curve = [f"| fit | {head} |", "|---|" + "---:|" * len(LEVEL_NAMES)]
    for f in fits:
        m = fit_row(f.summary)
        lines.append(f"| {f.name} | {fitted_count(f.summary)} | {m['rmse_pct_points']:.1f} | "
                     f"{m['weighted_rmse_pct_points']:.1f} | {100 * m['fraction_in_iqr']:.0f} % | "
                     + " | ".join(_level(m, n, "_error_pct_points") for n in LEVEL_NAMES) + " |")
        curve.append(f"| {f.name} | " + " | ".join(_level(m, n, "_error_vs_median_curve_pct_points")
                                                 for n in LEVEL_NAMES) + " |")
    return (lines + ["", "(levels: simulated minus the median over the recordings of each cycle's ischaemia "
                         "plateau or hyperaemia peak, %-points)", ""]
            + curve + ["", "(the same levels against those of the median curve, %-points)", ""])


def _level(m: dict, name: str, suffix: str) -> str:
    v = m.get(name.replace(" ", "_") + suffix)
    return "—" if v is None else f"{v:+.1f}"


def common_rho(fits: list[Fit]) -> float:
    """The largest lag-1 autocorrelation of the fits: the smallest, common n_eff."""
    return max(f.summary["residuals"]["rho_lag1"] for f in fits)


def criteria_lines(fits: list[Fit]) -> list[str]:
    """Each fit's own criteria, then all on the common n_eff with the differences to the first."""
    rho = common_rho(fits)
    common = [criteria(f.summary, rho) for f in fits]
    samples = {c["n"] for c in common}
    lines = ["| fit | k | n | ρ₁ | n_eff | σ̂ [%-pt] | AIC | AICc | BIC | common n_eff: AIC | AICc | BIC | "
             "ΔAIC | ΔBIC |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for f, c in zip(fits, common):
        own = criteria(f.summary)
        lines.append(f"| {f.name} | {own['k']} | {own['n']} | {own['rho_lag1']:.3f} | {own['n_effective']:.1f} | "
                     f"{math.sqrt(own['sigma2']):.2f} | {own['aic']:.1f} | {own['aicc']:.1f} | {own['bic']:.1f} | "
                     f"{c['aic']:.1f} | {c['aicc']:.1f} | {c['bic']:.1f} | {c['aic'] - common[0]['aic']:+.1f} | "
                     f"{c['bic'] - common[0]['bic']:+.1f} |")
    note = (f"(k: fitted parameters + σ̂²; common n_eff = {common[0]['n_effective']:.1f}, from ρ₁ = {rho:.3f}; "
            f"Δ: against {fits[0].name}, negative favours the fit; |Δ| > 10 is decisive)")
    if len(samples) > 1:
        note += f" — NOT comparable: the fits have different sample counts {sorted(samples)}"
        return lines + ["", note, ""]
    best = fits.index(best_by_bic(fits))
    rivals = sorted(c["bic"] - common[best]["bic"] for i, c in enumerate(common) if i != best)
    verdict = (f"**Lowest BIC on the common n_eff: {fits[best].name}**"
               + (f", {rivals[0]:.1f} below the next ({'decisive' if rivals[0] > 10 else 'not decisive'})."
                  if rivals else "."))
    return lines + ["", note, "", verdict, ""]


def best_by_bic(fits: list[Fit]) -> Fit:
    """The fitted fit with the lowest BIC on the common n_eff of the fitted fits."""
    done = [f for f in fits if f.status == "fitted"]
    rho = common_rho(done)
    return min(done, key=lambda f: criteria(f.summary, rho)["bic"])


def identifiability_lines(f: Fit, reference: Fit | None) -> list[str]:
    """What the data determine in one fit: its singular values, the parameters it adds to the
    reference fit, and its flat directions."""
    ident = f.summary["identifiability"]
    sv = ", ".join(f"{v:.3g}" for v in ident["singular_values_pct_points_per_range"])
    known = {p["parameter"] for p in reference.summary["parameters"] if p["fitted"]} if reference else set()
    added = [p for p in f.summary["parameters"] if p["fitted"] and p["parameter"] not in known]
    lines = [f"- **{f.name}**: singular values of the Jacobian over all parameters {sv} "
             "(%-points RMS per unit normalised range)."]
    if added and reference is not None and reference is not f:
        lines.append(f"  Added to {reference.name}: " + "; ".join(
            f"{p['parameter']} {'determined' if p['determined'] else 'NOT determined'} "
            f"(1.96·SE = {100 * relative_se(p):.0f} % of its range)" for p in added) + ".")
    weakest = ident["singular_vectors"][-1]
    lines.append("  Weakest direction: " + ", ".join(f"{k} {v:+.2f}" for k, v in weakest.items())
                 + f"; flat directions (< 1 % of the largest): {len(ident['flat'])}.")
    corr = ident.get("correlation_all", {})
    names = list(corr)
    pairs = sorted(((abs(corr[a][b]), a, b) for i, a in enumerate(names) for b in names[i + 1:]
                    if math.isfinite(corr[a][b])), reverse=True)
    if pairs:
        lines.append("  Largest correlations (all parameters free): "
                     + ", ".join(f"{a}–{b} {corr[a][b]:+.3f}" for _, a, b in pairs[:3]) + ".")
    return lines


def refit_lines(refits: list[Fit], selected: Fit) -> list[str]:
    """The selected model's refits: each one's runs and fit RMSE and, for a corrected (multi-fidelity)
    one, the fine runs' RMSE measured at its start and at its result, then their values beside the
    selected fit's."""
    lines = ["The model with the lowest BIC, fitted again where its discretisation error is smaller "
             "(issue 18, `docs/accuracy.md`): the same parameters, median and window; the fit's own RMSE (a "
             "corrected fit's: its runs plus the last fine-minus-coarse difference) and, measured by a run, "
             "the fine discretisation's.", "",
             "| refit | model | status | runs | the fit's RMSE [%-pt] | fine runs | "
             "fine: RMSE at the start | at the result | where |", "|---|---|---|---:|---:|---:|---:|---:|---|"]
    for f in refits:
        where = _rel(f.directory) if f.directory else ""
        if f.status != "fitted":
            lines.append(f"| {f.name} | {f.what} | {f.status}{': ' + f.note if f.note else ''} | | | | | | {where} |")
            continue
        c = f.summary.get("corrections")
        fine = (f"| {len(c['records'])} | {c['fine_rmse_at_start']:.2f} | {c['fine_rmse_at_fit']:.2f} " if c
                else "| 0 | — | — ")
        unrun = f.summary.get("unrun_evaluations", 0)
        runs = f.summary["evaluations"] - unrun
        lines.append(f"| {f.name} | {f.what} | fitted | {runs}{f' (+{unrun} never run)' if unrun else ''} | "
                     f"{fit_row(f.summary)['rmse_pct_points']:.2f} {fine}| {where} |")
    done = [f for f in refits if f.status == "fitted"]
    return lines + [""] + (parameter_lines([selected] + done) if done else [])


def table(fits: list[Fit], refits: list[Fit] = ()) -> str:
    """The comparison's Markdown (the missing and unfinished fits listed, not tabulated), then the
    selected model's ``refits``."""
    done = [f for f in fits if f.status == "fitted"]
    lines = ["# Calibration: the 3-parameter fit, the stage-2 fit and the vascular-tone model", "",
             "Written by `benchmarks/calibration_compare.py` from the `fit.json` of each `poroframe "
             "calibrate` directory (reduced configuration, against the median of the recordings).", "",
             "## Fits", ""] + status_lines(fits)
    if not done:
        return "\n".join(lines + ["No fit has finished: nothing to compare.", ""])
    lines += ["## Parameters", ""] + parameter_lines(done)
    lines += ["## Fit to the corridor", ""] + metric_lines(done)
    lines += ["## Information criteria", ""] + criteria_lines(done)
    lines += ["## Identifiability", ""]
    for f in done:
        lines += identifiability_lines(f, done[0])
    if refits:
        lines += ["", "## The selected model refitted on finer discretisations", ""] + refit_lines(
            list(refits), best_by_bic(done))
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- the figure

def optimum_run(f: Fit) -> Path:
    """The evaluation directory of the fit's optimum: the one whose ``evals/NNNNN.json`` values
    are fit.json's parameter values."""
    best = {p["parameter"]: p["value"] for p in f.summary["parameters"]}
    for point in sorted((f.directory / "evals").glob("*.json")):
        values = json.loads(point.read_text())["values"]
        if values.keys() == best.keys() and all(math.isclose(values[k], v, rel_tol=1e-9) for k, v in best.items()):
            return point.with_suffix("")
    raise SystemExit(f"calibration_compare: no evaluation in {f.directory / 'evals'} has the optimum of its fit.json")


def marks(t: np.ndarray, y: np.ndarray) -> list[dict]:
    """Per cycle: the ischaemia plateau (median over the hold, the report's level) and the
    hyperaemia peak (maximum from unloading to the next load) of a curve, with the peak's time;
    NaN for a window the curve does not cover."""
    from poroframe_ldf.protocol import HOLDS, RELEASES

    out = []
    for c in CYCLES:
        hold = (t >= HOLDS[c][0]) & (t <= HOLDS[c][1])
        rel = np.flatnonzero((t >= RELEASES[c][0]) & (t <= RELEASES[c][1]))
        peak = rel[np.argmax(y[rel])] if rel.size else None
        out.append({"hold_s": HOLDS[c], "ischaemia": float(np.median(y[hold])) if hold.any() else math.nan,
                    "peak_s": float(t[peak]) if peak is not None else math.nan,
                    "hyperaemia": float(y[peak]) if peak is not None else math.nan})
    return out


def target_of(s: dict, data: Path):
    """The fit's target (median and quartiles of its group of recordings over its window)."""
    from types import MappingProxyType

    from poroframe_ldf.target import build

    settings = MappingProxyType({"data": data, "group": s["target"]["label"], "subjects": ()})
    return build(settings, *s["target"]["window_s"], str(data))


def figure(path: Path, tg, curve: tuple[np.ndarray, np.ndarray], title: str) -> list[dict]:
    """The fitted curve on the corridor with each cycle's plateau and peak marked for the model and
    the data; returns the model's and the data's marks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, y = curve
    model, median = marks(t, y), marks(tg.t, tg.median)
    fig, ax = plt.subplots(figsize=(12, 6))
    ax.fill_between(tg.t, tg.q25, tg.q75, color="grey", alpha=0.3, label=f"recordings: IQR ({tg.recordings})")
    ax.plot(tg.t, tg.median, color="k", lw=1.0, label="recordings: median")
    ax.plot(t, y, color="C3", lw=1.8, label="tone model (fit)")
    for c, (m, d) in enumerate(zip(model, median)):
        _mark_cycle(ax, c, m, d, tg.levels)
    ax.set_xlim(tg.t[0], tg.t[-1])
    ax.set_ylim(0, 1.2 * ax.get_ylim()[1])
    ax.set_xlabel("time from the first load [s]")
    ax.set_ylabel(tg.axis or "LDF [% of basal]")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.12))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [{"model": m, "median_curve": d} for m, d in zip(model, median)]


def _mark_cycle(ax, c: int, m: dict, d: dict, levels: dict) -> None:
    """Cycle ``c``'s plateaus (model: solid red, median curve: dashed blue) and peaks (model ▲,
    median curve ▽, median of the recordings' peaks ×), labelled once, with the model's errors
    against the median curve's levels [%-points]."""
    def label(text):
        return None if c else text

    ax.hlines(m["ischaemia"], *m["hold_s"], color="C3", lw=3.5, alpha=0.8, label=label("model: ischaemia plateau"))
    ax.hlines(d["ischaemia"], *d["hold_s"], color="C0", lw=2.5, ls="--", zorder=3, label=label("median curve: plateau"))
    ax.plot(m["peak_s"], m["hyperaemia"], "^", color="C3", ms=9, label=label("model: peak"))
    ax.plot(d["peak_s"], d["hyperaemia"], "v", color="C0", ms=9, mew=1.8, mfc="none", zorder=4,
            label=label("median curve: peak"))
    ax.plot(d["peak_s"], levels.get(f"hyperaemia {c + 1}", math.nan), "x", color="C0", ms=8, mew=1.8, zorder=4,
            label=label("median of the recordings' peaks"))
    peak = m["hyperaemia"] - d["hyperaemia"]
    plateau = m["ischaemia"] - d["ischaemia"]
    top = np.nanmax([m["hyperaemia"], d["hyperaemia"], levels.get(f"hyperaemia {c + 1}", math.nan)])
    ax.annotate(f"cycle {c + 1}\npeak {peak:+.0f}\nplateau {plateau:+.0f}", (m["peak_s"], top), xytext=(0, 8),
                textcoords="offset points", ha="center", fontsize=8)


def tone_figure(f: Fit, path: Path, data: Path, tg=None) -> Path:
    """The tone fit's figure from its optimum's run (``tg``: the target, else built from ``data``)."""
    from poroframe.studies.calibration.evaluations import simulated

    tg = tg if tg is not None else target_of(f.summary, data)
    m = fit_row(f.summary)
    figure(path, tg, simulated(optimum_run(f), PROBE),
           f"{f.name}: the vascular-tone model against the median of {tg.recordings} recordings ({tg.label}); "
           f"RMSE {m['rmse_pct_points']:.1f} %-points, {100 * m['fraction_in_iqr']:.0f} % of the time in the IQR "
           "(reduced configuration)\nper cycle: the model's peak and plateau minus the median curve's [%-points]")
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fits", nargs="*", metavar="NAME=DIR",
                        help=f"a fit's directory in place of its default ({', '.join(NAMES)})")
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--figure", type=Path, default=FIGURE)
    parser.add_argument("--data", type=Path, default=DATA, help="the LDF recordings of the corridor")
    args = parser.parse_args(argv)
    overrides = {}
    for item in args.fits:
        name, sep, d = item.partition("=")
        if not sep or name not in NAMES:
            print(f"calibration_compare: {item!r}: expected NAME=DIR with NAME one of "
                  f"{', '.join(NAMES)}", file=sys.stderr)
            return 2
        overrides[name] = Path(d)
    try:
        fits, refits = default_fits(overrides), default_fits(overrides, REFITS)
    except ValueError as e:
        print(f"calibration_compare: {e}; nothing written", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(table(fits, refits))
    print(f"calibration_compare: {args.out} ({', '.join(f'{f.name} {f.status}' for f in fits + refits)})")
    tones = [f for f in fits if f.name in TONES and f.status == "fitted"]
    if tones:
        tone = min(tones, key=lambda f: fit_row(f.summary)["rmse_pct_points"])
        print(f"calibration_compare: {tone_figure(tone, args.figure, args.data)} ({tone.name}, the tone fit "
              "with the lowest RMSE)")
    else:
        print(f"calibration_compare: no tone fit has finished ({', '.join(TONES)}): no figure written")
    return 0


if __name__ == "__main__":
    sys.exit(main())
