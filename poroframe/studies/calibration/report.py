"""The files a calibration writes at its optimum: fit.json (with the information criteria AIC, AICc,
BIC on the autocorrelation-corrected sample size), parameters.csv, fit_metrics.csv, evaluations.csv,
fitted.toml, fit.png."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np

from poroframe.core import scenario as sc
from poroframe.errors import ScenarioError
from poroframe.studies.batch import status_of, wall_of
from poroframe.studies.calibration import analysis, correction
from poroframe.studies.calibration.evaluations import simulated
from poroframe.studies.ranges import to_values
from poroframe.studies.rows import write_rows


def curves(cal, ev, z_best, z0, compare_dirs, fine: Path | None = None) -> dict:
    """The simulated curves to report: the fit and the initial point (with the multi-fidelity
    correction δ, if any: what was fitted), the fine model at the fit (``fine``: its run there,
    uncorrected) and the compared scenarios (None where a run did not complete)."""
    probe = cal.table["probe"]

    def corrected(run_dir):
        if status_of(run_dir) != "completed":
            return None
        t, y = simulated(run_dir, probe)
        return (t, y + ev.discrepancy.on(t)) if ev.discrepancy is not None else (t, y)

    out = {"fit": corrected(ev.run_dir(z_best)), "initial": corrected(ev.run_dir(z0))}
    if fine is not None:
        out["fine"] = simulated(fine, probe)
    for d in compare_dirs:
        out[d.name] = simulated(d, probe) if status_of(d) == "completed" else None
    return out


def report(cal, out, tg, ev, best, starts, r, J_all, z0, compare_dirs, wall, registry,
           corrections: list[dict] = ()) -> dict:
    """Analyse the optimum, write every output file and return the summary (fit.json).
    ``corrections``: the multi-fidelity records (correction.correct), the last one the fine run
    at the optimum."""
    free = list(cal.free)
    values = to_values(cal.parameters, best["z"])
    unc = analysis.uncertainty(cal, r, J_all[:, free], free)
    unc_all = analysis.uncertainty(cal, r, J_all, range(len(cal.parameters)))
    rows = [analysis.parameter_row(cal, i, values, best["z"], unc, unc_all, J_all) for i in range(len(cal.parameters))]
    fine = correction.fine_dir(out, corrections[-1]["correction"]) if corrections else None
    shown = curves(cal, ev, best["z"], z0, compare_dirs, fine)
    metric_rows = [{"model": name, **analysis.metrics(*curve, tg, ev.w, cal.kind)}
                   for name, curve in shown.items() if curve is not None]
    evaluations = ev.rows()
    criteria = analysis.information_criteria(len(r), float(np.mean(r ** 2)), len(free), unc["rho_lag1"])
    summary = _summary(cal, out, tg, best, starts, rows, unc, unc_all, metric_rows, evaluations, wall) \
        | {"information_criteria": criteria}
    if corrections:
        summary["corrections"] = {"fine_set": list(cal.fine_sets), "records": list(corrections),
                                  "fine_rmse_at_fit": corrections[-1]["fine_rmse"],   # start: the plain
                                  "fine_rmse_at_start": corrections[0]["fine_rmse"]}  # fit or the initial values
        write_rows(out / "corrections.csv", list(corrections))
    write_rows(out / "parameters.csv", rows)
    write_rows(out / "fit_metrics.csv", metric_rows)
    write_rows(out / "evaluations.csv", evaluations)
    (out / "fit.json").write_text(json.dumps(summary, indent=1, default=_json) + "\n")
    write_fitted(cal, out, values, best["rms"], tg, registry)
    try:
        plot(out / "fit.png", tg, shown, f"{cal.table['name']}: {tg.label} ({tg.recordings} recordings)")
    except Exception as e:  # a plot must not hide the numbers
        print(f"poroframe calibrate: plot failed: {e}")
    return summary


def _summary(cal, out, tg, best, starts, rows, unc, unc_all, metric_rows, evaluations, wall) -> dict:
    free = list(cal.free)
    n = len(tg.t)
    return {
        "calibration": str(cal.source), "target": {"label": tg.label, "recordings": tg.recordings,
                                                   "window_s": [float(tg.t[0]), float(tg.t[-1])], "samples": n,
                                                   "levels": tg.levels},
        "objective": cal.table["objective"], "optimiser": cal.table["optimiser"], "jobs": cal.table["jobs"],
        "objective_rms_pct_points": best["rms"], "result": {k: v for k, v in best.items() if k != "z"},
        "starts": [{k: v for k, v in s.items() if k != "z"}
                   | {"values": dict(zip(cal.names, map(float, to_values(cal.parameters, s["z"]))))} for s in starts],
        "parameters": rows, "correlation": analysis.matrix([cal.names[i] for i in free], unc["corr"]),
        "residuals": {"n": n, "rho_lag1": unc["rho_lag1"], "n_effective": unc["n_effective"], "s_pct_points": unc["s"]},
        "identifiability": analysis.identifiability(cal.names, unc_all),
        "metrics": metric_rows,
        "evaluations": len(evaluations), "failed_evaluations": sum(e["status"] == "failed" for e in evaluations),
        "unrun_evaluations": sum(e["status"] not in ("completed", "failed") for e in evaluations),   # withdrawn or stopped
        "wall_s": round(wall, 1), "wall_s_all_sessions": round(sessions_wall(out), 1),
        "run_wall_s": round(sum(wall_of(out / "evals" / f"{e['index']:05d}") for e in evaluations), 1),
        "out": str(out),
    }


def sessions_wall(out: Path) -> float:
    """The wall time [s] of every invocation of the calibration (sessions.csv), summed."""
    with open(out / "sessions.csv", newline="") as f:
        return sum(float(r["wall_s"]) for r in csv.DictReader(f))


def _json(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    raise TypeError(type(v))


def write_fitted(cal, out: Path, values, rms: float, tg, registry) -> Path:
    """``fitted.toml``: the base scenario (``extends``) with the fitted values; validated before
    it is written."""
    raw: dict = {"extends": os.path.relpath(cal.scenario, out.resolve()),
                 "metadata": {"name": f"{cal.table['name']}_fitted",
                              "description": f"calibrated against {tg.what}: RMSE {rms:.1f} %-points"}}
    for p, v in zip(cal.parameters, values):
        node = raw
        *tables, key = p.key.split(".")
        for k in tables:
            node = node.setdefault(k, {})
        node[key] = float(v)
    text = ("# Written by poroframe calibrate from " + str(cal.source) + ".\n"
            "# Calibrated with --set " + " ".join(cal.sets) + "\n"
            "# (these configuration overrides are not part of the fitted model and not applied here).\n"
            + sc.dumps(raw))
    path = out / "fitted.toml"
    tmp = out / ".fitted.toml.tmp"
    tmp.write_text(text)
    try:
        sc.load(tmp, registry)
    except ScenarioError:
        tmp.unlink()
        raise
    os.replace(tmp, path)
    return path


def plot(path: Path, tg, curves: dict, title: str) -> None:
    """``fit.png``: the target's band and median, the fit, the initial point and the compared runs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(12, 4.5))
    ax.fill_between(tg.t, tg.q25, tg.q75, color="grey", alpha=0.3, label="recordings: IQR")
    ax.plot(tg.t, tg.median, color="k", lw=1.0, label="recordings: median")
    for name, curve in curves.items():
        if curve is not None:
            style = {"fit": dict(lw=2.0, color="C3"), "initial": dict(lw=1.0, ls="--", color="C0"),
                     "fine": dict(lw=1.5, ls=":", color="C2")}.get(name, dict(lw=1.0))
            ax.plot(*curve, label=name, **style)
    ax.set_xlim(tg.t[0], tg.t[-1])
    ax.set_ylim(bottom=0)
    ax.set_xlabel("time from the first load [s]")
    ax.set_ylabel(tg.axis)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
