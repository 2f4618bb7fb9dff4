"""Wall-time estimates of the space–time runs and the budget's decisions (pure).

Runs go cheapest first: estimated remaining wall time = steps left × s/step, the s/step measured on
the nearest smaller rung already in the results and scaled by the cells ratio^COST_EXPONENT
(DEFAULT_S_PER_STEP on the default mesh before anything is measured), plus a set-up estimate. With a
budget, a run whose estimate does not fit what is left of it is not started (with ``--partial``: the
last one is started anyway, to be stopped and resumed).
"""

from __future__ import annotations

import csv
import math
import tomllib
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from .runs import ROOT, Run, SHIPPED, fixed_point, scheme_parts
from .store import done_until, recorded_stats

ADAPTIVE_STEPS = (257, 0.05)   # accepted steps at tolerance 0.05 over the full protocol (the refined mesh's
                               # Set1 reference, benchmarks/results/solver_protocol.md); steps ∝ TOL^(-1/3)
DEFAULT_CELLS = 1733           # the draft's generated mesh (delaunay, level 0)
DEFAULT_S_PER_STEP = 0.3       # s per step on it over the full protocol, 1 rank (the phalanx scenarios'
                               # [checkpoint] note: 100 steps ≈ 30 s; prior, replaced by measurements)
COST_EXPONENT = 1.1            # s/step ∝ cells^this between rungs: 0.3 s/step at 1,733 cells and 9 s/step
                               # on the refined mesh (35,481 cells; the same note) give 1.13
SETUP_S, SETUP_RATE = 5.0, 5000.0   # set-up estimate: 5 s + 1 s per 5,000 cells
RANK_SPEEDUP = 1.6             # 2 ranks against 1, when only 1-rank runs are measured
FALLBACK_CELLS = {"coarse": 17127, "refined": 35481, SHIPPED: DEFAULT_CELLS}


def ladder_cells(path: Path = ROOT / "benchmarks" / "results" / "mesh_ladder.csv") -> dict[str, int]:
    """Cells of each rung from the mesh ladder table (hxt levels, published meshes)."""
    cells = dict(FALLBACK_CELLS)
    cells.update({f"L{k}": round(1605 * 2.0 ** k) for k in range(-3, 11)})
    if path.exists():
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                if row["mesh"] == "generated" and row["algorithm"] == "hxt":
                    cells[f"L{int(row['level'])}"] = int(row["cells"])
                elif row["mesh"] == "generated, rim" and row["algorithm"] == "hxt":
                    cells[f"R{int(row['level'])}"] = int(row["cells"])
                elif row["mesh"].startswith("published"):
                    cells["coarse" if "coarse" in row["mesh"] else "refined"] = int(row["cells"])
    return cells


def s_per_step(rung: str, ranks: int, measured: Mapping[tuple[str, int], float],
               cells: Mapping[str, int]) -> float:
    """Estimated wall seconds per step: the measured value of (rung, ranks) if any; else that of the
    measured rung (same ranks, else 1 rank / RANK_SPEEDUP) closest below in cells (else closest
    above), scaled by the cells ratio^COST_EXPONENT; else DEFAULT_S_PER_STEP scaled from the default
    mesh."""
    if (rung, ranks) in measured:
        return measured[rung, ranks]
    speed = {g: v for (g, r), v in measured.items() if r == ranks}
    if not speed:
        speed = {g: v / (RANK_SPEEDUP if ranks > 1 else 1.0) for (g, r), v in measured.items() if r == 1}
    n = cells.get(rung, DEFAULT_CELLS)
    if not speed:
        base_cells, base = DEFAULT_CELLS, DEFAULT_S_PER_STEP / (RANK_SPEEDUP if ranks > 1 else 1.0)
    else:
        below = [g for g in speed if cells.get(g, DEFAULT_CELLS) <= n]
        pool = below or list(speed)
        g = max(pool, key=lambda g: cells.get(g, DEFAULT_CELLS)) if below else \
            min(pool, key=lambda g: cells.get(g, DEFAULT_CELLS))
        base_cells, base = cells.get(g, DEFAULT_CELLS), speed[g]
    return base * (n / base_cells) ** COST_EXPONENT


def setup_s(cells: int) -> float:
    """Estimated set-up of a run [s] (meshing, JIT-cached forms, first assembly): SETUP_S + cells/SETUP_RATE."""
    return SETUP_S + cells / SETUP_RATE


def steps_of(dt: float, end: float, done_until: float = 0.0, scheme: str = "") -> int:
    """Steps left from ``done_until`` to ``end`` [s]: fixed Δt, or (``bdf2@TOL``) ADAPTIVE_STEPS scaled
    by TOL^(-1/3) and by the share of the protocol left."""
    tol = scheme_parts(scheme)[1] if scheme else None
    if tol is None:
        return max(0, math.ceil((end - done_until) / dt - 1e-9))
    n, at = ADAPTIVE_STEPS
    return max(0, math.ceil(n * (at / tol) ** (1 / 3) * (end - done_until) / end - 1e-9))


def measured_speeds(stats: Iterable[Mapping]) -> dict[tuple[str, int], float]:
    """Median s/step of each (rung, ranks) over the completed runs' statistics records."""
    by: dict[tuple[str, int], list[float]] = {}
    for s in stats:
        if s.get("status") == "completed" and s.get("steps"):
            loop = s.get("loop_s") or s["wall_time_s"]          # the time loop only, without the set-up
            by.setdefault((s["rung"], int(s.get("ranks", 1))), []).append(loop / s["steps"])
    return {k: float(np.median(v)) for k, v in by.items()}


def order_by_cost(runs: Sequence[Run], estimate: Mapping[Run, float]) -> list[Run]:
    return sorted(runs, key=lambda r: (estimate[r], r.set, r.name))


def budget_decision(estimate_s: float, remaining_s: float, partial: bool) -> str:
    """``run`` (fits), ``partial`` (start it, stopped at the budget's end) or ``stop``."""
    if estimate_s <= remaining_s:
        return "run"
    if partial and remaining_s > 0:
        return "partial"
    return "stop"


def estimates(runs: Sequence[Run], args) -> dict[Run, float]:
    stats = recorded_stats(Path(args.results))
    cells = ladder_cells()
    end = scenario_end(args.set or [])
    return {r: steps_of(r.dt, end, done_until(r, Path(args.work)), r.scheme)
            * s_per_step(r.rung, r.ranks, speeds_for(stats, r), cells) + setup_s(cells.get(r.rung, DEFAULT_CELLS))
            for r in runs}


def speeds_for(stats: Sequence[Mapping], run: Run) -> dict[tuple[str, int], float]:
    """``measured_speeds`` for estimating ``run``: of the completed runs of its set with its geometry
    (fixed point or lagged) where there are any of a (rung, ranks), else of all. A step's cost depends
    on both: on the refined mesh, 2 ranks, 3.2–4.0 s a step lagged and 6.2–9.0 s with the fixed point,
    Set3 the dearest; the median over all of them put Set3's fixed-step Δt = 1 s run at 1.48 h, and
    it took 2.1 h."""
    fp = fixed_point(run.scheme)[1]
    like = [s for s in stats if s.get("set") == run.set and fixed_point(str(s.get("scheme", "")))[1] == fp]
    return {**measured_speeds(stats), **measured_speeds(like)}


def scenario_end(extra: Sequence[str]) -> float:
    for s in extra:
        if s.replace(" ", "").startswith("time.end="):
            return float(s.split("=", 1)[1])
    return float(tomllib.loads((ROOT / "scenarios" / "phalanx_set1.toml").read_text())["time"]["end"])


def affordable(runs: Sequence[Run], refs: set[Run], est: Mapping[Run, float], max_hours: float) -> list[Run]:
    """The runs estimated at most ``max_hours`` (0: all) and the references (always)."""
    return [r for r in runs if not max_hours or r in refs or est[r] <= max_hours * 3600]
