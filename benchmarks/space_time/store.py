"""The space–time runs' files: work directories, segments, committed probes and statistics.

Each run has its own directory ``WORK/set<n>/<name>`` (``--work``, default /tmp/poroframe-space-time;
fields and checkpoints, never committed). A completed run's small outputs are copied at once to
``RESULTS/set<n>/<name>.csv`` (time, ldf_pct, ldf_z_pct, ldf) and ``.json`` (status, mesh, statistics
summed over its segments: wall time = run.json's ``wall_time_before_s + wall_time_s`` — the work up to
the last checkpoint plus the last segment —, peak memory = the maximum over segments, summed over
ranks). RESULTS defaults to benchmarks/results/space_time. A run that has not completed but was
interrupted leaves its probes so far in ``RESULTS/set<n>/<name>.partial.csv``. A failed run is recorded
as failed (its .json, no .csv).
"""

from __future__ import annotations

import csv
import json
import math
import tomllib
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from poroframe.checkpoint_format import Found, newest_good
from .runs import ROOT, Run

RESULTS = ROOT / "benchmarks" / "results" / "space_time"
WORK = Path("/tmp/poroframe-space-time")
QUANTITIES = ("ldf_pct", "ldf_z_pct", "ldf")


def read_probes(path: Path, quantities: Sequence[str] = ("time", *QUANTITIES)) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    head = rows[0]
    cols = [head.index(q) for q in quantities if q in head]
    data = np.array([[float(r[i]) if r[i] else math.nan for i in cols] for r in rows[1:]]).reshape(-1, len(cols))
    return {head[i]: data[:, j] for j, i in enumerate(cols)}


def run_dir(work: Path, run: Run) -> Path:
    return work / run.folder / run.name


def result_paths(results: Path, run: Run) -> tuple[Path, Path]:
    base = results / run.folder
    return base / f"{run.name}.csv", base / f"{run.name}.json"      # not with_suffix: "L0_0.5_bdf2"


def partial_path(results: Path, run: Run) -> Path:
    """Where an interrupted run's probes so far are kept (replaced by ``.csv`` once it completes)."""
    return results / run.folder / f"{run.name}.partial.csv"


def write_probes(path: Path, p: Mapping[str, np.ndarray]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(list(p))
        w.writerows([[f"{v:.10g}" for v in row] for row in zip(*p.values())])


def keep_partial(run: Run, work: Path, results: Path) -> float | None:
    """Copy an interrupted run's probes up to its last output to ``partial_path``; the time reached."""
    src = run_dir(work, run) / "probes.csv"
    if not src.exists():
        return None
    p = read_probes(src)
    if not len(p.get("time", ())):
        return None
    write_probes(partial_path(results, run), p)
    return float(p["time"][-1])


def read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def state_of(run: Run, work: Path, results: Path) -> str:
    """``done`` (in RESULTS), ``failed`` (recorded so), ``collect`` (completed in WORK, not copied),
    ``resume`` (a good checkpoint, not completed), ``damaged`` (checkpoints, none of them good:
    left for a person to look at), ``new``."""
    recorded = read_json(result_paths(results, run)[1])
    if recorded is not None:
        return "done" if recorded.get("status") == "completed" else "failed"
    d = run_dir(work, run)
    info = read_json(d / "run.json") or {}
    if info.get("status") == "completed":
        return "collect"
    found = newest_good(d)
    if found is None:
        return "new"
    return "damaged" if isinstance(found, tuple) else "resume"


def done_until(run: Run, work: Path) -> float:
    """Simulated time [s] the checkpoint a resume of the run would take reached (0: none)."""
    found = newest_good(run_dir(work, run))
    return float(found.manifest["time"]) if isinstance(found, Found) else 0.0


def segment_log(d: Path) -> list[dict]:
    return (read_json(d / "driver.json") or {}).get("segments", [])


def append_segment(d: Path, info: Mapping, wall_s: float, rc: int) -> None:
    stats = info.get("statistics", {})
    segs = segment_log(d) + [{"rc": rc, "status": info.get("status"), "driver_wall_s": round(wall_s, 3),
                              "wall_time_s": stats.get("wall_time_s"),
                              "peak_memory_mb": stats.get("peak_memory_mb")}]
    (d / "driver.json").write_text(json.dumps({"segments": segs}, indent=1))


def segment_totals(info: Mapping, segments: Sequence[Mapping]) -> dict:
    """A run's totals over its segments (its run.json, the driver's segment log): wall time =
    run.json's ``wall_time_before_s + wall_time_s`` (the work up to the last checkpoint plus the
    last segment), the wall time all segments spent, their number, and the peak memory (the
    maximum over segments, summed over ranks)."""
    s = info.get("statistics", {})
    peaks = [g["peak_memory_mb"] for g in segments if g.get("peak_memory_mb")] + [s.get("peak_memory_mb") or 0]
    return {"wall_time_s": round((s.get("wall_time_before_s") or 0.0) + (s.get("wall_time_s") or 0.0), 3),
            "wall_time_spent_s": round(sum(g.get("wall_time_s") or 0.0 for g in segments), 3),
            "segments": max(len(segments), len(info.get("segments", []))),
            "peak_memory_mb": max(peaks)}


def summary(run: Run, info: Mapping, segments: Sequence[Mapping], is_reference: bool,
            loop_s: float | None = None) -> dict:
    """The committed statistics record of a run (from its run.json and the driver's segment log;
    ``loop_s``: the time loop's wall time, steps.csv's last ``wall_s``)."""
    s = info.get("statistics", {})
    return {"set": run.set, "rung": run.rung, "dt": run.dt, "scheme": run.scheme, "ranks": run.ranks,
            "name": run.name, "is_reference": is_reference, "status": info.get("status"),
            "solver_preset": info.get("solver_preset"),
            "message": (info.get("message") or "")[:300], "cells": info.get("cells"),
            "vertices": info.get("vertices"), "dofs": info.get("dofs"), "mesh": info.get("mesh"),
            **segment_totals(info, segments),
            "steps": s.get("steps"), "rejected_steps": s.get("rejected_steps"),
            "newton_iterations": s.get("newton_iterations"), "linear_iterations": s.get("linear_iterations"),
            "factorisations": s.get("factorisations"), "loop_s": loop_s, "host": info.get("host"),
            "versions": info.get("versions"), "finished": info.get("finished")}


def collect(run: Run, work: Path, results: Path, is_reference: bool) -> dict:
    """Copy a finished run's probes (time and QUANTITIES) and statistics to RESULTS."""
    d = run_dir(work, run)
    info = read_json(d / "run.json") or {"status": "failed", "message": "no run.json"}
    csv_path, json_path = result_paths(results, run)
    json_path.parent.mkdir(parents=True, exist_ok=True)
    record = summary(run, info, segment_log(d), is_reference, loop_seconds(d / "steps.csv"))
    record["solver"] = solver_settings(d / "scenario.toml")
    if record["status"] == "completed":
        write_probes(csv_path, read_probes(d / "probes.csv"))
        partial_path(results, run).unlink(missing_ok=True)
    json_path.write_text(json.dumps(record, indent=1, default=str) + "\n")
    return record


def solver_settings(path: Path) -> dict:
    """The ``[solver]`` table of a run's scenario.toml (the scenario's keys and the overrides; a key
    not there had its default, :func:`newton_rtol`): its Newton tolerances and preset decide its
    cost; {} when the file is missing."""
    try:
        return dict(tomllib.loads(path.read_text()).get("solver", {}))
    except (OSError, tomllib.TOMLDecodeError):
        return {}


def newton_rtol(record: Mapping) -> float:
    """The Newton rtol a recorded run ran with: its ``solver`` entry's, else the scenario default."""
    from poroframe.core.scenario import SOLVER

    default = next(p.default for p in SOLVER if p.name == "rtol")
    return float((record.get("solver") or {}).get("rtol", default))


def geometry_label(record: Mapping) -> str:
    """How a recorded run updated its geometry: "fixed point (N)" when its ``solver`` entry has
    geometry_iterations = N > 0, else "lagged" (the published scheme; the scenario default so far)."""
    n = int((record.get("solver") or {}).get("geometry_iterations", 0))
    return f"fixed point ({n})" if n > 0 else "lagged"


def loop_seconds(path: Path) -> float | None:
    """The time loop's wall time over all segments: the last ``wall_s`` of steps.csv."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        return round(float(rows[-1][rows[0].index("wall_s")]), 3) if len(rows) > 1 else None
    except (OSError, ValueError, IndexError):
        return None


def recorded_stats(results: Path) -> list[dict]:
    return [j for j in (read_json(p) for p in sorted(results.glob("set*/*.json"))) if j]


def load_results(results: Path) -> tuple[list[dict], dict[tuple[int, str], dict[str, np.ndarray]]]:
    """The statistics records and the probes by (set, name); a run made only on several ranks also
    under its 1-rank name (the probes do not depend on the rank count beyond round-off), so that it
    can serve as a reference."""
    stats = recorded_stats(results)
    probes = {}
    for s in sorted(stats, key=lambda s: -s.get("ranks", 1)):      # the 1-rank run wins
        p = results / f"set{s['set']}" / f"{s['name']}.csv"
        if s.get("status") == "completed" and p.exists():
            probes[s["set"], s["name"]] = probes[s["set"], one_rank_name(s)] = read_probes(p)
    return stats, probes


def partial_references(results: Path, refs: Mapping[int, Run], probes: Mapping) -> dict[int, float]:
    """The references not completed but with probes so far (``.partial.csv``, under any rank count),
    added to ``probes`` under the reference's name; {set: the time reached [s]}."""
    reached = {}
    for s, ref in refs.items():
        if (s, ref.name) in probes:
            continue
        found = sorted((results / ref.folder).glob(f"{ref.name}*.partial.csv"))
        if found:
            p = read_probes(found[0])
            probes[s, ref.name] = p
            reached[s] = float(p["time"][-1])
    return reached


def one_rank_name(s: Mapping) -> str:
    return Run(s["set"], s["rung"], s["dt"], s["scheme"]).name


def without_ranks(name: str) -> str:
    """A run's file name without its ``_r<ranks>`` suffix: its 1-rank name."""
    base, _, ranks = name.rpartition("_r")
    return base if base and ranks.isdigit() else name


NEWTON_CHECK = "_newton_1e-9"        # the suffix of a run repeated with Newton solved tighter than its name says
# the suffix of a run repeated at its own Newton tolerances with the increment test (solver.increment_rtol)
INCREMENT_CHECK = "_increment_1e-3"
NEWTON_KEYS = ("rtol", "stol", "increment_rtol")      # the Newton options a check's lines name


def newton_checks(checks: Path, suffix: str = NEWTON_CHECK) -> dict[tuple[int, str], tuple[dict[str, np.ndarray], dict]]:
    """The runs repeated with Newton solved otherwise than their names say (``suffix``: NEWTON_CHECK,
    to 1e-9, ``space_time_checks/set<n>_<name>_newton_1e-9.csv`` and its ``.json``, written by hand
    from a ``run --set solver.rtol=1e-9 --set solver.stol=1e-9``; INCREMENT_CHECK, with
    ``--set solver.increment_rtol=1e-3``): {(set, the run's 1-rank name): (its probes, its recorded
    Newton options other than 0)}. They are kept apart from the ladder's runs, whose names mean the
    reference's options."""
    found = {}
    for path in sorted(Path(checks).glob(f"set*_*{suffix}.csv")):
        _add_check(found, path, path.name[:-len(suffix + ".csv")], {})
    return found


CAPPED_CHECK = INCREMENT_CHECK + "_dt_max_"   # + the cap [s]: an increment check with [time] dt_max set


def capped_checks(checks: Path) -> dict[tuple[int, str], tuple[dict[str, np.ndarray], dict]]:
    """The increment checks repeated with the steps capped (``set<n>_<name>_increment_1e-3_dt_max_<s>.csv``,
    from a ``run --set solver.increment_rtol=1e-3 --set time.dt_max=<s>``), as ``newton_checks`` gives them,
    the cap [s] added to the options as ``dt_max``. One cap per run name: the last in name order."""
    found = {}
    for path in sorted(Path(checks).glob(f"set*_*{CAPPED_CHECK}*.csv")):
        stem, _, cap = path.name[:-len(".csv")].rpartition(CAPPED_CHECK)
        try:
            dt_max = float(cap)
        except ValueError:
            continue
        _add_check(found, path, stem, {"dt_max": dt_max})
    return found


def _add_check(found: dict, path: Path, stem: str, extra: dict) -> None:
    """Add the check run ``path``, whose name without its suffix is ``stem`` (``set<n>_<run name>``), to
    ``found`` as (set, 1-rank name) → (probes, its recorded Newton options other than 0, and ``extra``);
    a stem that names no set is skipped."""
    head, _, name = stem.partition("_")
    if not head[3:].isdigit() or not name:
        return
    record = read_json(path.with_suffix(".json")) or {}
    solver = {k: v for k, v in record.get("solver", {}).items() if k in NEWTON_KEYS and v}
    found[int(head[3:]), without_ranks(name)] = (read_probes(path), {**solver, **extra})


def partial_runs(results: Path, refs: Mapping[int, Run]) -> dict[tuple[int, str], dict]:
    """The probes so far of the interrupted runs other than the references (``.partial.csv``), by
    (set, the run's 1-rank name): kept apart from the completed runs' probes, which every table uses."""
    found = {}
    for path in sorted(Path(results).glob("set*/*.partial.csv")):
        if not path.parent.name[3:].isdigit():      # not a set's folder
            continue
        set_, name = int(path.parent.name[3:]), without_ranks(path.name[:-len(".partial.csv")])
        ref = refs.get(set_)
        if ref is None or Run(set_, ref.rung, ref.dt, ref.scheme).name != name:
            found[set_, name] = read_probes(path)
    return found
