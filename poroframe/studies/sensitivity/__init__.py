"""Sensitivity studies (``poroframe sensitivity STUDY.toml``): run a design's samples, resumably, and analyse them into indices."""

from __future__ import annotations

import json
import shlex
import sys
import time as _time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Sequence

import numpy as np

from poroframe.errors import RunStopped, ScenarioError, SolveError
from poroframe.studies import overrides, scheduler
from poroframe.studies.batch import message_of, run_point, status_of, stop_signals_forwarded, wall_of
from poroframe.studies.ranges import design_thetas
from poroframe.studies.rows import write_rows
from poroframe.studies.sensitivity.methods import METHODS, salib_problem, study_fit
from poroframe.studies.sensitivity.outputs import plot, write_design, write_runs
from poroframe.studies.sensitivity.quantity import base_curve, probe_curve, quantity
from poroframe.studies.sensitivity.study import Study, base_values, load

__all__ = ["METHODS", "Study", "analyse", "base_values", "design", "execute", "load", "probe_curve",
           "quantity", "run_sample", "salib_problem", "study_fit"]


def design(study: Study, base: Sequence[float]) -> tuple[np.ndarray, list[str]]:
    """(sample values, one row per run; a label per row). Row 0 is the base point."""
    rows, labels = study.method.design(study, base)
    return np.array([np.asarray(base, dtype=float), *rows]), ["base", *labels]


def _run_dir(out: Path, index: int) -> Path:
    return out / "runs" / f"{index:05d}"


def run_sample(study: Study, index: int, values: Sequence[float], out: Path, registry=None) -> str:
    """Run sample ``index`` into ``out/runs/NNNNN`` unless it already ended; its final status."""
    return run_point(study.scenario, overrides.at_point(study.sets, study.parameters, values), _run_dir(out, index),
                     in_process=study.table["jobs"] == 0 and registry is not None,
                     ranks=study.table["ranks"], registry=registry)


def _run_missing(study: Study, out: Path, X, indices, registry, quiet: bool, slurm=None) -> bool:
    """Run the samples ``indices`` that have not ended: here, the base run first, then ``jobs`` at
    a time; with ``slurm`` (SlurmOptions), as one job array (poroframe.studies.scheduler). Whether
    one was stopped by a signal (SIGTERM/SIGUSR1 to this process are passed on to the runs, and
    none starts after them)."""
    todo = [i for i in indices if status_of(_run_dir(out, i)) not in ("completed", "failed")]
    if not quiet:
        at_once = f"one Slurm array, {slurm.throttle or 'all'} at a time" if slurm else \
            f"{max(study.table['jobs'], 1)} at a time"
        print(f"poroframe sensitivity: {study.table['method']}, {len(X)} runs, {len(X) - len(todo)} done, "
              f"{len(todo)} to run ({at_once})", flush=True)
    if slurm is not None:
        log = None if quiet else (lambda m: print(f"poroframe sensitivity: slurm: {m}", flush=True))
        scheduler.run_points(out, "runs", study.scenario, _points(study, X, todo), slurm, log=log)
        return False
    with stop_signals_forwarded():
        if 0 in todo:                    # the base run first: mean_ratio needs it
            if run_sample(study, 0, X[0], out, registry) == "interrupted":
                return True
            todo.remove(0)
        if study.table["jobs"] == 0 or len(todo) == 1:   # one sample (--only)
            return any(run_sample(study, i, X[i], out, registry) == "interrupted" for i in todo)
        with ThreadPoolExecutor(study.table["jobs"]) as pool:
            return "interrupted" in list(pool.map(lambda i: run_sample(study, i, X[i], out), todo))


def _points(study: Study, X, indices) -> list[scheduler.Point]:
    return [scheduler.Point(i, tuple(overrides.at_point(study.sets, study.parameters, X[i]))) for i in indices]


def _submit(study: Study, out: Path, X) -> dict | None:
    """Submit the samples not ended as one array and the analysis as a job after it (``wait =
    false``): the job ids; None if every sample has ended (analyse now)."""
    analysis = (f"{shlex.quote(sys.executable)} -m poroframe.cli sensitivity {shlex.quote(str(study.source.resolve()))}"
                f" --out {shlex.quote(str(Path(out).resolve()))} --analyse-only")
    jobs = scheduler.submit_points(out, "runs", study.scenario, _points(study, X, range(len(X))),
                                   study.scheduler.slurm, analysis)
    if jobs is None:
        return None
    return {"method": study.table["method"], "runs": len(X), "submitted": jobs[0], "analysis_job": jobs[1]}


def execute(path: Path, out: Path | None = None, only: int | None = None, analyse_only: bool = False,
            registry=None, quiet: bool = False) -> dict:
    """Run (what is not done yet) and analyse a study; return the summary."""
    from poroframe.core.plugin import load_registry

    study = load(path)
    registry = registry or load_registry()
    out = Path(out) if out else Path("results") / study.table["name"]
    base = base_values(study, registry)
    X, labels = design(study, base)
    if only is not None and not 0 <= only < len(X):
        raise ScenarioError("--only", "", f"sample index {only} not in 0..{len(X) - 1} (the study has "
                            f"{len(X)} runs)")
    if analyse_only and not any(status_of(_run_dir(out, i)) == "completed" for i in range(len(X))):
        raise ScenarioError("--analyse-only", "", f"no completed run in {out / 'runs'} to analyse: run the "
                            "study first (without --analyse-only)")
    write_design(out / "samples.csv", study.names, X, labels)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    t0 = _time.perf_counter()
    if not analyse_only and only is None and study.scheduler.slurm and not study.scheduler.wait:
        submitted = _submit(study, out, X)
        if submitted is not None:
            return submitted
    if not analyse_only:
        stopped = _run_missing(study, out, X, [only] if only is not None else range(len(X)), registry, quiet,
                               slurm=study.scheduler.slurm if only is None else None)  # --only: an element itself
        if stopped and only is None:     # --only reports its sample's status instead
            raise RunStopped(f"stopped by a signal: the samples in {out / 'runs'} not completed start again "
                             "when the study is run again")
    if only is not None:
        return {"sample": only, "status": status_of(_run_dir(out, only))}
    return analyse(study, out, X, labels, base, _time.perf_counter() - t0)


def analyse(study: Study, out: Path, X, labels, base, wall: float) -> dict:
    """Indices of the completed runs; write runs.csv, indices.csv, second_order.csv, summary.json
    and the plots. None completed: runs.csv only, and a SolveError (exit 1)."""
    statuses = [status_of(_run_dir(out, i)) or "missing" for i in range(len(X))]
    if "completed" not in statuses:
        write_runs(out / "runs.csv", study.names, study.quantity, X, labels, np.full(len(X), np.nan), statuses)
        raise _all_failed(out, len(X))
    base_run = base_curve(study, _run_dir(out, 0))
    Y = np.array([quantity(study, _run_dir(out, i), base_run) for i in range(len(X))])
    write_runs(out / "runs.csv", study.names, study.quantity, X, labels, Y, statuses)
    summary = {"method": study.table["method"], "runs": len(X),
               "failed_or_missing": [i for i, s in enumerate(statuses) if s != "completed"],
               "wall_s": round(wall, 1), "run_wall_s": round(sum(wall_of(_run_dir(out, i)) for i in range(len(X))), 1),
               "quantity": study.quantity, "base": dict(zip(study.names, base))}
    found = study.method.analyse(study, X, labels, Y, base, str(out))
    rows, second = found.rows, found.second
    summary.update(found.extra)
    if study.table["surrogate_degree"] > 0:
        summary["surrogate"] = _surrogate(study, X, Y, rows, second)
    write_rows(out / "indices.csv", rows)
    write_rows(out / "second_order.csv", second)
    summary["indices"] = rows
    summary["second_order"] = second
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float) + "\n")
    try:
        plot(out, rows, second, f"{study.table['name']}: {study.table['method']}, quantity {study.quantity}")
    except Exception as e:  # a plot must not hide the numbers
        print(f"poroframe sensitivity: plot failed: {e}", file=sys.stderr)
    return summary


def _all_failed(out: Path, runs: int) -> SolveError:
    """The error of a study none of whose runs completed, with the first failure's last line."""
    messages = (message_of(_run_dir(out, i)).strip() for i in range(runs))
    first = next((m.splitlines()[-1][:300] for m in messages if m), "")
    return SolveError(f"{out}: none of the {runs} runs completed (see runs.csv; no indices written)"
                      + (f"; the first failure: {first}" if first else ""))


def _surrogate(study: Study, X, Y, rows: list[dict], second: list[dict]) -> dict:
    """PCE indices from every completed run (poroframe.studies.surrogate), added to ``rows`` and
    ``second`` as S1_pce, ST_pce, S2_pce (with _conf)."""
    from poroframe.studies import surrogate

    lo, hi = np.array(salib_problem(study)["bounds"]).T
    ok = np.isfinite(Y)
    x = design_thetas(study.parameters, X)[ok]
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
