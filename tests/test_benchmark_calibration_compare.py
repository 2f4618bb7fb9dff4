"""benchmarks/calibration_compare.py on synthetic calibration directories: the comparison's numbers
(hand-computed information criteria on the common n_eff, the fit.json values), missing and
unfinished fits listed as such, and the tone figure's marks from the archived (trimmed) form."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from benchmarks import archive
from benchmarks import calibration_compare as cc
from poroframe.studies.calibration.analysis import information_criteria
from poroframe.studies.target import Target
from poroframe_ldf.protocol import HOLDS, RELEASES

SHIFT = 5.0                                         # s, the runs' stabilisation (probes time − SHIFT)
T = np.arange(0.0, 778.5 + 0.25, 0.5)               # s, the target's grid


def _curve(t, plateau, peaks):
    """100 % at rest, ``plateau`` over each hold, a triangular peak ``peaks[c]`` 10 s after each
    release (20 s wide); rest elsewhere."""
    y = np.full_like(t, 100.0)
    for c, (hold, rel) in enumerate(zip(HOLDS, RELEASES)):
        y[(t >= hold[0]) & (t <= hold[1])] = plateau
        tip = rel[0] + 10.0
        triangle = 100.0 + (peaks[c] - 100.0) * (1 - np.abs(t - tip) / 10.0)
        y = np.maximum(y, np.where(np.abs(t - tip) <= 10.0, triangle, 0.0))
    return y


def _target():
    median = _curve(T, 30.0, (150.0, 160.0, 170.0, 180.0))
    levels = {f"{k} {c + 1}": v for c in range(4)
              for k, v in (("ischaemia", 31.0), ("hyperaemia", 200.0 + 10 * c))}
    levels |= {f"{k} {c + 1} of the median curve": v for c in range(4)
               for k, v in (("ischaemia", 30.0), ("hyperaemia", 150.0 + 10 * c))}
    return Target("all", 3, T, median, median - 10.0, median + 10.0, levels, axis="LDF [% of basal]")


def _parameter(name, value, fitted=True, log=False, lo=0.0, hi=20.0, se=1.0, determined=True):
    return {"parameter": name, "fitted": fitted, "value": value, "minimum": lo, "maximum": hi, "log": log,
            ("se_log10" if log else "se"): se if fitted else math.nan, "se_if_fitted_with_all": se,
            "ci95_low": value - 1.0, "ci95_high": value + 1.0, "ci95_clipped_to_bounds": False,
            "at_bound": False, "determined": determined, "fixed_by": "" if fitted else "fixed = true"}


def _summary(parameters, rms, rho, levels_error, ic=True):
    n = 100
    metrics = {"model": "fit", "rmse_pct_points": rms, "weighted_rmse_pct_points": rms, "fraction_in_iqr": 0.76}
    for c in range(4):
        for k in ("ischaemia", "hyperaemia"):
            metrics[f"{k}_{c + 1}_error_pct_points"] = levels_error
            metrics[f"{k}_{c + 1}_error_vs_median_curve_pct_points"] = -levels_error
    names = [p["parameter"] for p in parameters]
    corr = {a: {b: 1.0 if a == b else 0.9 if {a, b} == {"gain", "tau"} else 0.1 for b in names} for a in names}
    s = {"target": {"label": "all", "recordings": 3, "window_s": [0.0, 778.5], "samples": n},
         "objective_rms_pct_points": rms, "parameters": parameters,
         "residuals": {"n": n, "rho_lag1": rho, "n_effective": n * (1 - rho) / (1 + rho)},
         "identifiability": {"singular_values_pct_points_per_range": [300.0, 5.0],
                             "singular_vectors": [dict.fromkeys(names, 0.5), dict.fromkeys(names, -0.5)],
                             "flat": [], "correlation_all": corr},
         "metrics": [metrics, metrics | {"model": "initial"}]}
    fitted = sum(p["fitted"] for p in parameters)
    return s | ({"information_criteria": information_criteria(n, rms ** 2, fitted, rho)} if ic else {})


def _results(tmp_path):
    """results/phalanx_all (an older fit.json, no criteria), results/calibration_tone with its
    optimum's run (extra probe columns); no stage-2 fit."""
    three = [_parameter("E", 7.2e4, lo=5e4, hi=1e6), _parameter("alpha", 2.92, lo=2, hi=6),
             _parameter("K", 830.0, lo=785, hi=7854), _parameter("L_b", 1e-9, fitted=False, log=True, lo=1e-10,
                                                                  hi=1e-8, se=3.0, determined=False)]
    tone = three[:3] + [_parameter("gain", 3.0, se=4.0, determined=False),
                        _parameter("tau", 30.0, log=True, lo=5.0, hi=300.0, se=0.1)]
    root = tmp_path / "results"
    (root / "phalanx_all").mkdir(parents=True)
    (root / "phalanx_all" / "fit.json").write_text(json.dumps(_summary(three, 2.0, 0.5, 1.5, ic=False)))
    d = root / "calibration_tone"
    (d / "evals" / "00000").mkdir(parents=True)
    (d / "fit.json").write_text(json.dumps(_summary(tone, 1.0, 0.8, -0.5) | {"evaluations": 1}))
    values = {p["parameter"]: p["value"] for p in tone}
    (d / "evals" / "00000.json").write_text(json.dumps({"z": [0.1] * 5, "values": values | {"gain": 2.0}}))
    (d / "evals" / "00001.json").write_text(json.dumps({"z": [0.2] * 5, "values": values}))
    run = d / "evals" / "00001"
    run.mkdir()
    (run / "run.json").write_text(json.dumps({"status": "completed"}))
    (run / "scenario.toml").write_text(f"[time]\nstabilisation = {SHIFT}\n")
    ts = np.arange(0.0, 790.0, 1.0)
    y = _curve(ts, 40.0, (120.0, 130.0, 140.0, 200.0))
    rows = "\n".join(f"{t + SHIFT},{v},0.0" for t, v in zip(ts, y))
    (run / "probes.csv").write_text("time,ldf_pct,u_probe\n,,\n" + rows + "\n")    # first row unset
    return root


def _row(text, name, after):
    """The cells of ``name``'s row in the table that follows the line starting with ``after``."""
    section = text[text.index(after):]
    line = next(ln for ln in section.splitlines() if ln.startswith(f"| {name} |"))
    return [c.strip() for c in line.strip("|").split("|")]


def test_table_numbers_and_missing_fit(tmp_path, monkeypatch):
    root = _results(tmp_path)
    monkeypatch.setattr(cc, "ROOT", tmp_path)
    monkeypatch.setattr(cc, "ARCHIVE", tmp_path / "archive")
    fits = cc.default_fits({})
    assert [f.status for f in fits] == ["fitted", "missing", "fitted", "missing", "missing"]   # no gated fits
    text = cc.table(fits)
    assert "| phalanx_all_stage2 |" in text and "missing" in _row(text, "phalanx_all_stage2", "## Fits")[2]
    assert "phalanx_all_stage2" not in text[text.index("## Parameters"):]        # nothing invented
    assert fits[2].note == ("2 evaluations on disk, fit.json reports 1: a resumed fit may be running "
                            "(its fit.json is rewritten at its end)") and fits[0].note == ""
    # fit metrics as in fit.json
    assert _row(text, "phalanx_all", "## Fit to the corridor")[1:6] == ["3", "2.0", "2.0", "76 %", "+1.5"]
    assert _row(text, "phalanx_all_tone", "## Fit to the corridor")[5:] == ["-0.5"] * 8
    assert _row(text, "phalanx_all_tone", "(levels:")[1:] == ["+0.5"] * 8
    # information criteria by hand: common ρ = 0.8 (the tone fit's), n_eff = 100·0.2/1.8; k = 5 + 1
    # against 3 + 1: ΔAIC = n_eff ln(σ̂²_tone/σ̂²_3) + 2 Δk, ΔBIC = n_eff ln(σ̂²_tone/σ̂²_3) + Δk ln n_eff
    n_eff = 100 * 0.2 / 1.8
    d_aic = n_eff * (math.log(1.0) - math.log(4.0)) + 2 * (6 - 4)
    d_bic = n_eff * (math.log(1.0) - math.log(4.0)) + (6 - 4) * math.log(n_eff)
    row = _row(text, "phalanx_all_tone", "## Information criteria")
    assert row[1] == "6" and row[-2:] == [f"{d_aic:+.1f}", f"{d_bic:+.1f}"] == ["-11.4", "-10.6"]
    old = _row(text, "phalanx_all", "## Information criteria")           # own criteria from its residuals
    assert old[1:5] == ["4", "100", "0.500", f"{100 / 3:.1f}"]
    assert float(old[6]) == pytest.approx(100 / 3 * (math.log(2 * math.pi * 4.0) + 1) + 8, abs=0.05)
    assert f"common n_eff = {n_eff:.1f}" in text
    # the verdict: the tone fit's BIC is 10.6 below the 3-parameter fit's, decisive
    assert "**Lowest BIC on the common n_eff: phalanx_all_tone**, 10.6 below the next (decisive)." in text
    assert cc.best_by_bic(fits) is fits[2]
    # identifiability: the tone's parameters, 1.96·SE over the range
    ident = text[text.index("## Identifiability"):]
    assert "gain NOT determined (1.96·SE = 39 % of its range)" in ident
    assert f"tau determined (1.96·SE = {100 * 1.96 * 0.1 / math.log10(60):.0f} % of its range)" in ident
    assert "Largest correlations (all parameters free): gain–tau +0.900, " in ident
    assert "1.000e-09 fixed (if freed: not determined, 294 %)" in text          # 1.96·3/log10(100)


def test_a_refit_of_the_selected_model_is_listed_apart(tmp_path, monkeypatch):
    """A refit on a finer discretisation is not a rival in the model choice: it has its own section,
    its fit's RMSE and the fine runs' measured RMSE, its values beside the selected
    fit's; an unfinished one is listed as such."""
    root = _results(tmp_path)
    monkeypatch.setattr(cc, "ROOT", tmp_path)
    monkeypatch.setattr(cc, "ARCHIVE", tmp_path / "archive")
    fits = cc.default_fits({})
    refit_dir = root / "calibration_tone_steps"
    (refit_dir / "evals").mkdir(parents=True)
    (refit_dir / "evals" / "00000.json").write_text("{}")
    refits = cc.default_fits({}, cc.REFITS)
    assert [f.status for f in refits] == ["in progress"]
    assert "| phalanx_all_tone_corrected |" in cc.table(fits, refits).split("## The selected model refitted")[1]
    tone = json.loads((root / "calibration_tone" / "fit.json").read_text())
    tone["parameters"][0] = tone["parameters"][0] | {"value": 8.1e4}
    records = [{"fine_rmse": 12.7}, {"fine_rmse": 12.3}, {"fine_rmse": 12.1}]
    (refit_dir / "fit.json").write_text(json.dumps(
        tone | {"evaluations": 1, "corrections": {"records": records, "fine_rmse_at_start": 12.7,
                                                  "fine_rmse_at_fit": 12.1}}))
    refits = cc.default_fits({}, cc.REFITS)
    text = cc.table(fits, refits)
    section = text[text.index("## The selected model refitted"):]
    assert "## Information criteria" not in section and "phalanx_all_tone_corrected" not in \
        text[:text.index("## The selected model refitted")]
    row = _row(text, "phalanx_all_tone_corrected", "## The selected model refitted")
    assert row[2:8] == ["fitted", "1", "1.00", "3", "12.70", "12.10"]
    values = _row(text, "E", "## The selected model refitted")
    assert values[1].startswith("**7.200e+04**") and values[2].startswith("**8.100e+04**")   # selected, refit


def test_in_progress_and_bad_argument(tmp_path, capsys):
    d = tmp_path / "running"
    (d / "evals" / "00000").mkdir(parents=True)
    (d / "evals" / "00000.json").write_text("{}")
    (d / "evals" / "00001.json").write_text("{}")
    (d / "evals" / "00000" / "run.json").write_text('{"status": "completed"}')
    f = cc.locate("phalanx_all_tone", "tone", [tmp_path / "absent", d])
    assert (f.status, f.summary) == ("in progress", None)
    assert f.note == "2 evaluations on disk (1 completed), no fit.json yet"
    assert "No fit has finished" in cc.table([f])
    stopped = cc.locate("phalanx_all_tone", "tone", [d], "its gain went to zero")
    assert (stopped.status, stopped.note) == ("stopped", "2 evaluations on disk (1 completed), no fit.json: "
                                                         "its gain went to zero")
    assert "| stopped: 2 evaluations" in cc.table([stopped])
    assert cc.main(["nonsense=" + str(d), "--out", str(tmp_path / "t.md")]) == 2
    assert "expected NAME=DIR" in capsys.readouterr().err and not (tmp_path / "t.md").exists()
    (d / "fit.json").write_text('{"target": {}}')
    assert cc.main([f"phalanx_all={d}", "--out", str(tmp_path / "t.md")]) == 2
    err = capsys.readouterr().err
    assert f"{d / 'fit.json'}: not a poroframe calibrate fit.json (missing objective_rms_pct_points" in err
    assert not (tmp_path / "t.md").exists()


def test_figure_from_the_archived_form(tmp_path, monkeypatch):
    """What ``archive save --columns time ldf_pct`` keeps is enough for the table and the figure."""
    root = _results(tmp_path)
    kept = tmp_path / "archive"
    for name in ("phalanx_all", "calibration_tone"):
        archive.save(root / name, kept / name, ["time", "ldf_pct"])
    assert (kept / "calibration_tone" / "evals" / "00001" / "probes.csv").read_text().startswith("time,ldf_pct\n")
    monkeypatch.setattr(cc, "ROOT", tmp_path / "elsewhere")          # no results/: the archive is used
    monkeypatch.setattr(cc, "ARCHIVE", kept)
    fits = cc.default_fits({})
    assert [f.status for f in fits] == ["fitted", "missing", "fitted", "missing", "missing"]   # no gated fits
    assert fits[2].directory == kept / "calibration_tone"
    assert cc.optimum_run(fits[2]) == kept / "calibration_tone" / "evals" / "00001"
    png = tmp_path / "fig" / "calibration_tone.png"
    assert cc.tone_figure(fits[2], png, data=None, tg=_target()) == png
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from poroframe.studies.calibration.evaluations import simulated

    marks = cc.figure(tmp_path / "again.png", _target(), simulated(cc.optimum_run(fits[2]), "ldf_pct"), "t")
    assert [m["model"]["hyperaemia"] for m in marks] == [120.0, 130.0, 140.0, 200.0]
    assert [m["model"]["peak_s"] for m in marks] == [r[0] + 10.0 for r in RELEASES]   # shifted back
    assert [m["model"]["ischaemia"] for m in marks] == [40.0] * 4
    assert [m["median_curve"]["hyperaemia"] for m in marks] == [150.0, 160.0, 170.0, 180.0]
    assert [m["median_curve"]["ischaemia"] for m in marks] == [30.0] * 4
