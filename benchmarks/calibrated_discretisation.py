"""The calibrated model (the main job's) on its discretisations: how far each is from the finest
and what its fit to the 44 LDF recordings becomes there (issue 18); resumable across sessions.

    bin/fenicsx python3 -m benchmarks.calibrated_discretisation run [--configs fit draft ... defaults]
        [--work DIR] [--budget-minutes M]
    bin/fenicsx python3 -m benchmarks.calibrated_discretisation report [--results DIR] [--out FILE]

Why. ``scenarios/phalanx_calibrated.toml`` (the model of the main job, oxygen_phalanx.toml) held the
values that ``scenarios/calibrations/phalanx_all_tone_stage2.toml`` fitted on its reduced
configuration (the generated mesh at half resolution, backward Euler at Δt = 1 s, the geometry
lagged), and the main job ran it on the draft discretisation (``discretisations/phalanx_draft.toml``).
For the study's Set2 mechanics the draft is 7.3 %-points RMS from the converged reference; moving the
main job to a finer discretisation is only right if the fit still holds there. This benchmark runs
that model as fitted — the calibrated model's phases with the stage-2 fit's values, read from its
archived ``fit.json`` (``FITTED``), whatever phalanx_calibrated.toml ships now — on each
discretisation (``CONFIGS``), each configuration's overrides applied to the draft's, and reports,
per configuration:

- the fit's own metric against the median of the 44 recordings (the calibration's target and
  window: RMSE in %-points and the fraction of the time inside the interquartile band), so the
  ``fit`` row reproduces the fit's archived RMSE (a check that this is the fitted model);
- ``ldf_pct`` and ``pO2_mean_ldf`` against the finest configuration run (``defaults``: the study's
  refined mesh with the shipped phalanx steps, 0.19 %-points RMS from the 237k-cell reference for
  Set2's mechanics, docs/accuracy.md), RMS and max over the full protocol;
- cells, ranks, steps, wall time and peak memory.

The discretisation of ``quick`` and ``defaults`` is read from the shipped scenarios
(``phalanx_set2_quick.toml``, ``phalanx_set2.toml``): their ``[geometry]``, ``[time]`` and
``[solver]`` keys (and ``[checkpoint]``'s) that differ from the calibrated model's are passed as ``--set``.
Two configurations split the draft-to-quick change into its parts: ``draft_steps`` (the draft's
mesh, the defaults' steps and geometry fixed point) and ``quick_mesh`` (the quick mesh, the draft's
steps), so that a refit can be run where the error is bought cheapest. Fields and plots
are off (``OUTPUT_OFF``). Each run is a ``poroframe run`` subprocess in ``WORK/<config>``
(default /tmp/poroframe-calibrated-discretisation); an interrupted one (a good checkpoint, no
completed run.json) continues with ``poroframe run --resume``; at the end of ``--budget-minutes`` the
running one is stopped after its step, checkpointed (SIGUSR1, as benchmarks/space_time/execute.py), and
the driver exits 3. A completed run's probes (``KEPT``) and statistics are copied to
``RESULTS/<config>.csv`` and ``.json`` (default benchmarks/results/calibrated_discretisation/); the
report reads those only and writes ``calibrated_discretisation.md`` beside them.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from benchmarks.space_time.execute import Stopper, on_ranks, resume_command, watched
from benchmarks.space_time.metrics import errors_against
from benchmarks.space_time.store import (append_segment, read_json, read_probes, segment_log, segment_totals,
                                         write_probes)
from poroframe.checkpoint_format import Found, newest_good
from poroframe.core import scenario as sc

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "phalanx_calibrated.toml"       # the model's phases; values and discretisation below
CALIBRATION = ROOT / "scenarios" / "calibrations" / "phalanx_all_tone_stage2.toml"
FITTED = ROOT / "benchmarks" / "results" / "archive" / "calibration_tone_stage2" / "fit.json"   # its values
DRAFT = ROOT / "scenarios" / "discretisations" / "phalanx_draft.toml"   # every configuration's base
RESULTS = ROOT / "benchmarks" / "results" / "calibrated_discretisation"
WORK = Path("/tmp/poroframe-calibrated-discretisation")
FIT_RMSE = 12.4                  # %-points: the stage-2 fit's RMSE against the median (its fit.json)
OUTPUT_OFF = ("output.every=0", "output.plot=false", "output.fields=[]")
DISCRETISATION_TABLES = ("geometry", "time", "solver", "checkpoint")   # checkpoint: how often a long run can resume
STEP_TABLES = ("time", "solver", "checkpoint")
KEPT = ("time", "ldf_pct", "pO2_mean_ldf", "tone_signal_ldf", "hypoxic_volume")
FINEST = "defaults"
PATH_KEYS = ("geometry.mesh_file",)
LEVELS = tuple(f"{what} {k}" for k in range(1, 5) for what in ("ischaemia", "hyperaemia"))   # the ldf target's


@dataclass(frozen=True)
class Config:
    """One discretisation of the calibrated model.

    Attributes:
        name: its name (the run's folder and result files).
        what: one line for the report.
        source: the shipped scenario (scenarios/) whose discretisation it takes, or "" for the
            calibration's reduced configuration (``fit``) or the model's own (``draft``).
        ranks: MPI ranks.
        tables: the tables of ``source`` taken (the mesh alone: ``("geometry",)``; the steps alone:
            ``STEP_TABLES``).
    """

    name: str
    what: str
    source: str
    ranks: int
    tables: tuple[str, ...] = DISCRETISATION_TABLES


CONFIGS = (
    Config("fit", "the fit's reduced configuration: generated mesh at half resolution, BE, Δt = 1 s, geometry lagged", "", 1),
    Config("draft", "the main job's until issue 18: the draft (generated 1,733 cells, BE, Δt = 1 s, geometry lagged)", "", 1),
    Config("draft_steps", "the draft's mesh with the defaults' steps (probe control 0.05, fixed point)",
           "phalanx_set2.toml", 1, STEP_TABLES),
    Config("quick_mesh", "the quick mesh (R3, 9,488 cells) with the draft's steps (BE, Δt = 1 s, geometry lagged)",
           "phalanx_set2_quick.toml", 2, ("geometry",)),
    Config("quick", "the quick phalanx discretisation (phalanx_set2_quick.toml: R3, 9,488 cells, probe control 0.05, fixed point)",
           "phalanx_set2_quick.toml", 2),
    Config("defaults", "the phalanx sets' default (phalanx_set2.toml: the refined mesh, 35,481 cells, probe control 0.05, fixed point)",
           "phalanx_set2.toml", 2),
)
BY_NAME = {c.name: c for c in CONFIGS}


# ---------------------------------------------------------------- overrides (pure)

def discretisation_overrides(model: Mapping, source: Mapping, folder: Path,
                             tables: Sequence[str] = DISCRETISATION_TABLES) -> list[str]:
    """``--set`` overrides that give ``model`` (a resolved scenario) the discretisation of ``source``
    (a resolved scenario of ``folder``): each key of ``tables`` whose value in ``source`` differs from
    the model's. A key the source leaves out keeps the model's value. A file path (``PATH_KEYS``) is
    made absolute from ``folder``: a ``--set`` path is read from the current folder."""
    out = []
    for table in tables:
        mine, theirs = model.get(table, {}), source.get(table, {})
        for key in sorted(theirs):
            value = theirs[key]
            if f"{table}.{key}" in PATH_KEYS and value and not Path(value).is_absolute():
                value = str((folder / value).resolve())
            if mine.get(key) != theirs[key]:
                out.append(f"{table}.{key}={sc.toml_value(value)}")
    return out


def fit_overrides() -> list[str]:
    """The calibration's own ``set`` list: its reduced configuration."""
    return list(sc.read_toml(CALIBRATION)["calibration"]["set"])


def fitted_overrides() -> list[str]:
    """The stage-2 fit's values (``FITTED``) at its parameters' keys, every digit."""
    from poroframe.studies.calibration import load
    from poroframe.studies.overrides import override

    values = {p["parameter"]: p["value"] for p in json.loads(FITTED.read_text())["parameters"]}
    return [override(p.key, values[p.name]) for p in load(CALIBRATION).parameters]


def model_overrides() -> list[str]:
    """The benchmark's model on the draft: the stage-2 values, then the draft's discretisation
    (``DRAFT``'s keys that differ from the calibrated model's)."""
    values = fitted_overrides()
    valued, _ = sc.apply_overrides(sc.read_toml(SCENARIO), values)
    return values + discretisation_overrides(valued, sc.read_toml(DRAFT), DRAFT.parent)


def model(base: Sequence[str] | None = None) -> dict:
    """The resolved scenario of the ``draft`` configuration (``base``: model_overrides(), if already
    at hand), outputs aside: what the others change."""
    raw, _ = sc.apply_overrides(sc.read_toml(SCENARIO), model_overrides() if base is None else base)
    return raw


def overrides_of(config: Config) -> list[str]:
    """The ``--set`` list of a configuration's run of the stage-2 fit's model."""
    base = model_overrides()
    if config.name == "fit":
        return base + fit_overrides()
    extra = [] if not config.source else discretisation_overrides(
        model(base), sc.read_toml(ROOT / "scenarios" / config.source), ROOT / "scenarios", config.tables)
    return [*base, *extra, *OUTPUT_OFF]


# ---------------------------------------------------------------- running

def state_of(config: Config, work: Path, results: Path) -> str:
    """``done`` (in RESULTS), ``failed`` (recorded so), ``collect`` (completed in WORK),
    ``resume`` (a good checkpoint), ``new``."""
    recorded = read_json(results / f"{config.name}.json")
    if recorded is not None:
        return "done" if recorded.get("status") == "completed" else "failed"
    d = work / config.name
    if (read_json(d / "run.json") or {}).get("status") == "completed":
        return "collect"
    return "resume" if isinstance(newest_good(d), Found) else "new"


def command(config: Config, d: Path, resume: bool) -> list[str]:
    if resume:
        return resume_command(d, config.ranks, [])
    cmd = [sys.executable, "-m", "poroframe.cli", "run", str(SCENARIO), "--quiet", "--overwrite", "--out", str(d)]
    for s in overrides_of(config):
        cmd += ["--set", s]
    return on_ranks(cmd, config.ranks)


def execute(config: Config, work: Path, resume: bool, deadline: float, stopper: Stopper, grace_s: float) -> int:
    """One segment of a configuration's run, stopped (checkpointed) at ``deadline``; exit status."""
    d = work / config.name
    work.mkdir(parents=True, exist_ok=True)
    cmd = command(config, d, resume)
    t0 = _time.monotonic()
    rc = watched(cmd, work / f"{config.name}.driver.log", deadline, stopper, grace_s)
    if d.exists():
        append_segment(d, read_json(d / "run.json") or {}, _time.monotonic() - t0, rc)
    return rc


def collect(config: Config, work: Path, results: Path) -> dict:
    """Copy a finished run's probes (``KEPT``) and statistics to RESULTS."""
    d = work / config.name
    info = read_json(d / "run.json") or {"status": "failed", "message": "no run.json"}
    s = info.get("statistics", {})
    record = {"config": config.name, "what": config.what, "ranks": config.ranks, "overrides": overrides_of(config),
              "status": info.get("status"), "message": (info.get("message") or "")[:300],
              "cells": info.get("cells"), "dofs": info.get("dofs"), "mesh": info.get("mesh"),
              "steps": s.get("steps"), "rejected_steps": s.get("rejected_steps"),
              "newton_iterations": s.get("newton_iterations"),
              **segment_totals(info, segment_log(d)),
              "host": info.get("host"), "finished": info.get("finished"), "versions": info.get("versions")}
    results.mkdir(parents=True, exist_ok=True)
    if record["status"] == "completed":
        write_probes(results / f"{config.name}.csv", read_probes(d / "probes.csv", KEPT))
    (results / f"{config.name}.json").write_text(json.dumps(record, indent=1, default=str) + "\n")
    return record


def cmd_run(args) -> int:
    work, results = Path(args.work), Path(args.results)
    deadline = _time.monotonic() + (args.budget_minutes * 60.0 if args.budget_minutes else math.inf)
    left = []
    with Stopper() as stopper:
        for config in (BY_NAME[n] for n in args.configs):
            state = state_of(config, work, results)
            if state in ("done", "failed"):
                print(f"{config.name}: {state}", flush=True)
                continue
            stopping = lambda: stopper.requested or _time.monotonic() >= deadline
            if state != "collect":
                if stopping():
                    left.append(config.name)
                    continue
                print(f"{config.name}: {'resumed' if state == 'resume' else 'started'} on {config.ranks} rank(s)", flush=True)
                execute(config, work, state == "resume", deadline, stopper, args.grace_s)
                if stopping() and state_of(config, work, results) == "resume":
                    left.append(config.name)           # stopped, checkpointed: the next session resumes it
                    continue
            record = collect(config, work, results)
            print(f"{config.name}: {record['status']}, {record['wall_time_s']:.0f} s, {record['cells']} cells", flush=True)
    if left:
        print(f"left to run: {', '.join(left)}", flush=True)
    return 3 if left else 0


# ---------------------------------------------------------------- report

def fit_metrics(probes: Mapping[str, np.ndarray]) -> dict:
    """The calibration's metrics of a run's ldf_pct against its target (RMSE, time inside the IQR)."""
    from poroframe.studies.calibration import load, metrics, target, weights

    cal = load(CALIBRATION)
    tg = target(cal)
    shift = float(sc.read_toml(SCENARIO)["time"].get("stabilisation", 0.0))
    t, y = np.asarray(probes["time"]) - shift, np.asarray(probes["ldf_pct"])
    ok = np.isfinite(y)
    m = metrics(t[ok], y[ok], tg, weights(cal, tg), cal.kind)
    levels = {name: m[f"{name.replace(' ', '_')}_pct"] for name in LEVELS}
    target_levels = {name: tg.levels[f"{name} of the median curve"] for name in LEVELS}
    return {"rmse": m["rmse_pct_points"], "in_iqr": m["fraction_in_iqr"], "recordings": tg.recordings,
            "levels": levels, "target_levels": target_levels}


def reference_of(probes: Mapping) -> str | None:
    """The configuration the others are compared with: ``FINEST``, or until it has run the finest
    one that has (the last of ``CONFIGS``)."""
    done = [c.name for c in CONFIGS if c.name in probes]
    return FINEST if FINEST in done else (done[-1] if done else None)


def rows_of(results: Path) -> list[dict]:
    """One row per configuration with results: its record, its fit metrics and its errors against
    the reference (:func:`reference_of`)."""
    probes = {c.name: read_probes(results / f"{c.name}.csv", KEPT) for c in CONFIGS if (results / f"{c.name}.csv").exists()}
    reference = reference_of(probes)
    finest = probes.get(reference)
    rows = []
    for c in CONFIGS:
        record = read_json(results / f"{c.name}.json")
        if record is None:
            continue
        row = dict(record, reference=reference)
        if c.name in probes:
            row |= fit_metrics(probes[c.name])
            for q in ("ldf_pct", "pO2_mean_ldf"):
                rms, mx, _ = errors_against(finest, probes[c.name], q) if finest is not None else (math.nan, math.nan, 0)
                row[f"{q}_rms"], row[f"{q}_max"] = rms, mx
        rows.append(row)
    return rows


def _f(v, fmt: str) -> str:
    return "" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def _error(row: Mapping, quantity: str, unit: str) -> str:
    """``RMS (max) unit`` of a row's error in ``quantity``; empty without a finest run."""
    rms, mx = row.get(f"{quantity}_rms"), row.get(f"{quantity}_max")
    if row.get("config") == row.get("reference"):
        return "the reference"
    return "" if not _f(rms, "{}") else f"{rms:.2f} ({mx:.2f}) {unit}"


def report_md(rows: Sequence[Mapping]) -> str:
    ref = rows[0]["reference"] if rows else None
    lines = ["# The calibrated model on its discretisations", "",
             "Generated by `bin/fenicsx python3 -m benchmarks.calibrated_discretisation report` from the runs in",
             "`benchmarks/results/calibrated_discretisation/` (how they were run: the module's docstring).",
             "The calibrated model with the stage-2 fit's values (`phalanx_all_tone_stage2`, what "
             f"`scenarios/phalanx_calibrated.toml` shipped until issue 18; its archived RMSE against the median: {FIT_RMSE} %-points),",
             "full protocol. Fit: against the median of the recordings over the calibration's window. Errors:",
             f"against `{ref}`{'' if ref == FINEST else f' (the finest run so far; {FINEST} is to come)'}, RMS (max) over "
             "t = 5–855 s. Wall times: this project's 2-core machine.", "",
             "| config | discretisation | cells | ranks | steps | wall | peak memory | fit RMSE | inside IQR "
             "| ldf_pct RMS (max) | pO2_mean_ldf RMS (max) |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---|---|"]
    for r in rows:
        if r.get("status") != "completed":
            lines.append(f"| {r['config']} | {r['what']} | | {r['ranks']} | | | | | | failed: {r.get('message', '')[:80]} | |")
            continue
        lines.append(
            f"| {r['config']} | {r['what']} | {r['cells']:,} | {r['ranks']} | {r['steps']} | {r['wall_time_s']:,.0f} s "
            f"| {r['peak_memory_mb']:,.0f} MB | {_f(r.get('rmse'), '{:.2f}')} | {_f(r.get('in_iqr'), '{:.0%}')} "
            f"| {_error(r, 'ldf_pct', '%-points')} | {_error(r, 'pO2_mean_ldf', 'mmHg')} |")
    done = [r for r in rows if "levels" in r]
    if done:
        lines += ["", "Each cycle's ischaemia plateau and hyperaemia peak of ldf_pct [%] (the target kind's levels),",
                  "and the same levels of the median curve the fit is against:", "",
                  "| config | " + " | ".join(LEVELS) + " |", "|---|" + "---:|" * len(LEVELS)]
        lines += [f"| {r['config']} | " + " | ".join(f"{r['levels'][n]:.1f}" for n in LEVELS) + " |" for r in done]
        lines.append("| the median curve | " + " | ".join(f"{done[0]['target_levels'][n]:.1f}" for n in LEVELS) + " |")
    missing = [c.name for c in CONFIGS if c.name not in {r["config"] for r in rows}]
    if missing:
        lines += ["", f"Not run yet: {', '.join(missing)}."]
    return "\n".join(lines) + "\n"


def cmd_report(args) -> dict:
    rows = rows_of(Path(args.results))
    out = Path(args.out) if args.out else Path(args.results) / "calibrated_discretisation.md"
    out.write_text(report_md(rows))
    print(out.read_text(), end="")
    return {"rows": rows}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run the configurations (resumable)")
    run.add_argument("--configs", nargs="+", choices=list(BY_NAME), default=list(BY_NAME))
    run.add_argument("--work", default=str(WORK))
    run.add_argument("--results", default=str(RESULTS))
    run.add_argument("--budget-minutes", type=float, default=0.0, help="stop (checkpointed) after this long; 0: no limit")
    run.add_argument("--grace-s", type=float, default=330.0, help="kill a stopped run that has not exited after this long")
    rep = sub.add_parser("report", help="the table of the results")
    rep.add_argument("--results", default=str(RESULTS))
    rep.add_argument("--out")
    args = parser.parse_args(argv)
    return cmd_run(args) if args.command == "run" else cmd_report(args)


if __name__ == "__main__":
    out = main()
    sys.exit(out if isinstance(out, int) else 0)
