"""Calibration (``poroframe calibrate CALIBRATION.toml``): fit scenario parameters to a plugin's target curve, resumably, and report what the data determine."""

from __future__ import annotations

import json
import time as _time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from poroframe.core import scenario as sc
from poroframe.errors import ScenarioError, SolveError
from poroframe.run.output import atomic_write
from poroframe.studies.batch import raise_if_interrupted, run_point, status_of, stop_signals_forwarded
from poroframe.studies.calibration import correction
from poroframe.studies.calibration.analysis import DETERMINED, metrics, uncertainty
from poroframe.studies.calibration.evaluations import PENALTY, Evaluations, residuals_of, simulated, weights
from poroframe.studies.calibration.file import Calibration, load
from poroframe.studies.calibration.optimisers import OPTIMISERS, jacobian, least_squares_from
from poroframe.studies.calibration.report import report, write_fitted
from poroframe.studies.ranges import to_values, to_z
from poroframe.studies.target import Target

__all__ = ["DETERMINED", "OPTIMISERS", "PENALTY", "Calibration", "Evaluations", "Target", "execute",
           "jacobian", "least_squares_from", "load", "metrics", "report", "residuals_of", "simulated",
           "target", "to_values", "to_z", "uncertainty", "weights", "write_fitted"]


def target(cal: Calibration) -> Target:
    """The calibration's target curve over its window, built by its target kind."""
    return cal.kind.build(cal.settings, cal.table["start"], min(cal.table["end"], cal.protocol_end), str(cal.source))


def execute(path: Path, out: Path | None = None, registry=None, quiet: bool = False) -> dict:
    """Fit (resuming what is on disk), analyse and report a calibration; return the summary."""
    from poroframe.core.plugin import load_registry

    registry = registry or load_registry()
    cal = load(path, registry)
    tg = target(cal)
    out = Path(out) if out else Path("results") / cal.table["name"]
    out.mkdir(parents=True, exist_ok=True)
    _check_same(out, cal)
    t0 = _time.perf_counter()
    log = None if quiet else (lambda m: print(f"poroframe calibrate: slurm: {m}", flush=True))
    ev = Evaluations(cal, out, tg, registry, log=log)
    before = len(ev.index)
    if not quiet:
        print(f"poroframe calibrate: {cal.table['optimiser']} of {', '.join(cal.names[i] for i in cal.free)} "
              f"against the median of {tg.recordings} recordings ({tg.label}), {len(tg.t)} samples over "
              f"[{tg.t[0]:g}, {tg.t[-1]:g}] s; {len(ev.index)} evaluations on disk", flush=True)
    with stop_signals_forwarded(ev.slurm is None):   # SIGTERM/SIGUSR1: the runs stop, then this (exit 3)
        try:
            z0 = to_z(cal.parameters, [p.nominal for p in cal.parameters])
            if cal.table["corrections"] and cal.table["correct_from"] == "initial":
                best = correction.at(ev, z0)         # no plain fit: corrected from the initial values
                starts = [best]
            else:
                best, starts = OPTIMISERS[cal.table["optimiser"]].run(ev, z0)
            corrections: list[dict] = []
            if cal.table["corrections"]:     # multi-fidelity: fine runs correct the fit
                best, corrections = correction.correct(ev, out, best, registry, log=None if quiet else (
                    lambda m: print(f"poroframe calibrate: {m}", flush=True)))
            r = ev.residuals(best["z"])
            J_all = jacobian(ev, best["z"], list(range(len(cal.parameters))), r)
            compare_dirs = _run_compare(cal, out, registry)
            ev.run_dir(z0)
        finally:
            ev.pool.shutdown(wait=True, cancel_futures=True)
    wall = _time.perf_counter() - t0
    _log_session(out, wall, before, len(ev.index))
    if not any(status_of(out / "evals" / f"{i:05d}") == "completed" for i in ev.index.values()):
        raise SolveError(f"{out}: none of the {len(ev.index)} evaluations completed (see evals/*/run.json); "
                         "nothing fitted, no report written")
    return report(cal, out, tg, ev, best, starts, r, J_all, z0, compare_dirs, wall, registry, corrections)


def _log_session(out: Path, wall: float, before: int, after: int) -> None:
    """Append this invocation's wall time to sessions.csv (summed in the report)."""
    with open(out / "sessions.csv", "a") as f:
        if f.tell() == 0:
            f.write("started_utc,wall_s,evaluations_on_disk_before,evaluations_after\n")
        f.write(f"{_time.strftime('%Y-%m-%dT%H:%M:%SZ', _time.gmtime(_time.time() - wall))},{wall:.1f},"
                f"{before},{after}\n")


def _check_same(out: Path, cal: Calibration) -> None:
    """A calibration directory serves one calibration: its points mean nothing for another. Two
    calibrations are the same when their parameters (keys, bounds, scales), probe and the scenario
    their runs run (the scenario with the set applied) agree; that scenario is compared without its
    [metadata] and [output] (names, plots, fields: what is written, not what is computed) and
    without the parameters' keys, which every evaluation sets. So a base scenario whose defaults of
    those keys change, or which comes to hold what the set imposes, still holds the same
    evaluations."""
    stamp = {"scenario": sc.dumps(sc.read_toml(cal.scenario)), "set": list(cal.sets),
             "parameters": [{"name": p.name, "key": p.key, "minimum": p.minimum, "maximum": p.maximum,
                             "log": p.log} for p in cal.parameters],
             "probe": cal.table["probe"]}
    f = out / "calibration.json"
    if f.exists() and _essential(json.loads(f.read_text())) != _essential(stamp):
        raise ScenarioError(str(out), "", "this directory holds the evaluations of another calibration (scenario, "
                            "set, parameter keys or bounds differ): use another --out")
    if not f.exists():
        atomic_write(f, json.dumps(stamp, indent=1, sort_keys=True) + "\n")


def _essential(stamp: dict) -> dict:
    """A calibration.json stamp as what its evaluations run: the scenario with the set applied, without
    its [metadata], its [output] and the values of the keys every evaluation sets (the parameters')."""
    import tomllib

    raw, _ = sc.apply_overrides(tomllib.loads(stamp["scenario"]), stamp["set"], "calibration.json set")
    raw.pop("metadata", None)
    raw.pop("output", None)
    for p in stamp["parameters"]:
        *tables, last = p["key"].split(".")
        node = raw
        for t in tables:
            node = node.get(t, {}) if isinstance(node, dict) else {}
        if isinstance(node, dict):
            node.pop(last, None)
    return {k: v for k, v in stamp.items() if k != "set"} | {"scenario": raw}   # a dict: key order is no difference


def _run_compare(cal: Calibration, out: Path, registry) -> list[Path]:
    """Run the ``compare`` scenarios in the calibration's configuration (its ``set``)."""
    jobs = cal.table["jobs"]
    dirs = [out / "compare" / c.stem for c in cal.compare]
    with ThreadPoolExecutor(max(jobs, 1)) as pool:
        statuses = list(pool.map(lambda c, d: run_point(c, list(cal.sets), d, in_process=jobs == 0,
                                                        ranks=cal.table["ranks"], registry=registry),
                                 cal.compare, dirs))
    raise_if_interrupted(statuses, f"a compare run in {out / 'compare'}", "run the calibration again to go on")
    return dirs
