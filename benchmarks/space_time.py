"""Space–time convergence of the phalanx (issue 18): a mesh ladder × Δt × time scheme for the three
parameter sets over the full protocol, against a converged reference; resumable across sessions.

    bin/fenicsx python3 -m benchmarks.space_time plan   [SELECTION]      # the runs, their state, estimates
    bin/fenicsx python3 -m benchmarks.space_time run    [SELECTION] [--budget-minutes M] [--partial]
    bin/fenicsx python3 -m benchmarks.space_time report [--results DIR] [--out DIR]

SELECTION: ``--sets 1 2 3 --levels 0 1 ... shipped coarse refined --dt 4 2 1 --schemes
backward_euler bdf2 bdf2@0.05 --ranks 1 2``: filters of the default ladder (``LADDER`` and the
reference's checks, ``ladder``; each filter left out: any), or with ``--grid`` the cross product of
the dimensions given (default: all levels, Δt 4…0.25 s, both fixed-step schemes, 1 rank);
``--only-reference``, ``--without-reference``, ``--max-hours H`` (leave out the runs estimated above
H hours, the references excepted).

The plan. A run is one set (``scenarios/phalanx_set{n}_draft.toml``, ``BASE_SCENARIO``: the set on
the draft discretisation, with every setting a run's name stands for given by the run's overrides)
on one mesh rung — ``L<k>``: the
generated mesh with ``geometry.refinement = k`` and ``algorithm = "hxt"`` (sizes / 2^(k/3), about 2^k
× 1,605 cells; benchmarks/results/mesh_ladder.md), ``shipped``: the draft's generated mesh
(1,733 cells, what the phalanx scenarios shipped with until issue 18 moved them to ``SHIPPED_RUN``),
``coarse``/``refined``: the published meshes of
data/meshes — with a fixed Δt and a scheme (``time.scheme``), or with probe-controlled steps
(scheme ``bdf2@TOL``: BDF2 whose step is chosen by the ldf_pct probe's error estimate at tolerance TOL
%-points, the step control of issue 17; ``bdf2@TOL,FTOL``: the fields' relative estimate held to FTOL
too, ``time.error_tolerance``), on R ranks. A scheme ending in ``+fp`` (``bdf2@0.05+fp``)
solves each step's geometry with the step (``solver.geometry_iterations = 5``) instead of lagging it
at the step's start as the published scheme does (``geometry_iterations = 0``, set explicitly for
every other scheme); the report's ``geometry`` column reads it from each run's recorded ``[solver]``.
The reference of each set is level 8 (236,803 cells) under probe control at 0.05 %-points, Set3's
with the geometry fixed point (``REF_SCHEMES``: its lagged steps stalled on fine meshes), and the
reference's checks in its scheme (``--ref-level``, ``--ref-dt``, ``--ref-scheme``; on the
largest of ``--ranks``; it is the ladder's own run when that is in the ladder, not a second one). Its
convergence check is the run with half its resolution in space and time: 3 levels coarser (2× the
element sizes) and 2× every Δt — for a controlled run the tolerance × 8, BDF2's local error growing as
Δt³. With the runs 1 and 2 levels coarser at tolerances × 2 and × 4 (``coarser``: space and time
refined together), the report gives the observed order of the differences and the Richardson
projection of the reference's own error. Its time error is measured apart on a cheap rung: the
rung at the reference's tolerance and at / 8 and / 64, and the fixed-step time ladder
(``time_ladder``: every step halved exactly, which probe control does not do where its cap and
restarts set the steps). On big meshes pass the Newton tolerance of a big mesh (docs/solvers.md), e.g. the reference:
``run --only-reference --sets 1 --ranks 2 --set solver.rtol=1e-7 --set solver.stol=1e-7``.
Every run also records the LDF integral itself (probe ``ldf``, added by ``--set``).

Running. Each run has its own directory ``WORK/set<n>/<name>`` (``--work``, default
/tmp/poroframe-space-time), a ``poroframe run`` subprocess with a checkpoint every
``--checkpoint-steps`` steps; a run found there interrupted (a checkpoint and no completed run.json)
continues with ``poroframe run --resume``. Runs go cheapest first (estimated remaining wall time:
steps left × s/step, the s/step measured on the nearest smaller rung already in the results and
scaled by the cells ratio^COST_EXPONENT; DEFAULT_S_PER_STEP on the default mesh before anything is
measured). With ``--budget-minutes``: a run whose estimate does not fit what is left of the budget is
not started (``--partial``: started anyway, the last one), and when the budget ends the running run
gets SIGUSR1 (poroframe.run.signals: stop after this step, checkpoint; exit status 3; mpirun forwards
it to every rank), so that the next session resumes it. SIGINT/SIGTERM to this driver do the same, and
so does the driver's death by any signal (the child's parent-death signal, Linux); a run that does not
exit within ``--grace-s`` after the signal is killed (its process group) and resumes from its last
scheduled checkpoint. The driver exits 3 while selected runs are left, 0 when none are. A completed run's small outputs are
copied at once to ``RESULTS/set<n>/<name>.csv`` (time, ldf_pct, ldf_z_pct) and ``.json`` (status,
mesh, statistics summed over its segments: wall time = run.json's ``wall_time_before_s +
wall_time_s`` — the work up to the last checkpoint plus the last segment —, peak memory = the
maximum over segments, summed over ranks). RESULTS defaults to benchmarks/results/space_time; the work
directory (fields, checkpoints) is never committed. A failed run is recorded as failed (its .json, no
.csv) and not retried without ``--retry-failed``.

The report reads RESULTS only and writes ``OUT/space_time.md``, ``space_time.csv`` and
``space_time_set<n>.png`` (error against wall time, the published configuration — refined mesh,
Δt = 1 s, backward Euler — marked). Errors: each run's ldf_pct linearly interpolated (np.interp) onto
the reference's output times t ≥ 5 s (the end of the stabilisation, where ldf_pct = 100 by
definition) to the end; RMSE = sqrt(mean e²) and max |e| [%-points]. A reference that has not
completed but was interrupted leaves its probes so far in ``RESULTS/set<n>/<name>.partial.csv``; the
report then measures against it over its span and says so (and chooses no defaults). The
reference's convergence: against its half-resolution run, and split — in space, the rungs 1–3
levels coarser at its tolerance (observed order, Richardson projection); in time, a cheap rung at its
tolerance and at 1/8 of it (the steps halved). The study's mesh-convergence metric (Lavigne et al.
§2.6): RMSE_study = (1/N)·sqrt(Σ e²) over the first 150 s of the experiment (t ∈ [5, 155] s here: the
protocol is shifted by the 5 s stabilisation), sampled every second as the study's outputs were (N =
151), each rung at Δt = 1 s backward Euler (the study's time discretisation) against the finest rung
at the same Δt and scheme, and each rung at the reference's probe-controlled steps against the
reference; the paper's 5.5 %, 2.2 %, 0.5 % for its 25k, 44k (locally refined) and 125k meshes are
shown next to the rungs taken as theirs (``coarse``, ``refined``, L7).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import signal
import subprocess
import sys
import time as _time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from poroframe.checkpoint_format import Found, newest_good

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "space_time"
WORK = Path("/tmp/poroframe-space-time")
SETS = (1, 2, 3)
LEVELS = tuple(range(9))
PUBLISHED = {"coarse": "phalanx_coarse.msh", "refined": "phalanx_refined.msh"}
SHIPPED = "shipped"            # the draft's mesh (generated, delaunay, 1,733 cells): the default until issue 18
NAMED_RUNGS = (SHIPPED, *PUBLISHED)
DTS = (4.0, 2.0, 1.0, 0.5, 0.25)
SCHEMES = ("backward_euler", "bdf2")
# an adaptive scheme "bdf2@TOL": BDF2 whose steps are controlled by the ldf_pct probe's error estimate at
# tolerance TOL [%-points] (the controller of issue 17), started (and restarted where a load starts) at the
# run's Δt, up to ADAPTIVE_DT_MAX × Δt: every step length the controller uses scales with Δt, so that a run at
# Δt/2 and TOL/8 has every step halved (10 s for every run at Δt = 1 s, as before)
ADAPTIVE = "@"
# "bdf2@TOL,FTOL": both estimates held, the probe's at TOL and the fields' relative one at FTOL
# (time.error_tolerance): where the probe is quiet the fields behind it may still move (docs/solvers.md)
FIELDS = ","
ADAPTIVE_DT_MAX = 10.0
ADAPTIVE_STEPS = (257, 0.05)   # accepted steps at tolerance 0.05 over the full protocol (the refined mesh's
                               # Set1 reference, benchmarks/results/solver_protocol.md); steps ∝ TOL^(-1/3)
# a scheme "…+fp": the step's geometry (updated motion) solved with the step by a fixed point of at most
# FIXED_POINT_ITERATIONS re-solves (solver.geometry_iterations), instead of lagged at the step's start as
# the published scheme does (benchmarks/results/geometry_fixed_point/README.md)
FIXED_POINT, FIXED_POINT_ITERATIONS = "+fp", 5
SPACE_STEPS = (4, 3, 2, 1)      # the coarser rungs (levels below the reference) the space split uses
HALF_TOLERANCE = 8.0           # the local error of BDF2 grows as Δt³: every Δt doubled = TOL × 8
# The time ladder: fixed-step BDF2 on TIME_LADDER_RUNG in the reference's scheme and geometry at these Δt
# [s], every step halved exactly (``time_ladder``). Probe control at tolerance / 8 halves the steps only
# where nothing else sets them: the cap ADAPTIVE_DT_MAX × Δt, the restarts at Δt where a load starts and
# the growth limit after them scale with Δt, not with the tolerance. On Set3's L3, 0.05 → 0.00625 →
# 0.00078125 changed ldf_pct by 0.125 and then 0.136 RMS over t < 350 s (findings, fifteenth try).
# Its runs solve Newton to rtol = stol = 1e-9 (TIME_LADDER_SOLVER, after every --set): at 1e-7 the error
# of stopping each step's solve adds up over the steps, 0.025, 0.046 and 0.13 %-points RMS at Δt = 1, 0.5
# and 0.25 s on Set3's L3, and the Δt = 0.5 → 0.25 s change does not shrink after 560 s (findings, fifteenth try).
# A second, finer ladder on the refined mesh (the defaults'), for the sets whose time error is not L3's
# (Set3: what holding the fields' estimate changes differs by 0.39 RMS between L3 and the refined mesh,
# findings, seventeenth try). Two runs give no order of their own: it extrapolates with L3's.
TIME_LADDERS = {"L3": (1.0, 0.5, 0.25), "refined": (1.0, 0.5)}      # rung → its Δt [s], coarsest first
TIME_LADDER_RUNG = "L3"                 # the ladder whose three runs give the observed order
TIME_LADDER_DTS = TIME_LADDERS[TIME_LADDER_RUNG]
FINE_TIME_LADDER_SETS = (3,)            # the sets whose ladder has the refined rung's too
TIME_LADDER_SOLVER = ("solver.rtol=1e-9", "solver.stol=1e-9")
SCHEME_ORDER = {"backward_euler": 1, "bdf2": 2}
ORDER_SLACK = 0.5       # an observed order within this of the scheme's: the asymptotic range, extrapolated;
# below it, none; above it, with the scheme's order (conservative; Set1's ladder: p = 2.82)
# The reference: level 8 (236,803 cells) under probe control at 0.05 %-points. A fixed Δt = 0.25 s
# (3,420 steps) would take about a day per set on these 2 cores; the controlled run about 260 steps.
REF_LEVEL, REF_DT, REF_SCHEME = 8, 1.0, "bdf2@0.05"
# Set3's reference with the geometry fixed point: with the lagged geometry its steps stalled on the fine
# meshes after the load's first rise (benchmarks/results/set3_stall/README.md); Sets 1 and 2 ran lagged
REF_SCHEMES = {3: REF_SCHEME + FIXED_POINT}
REF_RANKS = 2                  # the default ladder's reference (and its checks) on 2 ranks
BASE_SCENARIO = "phalanx_set{n}_draft.toml"   # every run's base (scenarios/): the draft discretisation
# What the shipped phalanx scenarios run since issue 18 (scenarios/phalanx_set{n}.toml): the refined mesh
# with the fixed point, probe-controlled at 0.05 %-points, and the Newton options of a big mesh
# (tests/test_space_time_driver.py checks that the scenarios and this run are the same configuration)
SHIPPED_RUN = ("refined", 1.0, "bdf2@0.05+fp", 2)
SHIPPED_SOLVER = ("solver.rtol=1e-7", "solver.stol=1e-7", "solver.refactor_dt_ratio=5.0")
QUICK_RUN = ("R3", 1.0, "bdf2@0.05+fp", 2)      # scenarios/phalanx_set{n}_quick.toml
PUBLISHED_RUN = ("refined", 1.0, "backward_euler")      # the study's configuration
STUDY_RUNGS = {"coarse": 5.5, "refined": 2.2, "L7": 0.5}  # the paper's RMSE [%] of its 25k, 44k, 125k
T_STABILISATION = 5.0          # s: ldf_pct is relative to its value here
STUDY_WINDOW = (5.0, 155.0)    # s: the study's "first 150 s of the experiment"
STUDY_SPACING = 1.0            # s: its outputs (Δt = 1 s), where its metric sums
TARGET_RMSE = 1.0              # %-points: the defaults' criterion
QUANTITIES = ("ldf_pct", "ldf_z_pct", "ldf")
# the LDF integral itself (∫_LDF |ε_b(v_b − v_s)| dV [m⁴/s]): a run whose steps miss t = 5 s reports
# ldf_pct relative to its first output after it; this probe lets the report renormalise at 5 s
LDF_PROBE = 'probes.ldf={quantity="q_b_norm", region="LDF", reduce="integral"}'
DEFAULT_CELLS = 1733           # the draft's generated mesh (delaunay, level 0)
DEFAULT_S_PER_STEP = 0.3       # s per step on it over the full protocol, 1 rank (the phalanx scenarios'
                               # [checkpoint] note: 100 steps ≈ 30 s; prior, replaced by measurements)
COST_EXPONENT = 1.1            # s/step ∝ cells^this between rungs: 0.3 s/step at 1,733 cells and 9 s/step
                               # on the refined mesh (35,481 cells; the same note) give 1.13
SETUP_S, SETUP_RATE = 5.0, 5000.0   # set-up estimate: 5 s + 1 s per 5,000 cells
RANK_SPEEDUP = 1.6             # 2 ranks against 1, when only 1-rank runs are measured
FALLBACK_CELLS = {"coarse": 17127, "refined": 35481, SHIPPED: DEFAULT_CELLS}
RIM_EDGE_M = 0.25e-3           # m: the R<k> rungs' size_edge before the refinement's scaling (= size_probe / 2,
                               # the rim ladder of benchmarks/results/mesh_ladder.md)
RESUMABLE_TABLES = ("solver", "checkpoint")   # the tables `poroframe run --resume --set` accepts
STOP_SIGNAL = signal.SIGUSR1   # forwarded by mpirun; poroframe stops after the step, checkpointed


# ---------------------------------------------------------------- the plan (pure)

@dataclass(frozen=True)
class Run:
    """One run of the ladder: set, mesh rung (``L<k>``, ``coarse``, ``refined``), Δt [s], scheme, ranks."""

    set: int
    rung: str
    dt: float
    scheme: str
    ranks: int = 1

    @property
    def name(self) -> str:
        return f"{self.rung}_{self.dt:g}_{self.scheme}" + (f"_r{self.ranks}" if self.ranks > 1 else "")

    @property
    def folder(self) -> str:
        return f"set{self.set}"


def rung_name(level: int | str) -> str:
    """``3`` → ``L3``, ``-3`` → ``L-3``, ``R3`` (the rim-refined family) as it is;
    ``coarse``/``refined`` as they are."""
    s = str(level)
    if s in NAMED_RUNGS:
        return s
    family = "R" if s.startswith("R") else "L"
    if s[:1] in "LR":
        s = s[1:]
    try:
        return f"{family}{int(s)}"
    except ValueError:
        raise SystemExit(f"space_time: rung {level!r}: allowed: an integer refinement level "
                         f"(-3..10), optionally L<k> or R<k> (the probe's rim refined), or one of "
                         f"{', '.join(NAMED_RUNGS)}") from None


def rung_level(rung: str) -> int | None:
    return int(rung[1:]) if rung[:1] in ("L", "R") else None


def rung_overrides(rung: str) -> list[str]:
    """The ``--set`` options of a rung: ``R<k>`` is ``L<k>`` with the probe's rim at half the probe's
    element size (``size_edge``, scaled with the other sizes by the refinement)."""
    if rung == SHIPPED:
        return []
    if rung in PUBLISHED:
        return [f'geometry.mesh_file="{ROOT / "data" / "meshes" / PUBLISHED[rung]}"']
    sets = [f"geometry.refinement={rung_level(rung)}", 'geometry.algorithm="hxt"']
    return sets + ([f"geometry.size_edge={RIM_EDGE_M:g}"] if rung.startswith("R") else [])


def fixed_point(scheme: str) -> tuple[str, bool]:
    """``"bdf2@0.05+fp"`` → ("bdf2@0.05", True): the scheme without the geometry suffix, and whether the
    step's geometry is solved with it (FIXED_POINT) rather than lagged (the published scheme)."""
    if scheme.endswith(FIXED_POINT):
        return scheme[:-len(FIXED_POINT)], True
    return scheme, False


def with_tolerance(scheme: str, tol: float) -> str:
    """The probe-controlled scheme like ``scheme`` (its time scheme, its geometry) at tolerance ``tol``.
    A fields' tolerance moves with it as the steps do: the probe's local error grows as Δt³ under BDF2,
    the fields' relative estimate as Δt², so it is scaled by (tol / the old tol)^(2/3)."""
    base, old = scheme_parts(scheme)
    ftol = field_tolerance(scheme)
    fields = "" if ftol is None or old is None else f"{FIELDS}{ftol * (tol / old) ** (2 / 3):.3g}"
    return f"{base}{ADAPTIVE}{tol:g}{fields}" + (FIXED_POINT if fixed_point(scheme)[1] else "")


def with_fields(scheme: str, ftol: float) -> str:
    """``scheme`` (probe-controlled) with the fields' estimate held at ``ftol`` too."""
    base, tol = scheme_parts(scheme)
    return f"{base}{ADAPTIVE}{tol:g}{FIELDS}{ftol:g}" + (FIXED_POINT if fixed_point(scheme)[1] else "")


def fixed_steps(scheme: str) -> str:
    """``"bdf2@0.05+fp"`` → ``"bdf2+fp"``: the time scheme and geometry of ``scheme`` at fixed steps."""
    return scheme_parts(scheme)[0] + (FIXED_POINT if fixed_point(scheme)[1] else "")


def time_ladder(ref: Run, rung: str = TIME_LADDER_RUNG) -> list[Run]:
    """The fixed-step runs of ``ref``'s time ladder on ``rung``, coarsest first: the rung at each of its
    TIME_LADDERS Δt in ``ref``'s scheme and geometry without probe control, on ``ref``'s ranks."""
    return [Run(ref.set, rung, d, fixed_steps(ref.scheme), ref.ranks) for d in TIME_LADDERS[rung]]


def time_ladder_rungs(set_: int) -> tuple[str, ...]:
    """The rungs with a fixed-step time ladder in ``set_``'s plan, coarsest first."""
    return (TIME_LADDER_RUNG, *(g for g in TIME_LADDERS if g != TIME_LADDER_RUNG and set_ in FINE_TIME_LADDER_SETS))


def extra_overrides(run: Run, extra: Sequence[str]) -> list[str]:
    """The user's ``--set`` overrides of ``run``, then what its family fixes (TIME_LADDER_SOLVER for a
    time-ladder run: it wins over a --set Newton tolerance)."""
    in_ladder = run.rung in TIME_LADDERS and run in time_ladder(run, run.rung)
    return [*extra, *(TIME_LADDER_SOLVER if in_ladder else ())]


def _tolerances(scheme: str) -> tuple[str, float | None, float | None]:
    """``"bdf2@0.05,5e-3+fp"`` → ("bdf2", 0.05, 0.005): the time scheme, the probe's tolerance and the
    fields' (None where not given); a name that is none of these is a SystemExit saying what is allowed."""
    base, sep, tols = fixed_point(scheme)[0].partition(ADAPTIVE)
    tol, fsep, ftol = tols.partition(FIELDS)
    if base not in SCHEMES or (sep and not tol) or (fsep and not ftol):
        raise SystemExit(f"space_time: scheme {scheme!r}: allowed: {', '.join(SCHEMES)}, each optionally "
                         f"with {ADAPTIVE}TOL (probe tolerance in %-points, e.g. bdf2{ADAPTIVE}0.05), then "
                         f"optionally {FIELDS}FTOL (the fields' relative tolerance too, e.g. "
                         f"bdf2{ADAPTIVE}0.05{FIELDS}5e-3) and then {FIXED_POINT} (the geometry fixed point, "
                         f"e.g. bdf2{ADAPTIVE}0.05{FIXED_POINT})")

    def positive(text: str, after: str) -> float | None:
        if not text:
            return None
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not value > 0:
            raise SystemExit(f"space_time: scheme {scheme!r}: the tolerance after {after!r} must be a "
                             "positive number")
        return value

    return base, positive(tol, ADAPTIVE), positive(ftol, FIELDS)


def scheme_parts(scheme: str) -> tuple[str, float | None]:
    """``"bdf2"`` → ("bdf2", None); ``"bdf2@0.05"`` → ("bdf2", 0.05): the time scheme and the probe
    tolerance [%-points] of an adaptive run (a fields' tolerance and a FIXED_POINT suffix allowed, not
    part of either)."""
    return _tolerances(scheme)[:2]


def field_tolerance(scheme: str) -> float | None:
    """``"bdf2@0.05,5e-3"`` → 0.005: the fields' relative tolerance held next to the probe's, or None."""
    return _tolerances(scheme)[2]


def scheme_overrides(scheme: str) -> list[str]:
    """The ``--set`` options of a scheme: fixed Δt, or probe-controlled steps (``bdf2@TOL``); the
    geometry lagged (``solver.geometry_iterations = 0``, the published scheme) or, with FIXED_POINT,
    solved with the step (FIXED_POINT_ITERATIONS), set either way so that a change of the scenario's
    default does not change what a name means."""
    base, tol = scheme_parts(scheme)
    iterations = FIXED_POINT_ITERATIONS if fixed_point(scheme)[1] else 0
    sets = [f'time.scheme="{base}"', f"solver.geometry_iterations={iterations}"]
    if tol is not None:
        sets += ["time.adaptive=true", 'time.predictor="linear"', 'time.error_probe="ldf_pct"',
                 f"time.probe_tolerance={tol:g}"]
    if (ftol := field_tolerance(scheme)) is not None:
        sets.append(f"time.error_tolerance={ftol:g}")
    return sets


def run_overrides(run: Run, checkpoint_steps: int) -> list[str]:
    adaptive = scheme_parts(run.scheme)[1] is not None
    return [*rung_overrides(run.rung), f"time.dt={run.dt:g}", *scheme_overrides(run.scheme),
            *([f"time.dt_max={ADAPTIVE_DT_MAX * run.dt:g}"] if adaptive else []),
            "output.every=0", "output.plot=false", f"checkpoint.every_steps={checkpoint_steps}",
            "checkpoint.keep=1", LDF_PROBE]


def reference_of(set_: int, ref_level: int | str = REF_LEVEL, ref_dt: float = REF_DT, ranks: int = 1,
                 ref_scheme: str | None = None) -> Run:
    """The reference of a set; its scheme ``ref_scheme``, by default the set's (REF_SCHEMES, else
    REF_SCHEME)."""
    return Run(set_, rung_name(ref_level), float(ref_dt), ref_scheme or REF_SCHEMES.get(set_, REF_SCHEME), ranks)


def half_resolution(run: Run) -> Run:
    """The run with half the resolution in space (3 refinement levels coarser: 2× the element sizes)
    and in time (2× Δt; under probe control the tolerance × HALF_TOLERANCE)."""
    tol = scheme_parts(run.scheme)[1]
    lvl = rung_level(run.rung)
    if tol is None:
        return Run(run.set, f"{run.rung[0]}{lvl - 3}", 2 * run.dt, run.scheme)
    return Run(run.set, f"{run.rung[0]}{lvl - 3}", run.dt, with_tolerance(run.scheme, tol * HALF_TOLERANCE))


def coarser(run: Run, levels: int) -> Run:
    """The probe-controlled run ``levels`` refinement levels coarser in space and as much coarser in
    time: element sizes × 2^(levels/3), so every Δt × 2^(levels/3) and BDF2's tolerance (∝ Δt³) ×
    2^levels. ``coarser(run, 3) == half_resolution(run)``. The sequence L5@0.4, L6@0.2, L7@0.1,
    L8@0.05 refines space and time together, so that its differences give one observed order."""
    tol = scheme_parts(run.scheme)[1]
    lvl = rung_level(run.rung)
    if tol is None or lvl is None:
        raise ValueError(f"coarser: {run.name}: needs a generated rung and a probe-controlled scheme")
    return Run(run.set, f"{run.rung[0]}{lvl - levels}", run.dt, with_tolerance(run.scheme, tol * 2.0 ** levels))


def rung_below(run: Run, levels: int) -> Run:
    """The 1-rank run ``levels`` refinement levels coarser in space only (negative: finer), at the
    same Δt and scheme."""
    return Run(run.set, f"{run.rung[0]}{rung_level(run.rung) - levels}", run.dt, run.scheme)


def observed_order(d_a: float, d_b: float, r_a: float, r_b: float) -> float:
    """The order p with (r_a^p − 1)/(r_b^p − 1) = d_a/d_b: d_a, d_b the differences of two coarser
    runs from a finest one whose sizes are r_a > r_b > 1 times the finest's, if each error is C·h^p
    (Richardson). NaN when no p in (0.05, 8) fits (not in the asymptotic range)."""
    if not (r_a > r_b > 1.0 and d_a > 0.0 and d_b > 0.0):
        return math.nan
    target = d_a / d_b

    def g(p):
        return (r_a ** p - 1.0) / (r_b ** p - 1.0) - target

    lo, hi = 0.05, 8.0          # g increases with p: from ≈ ln r_a/ln r_b to (r_a/r_b)^p
    if g(lo) > 0 or g(hi) < 0:
        return math.nan
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if g(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


def richardson_error(d_a: float, r_a: float, p: float) -> float:
    """The finest run's own error estimated from its difference d_a to a run r_a times coarser, at
    order p: d_a/(r_a^p − 1). Halving its sizes would change it by this × (1 − 2^-p)."""
    return d_a / (r_a ** p - 1.0) if np.isfinite(p) and p > 0 else math.nan


def plan(sets: Iterable[int] = SETS, rungs: Iterable[int | str] = (*LEVELS, *PUBLISHED),
         dts: Iterable[float] = DTS, schemes: Iterable[str] = SCHEMES, ranks: Iterable[int] = (1,),
         ref_level: int | str = REF_LEVEL, ref_dt: float = REF_DT, only_reference: bool = False,
         ref_scheme: str | None = None) -> list[Run]:
    """The ladder and one reference per set (on the largest of ``ranks``), each once, in a stable order."""
    runs = [] if only_reference else [
        Run(s, rung_name(g), float(d), sc, r)
        for s in sets for g in rungs for d in dts for sc in schemes for r in ranks]
    refs = [reference_of(s, ref_level, ref_dt, max(ranks), ref_scheme) for s in sets]
    return list(dict.fromkeys(runs + refs))


@dataclass(frozen=True)
class Family:
    """One block of the default ladder: every rung × Δt × scheme × rank count of it, for each set."""

    rungs: tuple[str, ...]
    dts: tuple[float, ...]
    schemes: tuple[str, ...]
    ranks: tuple[int, ...]
    why: str

    def runs(self, set_: int) -> list[Run]:
        return [Run(set_, g, d, sc, r) for g in self.rungs for d in self.dts for sc in self.schemes for r in self.ranks]


TOLERANCES = (0.4, 0.2, 0.1, 0.05)    # %-points: the probe-controlled family, steps × 2^(1/3) per halving
FIXED_POINT_RUNGS = ("L3", "R3", "L4", "R4", "coarse", "L5", "refined")   # coarsest first
BOTH_FIELDS = 5e-3      # the fields' relative tolerance of the both-estimates family
_GENERATED = tuple(f"L{k}" for k in range(7))
# The default ladder. The full cross product (``--grid``: 11 rungs × 5 Δt × 2 schemes per set) is
# mostly fixed small steps on big meshes (L8 at Δt = 0.25 s: 3,420 steps of about 40 s). The ladder
# keeps probe control on every rung to L5 (and L6 at the reference's tolerance), fixed steps on the
# meshes where they are cheap, the study's own configurations, and the reference's checks
# (``ladder``): 74 runs per set, about 6 h per set on 2 cores (estimate of ``plan``, 2026-12-15); 81 with
# the fixed-point family (2026-12-21; its refined rung 2026-12-22); 86 (Set3: 87) with the time
# ladders and both estimates (2026-12-24); Set3 89 with its refined time ladder.
LADDER = (
    Family((SHIPPED, *_GENERATED[:6], "coarse", "refined"), (1.0,), tuple(f"bdf2@{t:g}" for t in TOLERANCES),
           (2,), "probe-controlled BDF2 (issue 17's step control): the front's main family"),
    Family(("L6",), (1.0,), ("bdf2@0.05",), (2,), "one rung below the reference at its tolerance"),
    Family(FIXED_POINT_RUNGS, (1.0,), (f"bdf2@0.05{FIXED_POINT}",), (2,),
           "the geometry fixed point at the reference's tolerance: the defaults' candidates (Set3's lagged "
           "geometry stalls on fine meshes: benchmarks/results/set3_stall/README.md), the study's "
           "meshes among them (closer to the reference than generated rungs of their size)"),
    Family(("L3", "refined"), (1.0,), (with_fields(f"bdf2@0.05{FIXED_POINT}", BOTH_FIELDS),), (2,),
           f"both estimates held: the probe's at the reference's tolerance and the fields' at {BOTH_FIELDS:g} "
           "(where the probe is quiet the fields behind it still move; docs/solvers.md)"),
    Family((SHIPPED, *_GENERATED[:3]), (4.0, 2.0, 1.0), SCHEMES, (2,),
           "fixed steps: the shipped scheme (backward Euler) and BDF2, on the meshes where they are cheap"),
    Family(("coarse", PUBLISHED_RUN[0]), (PUBLISHED_RUN[1],), (PUBLISHED_RUN[2],), (2,),
           "the study's configurations: its meshes at Δt = 1 s, backward Euler"),
    Family((SHIPPED, *_GENERATED[:4]), (1.0,), ("bdf2@0.05",), (1,), "1 rank against 2"),
    Family((SHIPPED,), (1.0,), ("backward_euler",), (1,), "the shipped configuration as `poroframe run` runs it"),
)
TIME_CHECK_RUNGS = ("L3", "L5")       # run at the reference's tolerance and at 1/HALF_TOLERANCE of it


def ladder(sets: Iterable[int] = SETS, ref: Run | None = None, families: Sequence[Family] = LADDER) -> list[Run]:
    """The default plan: the families of ``LADDER`` for each set, the reference's checks — the runs
    1–3 levels coarser in space and time (``coarser``; 3 levels: its half resolution) and the
    time check (``TIME_CHECK_RUNGS`` at its tolerance and at 1/HALF_TOLERANCE of it), in the
    reference's scheme, and its fixed-step time ladder (``time_ladder``) — and the reference
    itself, each once, in a stable order. The reference:
    ``ref`` for every set (its set replaced), by default each set's own (``reference_of(s,
    ranks=REF_RANKS)``: Set3's with the geometry fixed point)."""
    runs: list[Run] = []
    for s in sets:
        r = reference_of(s, ranks=REF_RANKS) if ref is None else Run(s, ref.rung, ref.dt, ref.scheme, ref.ranks)
        tol = scheme_parts(r.scheme)[1]
        for fam in families:
            runs += fam.runs(s)
        if tol is not None and rung_level(r.rung) is not None:
            runs += [Run(s, c.rung, c.dt, c.scheme, r.ranks) for c in (coarser(r, k) for k in (1, 2, 3))]
            runs += [Run(s, g, r.dt, with_tolerance(r.scheme, t), r.ranks)
                     for g in TIME_CHECK_RUNGS for t in (tol, tol / HALF_TOLERANCE)]
            runs += [x for g in time_ladder_rungs(s) for x in time_ladder(r, g)]
        runs.append(r)
    return list(dict.fromkeys(runs))


def select(runs: Sequence[Run], sets=None, rungs=None, dts=None, schemes=None, ranks=None) -> list[Run]:
    """The runs matching every given filter (None: any)."""
    rn = None if rungs is None else {rung_name(g) for g in rungs}
    return [r for r in runs if (sets is None or r.set in sets) and (rn is None or r.rung in rn)
            and (dts is None or r.dt in {float(d) for d in dts})
            and (schemes is None or r.scheme in schemes) and (ranks is None or r.ranks in ranks)]


# ---------------------------------------------------------------- cost estimates (pure)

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


# ---------------------------------------------------------------- errors (pure)

def errors_against(ref: Mapping[str, np.ndarray], run: Mapping[str, np.ndarray], quantity: str = "ldf_pct",
                   t_from: float = T_STABILISATION, t_to: float = math.inf) -> tuple[float, float, int]:
    """(RMSE, max |e|, N) of ``quantity``: the run linearly interpolated onto the reference's times
    in [t_from, t_to]; NaN when the run does not cover them."""
    t = np.asarray(ref["time"])
    keep = (t >= t_from - 1e-9) & (t <= t_to + 1e-9)
    tk = t[keep]
    rt = np.asarray(run["time"])
    if tk.size == 0 or rt.size == 0 or rt[0] > tk[0] + 1e-9 or rt[-1] < tk[-1] - 1e-9:
        return math.nan, math.nan, 0
    e = np.interp(tk, rt, np.asarray(run[quantity])) - np.asarray(ref[quantity])[keep]
    return float(np.sqrt(np.mean(e ** 2))), float(np.max(np.abs(e))), int(tk.size)


def renormalised(run: Mapping[str, np.ndarray], t_ref: float = T_STABILISATION) -> dict[str, np.ndarray]:
    """The run with ldf_pct = 100·ldf/ldf(t_ref), ldf(t_ref) linearly interpolated in time (the same as
    reported when a step ends at t_ref); times before t_ref dropped."""
    t, ldf = np.asarray(run["time"]), np.asarray(run["ldf"])
    keep = t > t_ref + 1e-9
    return {"time": np.r_[t_ref, t[keep]], "ldf_pct": np.r_[100.0, 100.0 * ldf[keep] / np.interp(t_ref, t, ldf)]}


def study_rmse(ref: Mapping[str, np.ndarray], run: Mapping[str, np.ndarray], quantity: str = "ldf_pct",
               window: tuple[float, float] = STUDY_WINDOW, spacing: float = STUDY_SPACING) -> tuple[float, float, int]:
    """The study's metric (1/N)·sqrt(Σ(LDF − LDF_ref)²) over the window, sampled every ``spacing`` s
    (its Δt = 1 s outputs; both runs linearly interpolated there, so that a run with other steps is
    sampled as the study's were): (metric, plain RMSE = metric·sqrt(N), N); NaN when a run does not
    cover the window."""
    grid = np.arange(window[0], window[1] + 1e-9, spacing)
    rt, ft = np.asarray(run["time"]), np.asarray(ref["time"])
    if grid.size == 0 or min(rt[0], ft[0]) > grid[0] + 1e-9 or min(rt[-1], ft[-1]) < grid[-1] - 1e-9:
        return math.nan, math.nan, 0
    e = np.interp(grid, rt, np.asarray(run[quantity])) - np.interp(grid, ft, np.asarray(ref[quantity]))
    rmse = float(np.sqrt(np.mean(e ** 2)))
    return rmse / math.sqrt(grid.size), rmse, int(grid.size)


def cheapest_within(rows: Sequence[Mapping], sets: Sequence[int] = SETS,
                    target: float = TARGET_RMSE, key: str = "rmse") -> tuple[dict | None, list[str]]:
    """The configuration (rung, dt, scheme; its fastest rank count) with RMSE ≤ target for every set
    and the smallest total wall time over the sets; and the configurations that lack a set's result.
    ``key``: the rows' error to hold, "rmse" (against the reference) or "rmse_time_corrected"."""
    by: dict[tuple, dict[int, Mapping]] = {}
    for r in rows:
        if r.get("is_reference"):
            continue
        per = by.setdefault((r["rung"], r["dt"], r["scheme"]), {})
        if r["set"] not in per or r["wall_time_s"] < per[r["set"]]["wall_time_s"]:
            per[r["set"]] = r
    best, missing = None, []
    for config, per in sorted(by.items()):
        if any(s not in per or not np.isfinite(per[s].get(key, math.nan)) for s in sets):
            missing.append("{}_{:g}_{}".format(*config))
            continue
        if all(per[s][key] <= target for s in sets):
            wall = sum(per[s]["wall_time_s"] for s in sets)
            if best is None or wall < best["wall_time_s"]:
                best = {"rung": config[0], "dt": config[1], "scheme": config[2], "wall_time_s": wall,
                        "rmse": {s: per[s][key] for s in sets}}
    return best, missing


def rmse_per_set(config: Mapping) -> str:
    """``cheapest_within``'s configuration's errors: "Set1 0.180, Set2 0.341, Set3 0.769"."""
    return ", ".join(f"Set{s} {v:.3f}" for s, v in config["rmse"].items())


TIMING_SPREAD = 0.3     # wall times of runs timed in different sessions on the shared 2-core machine vary by ±30 %


def defaults_against_cheapest(rows: Sequence[Mapping], best: Mapping | None, shipped=SHIPPED_RUN,
                              sets: Sequence[int] = SETS, key: str = "rmse") -> list[str]:
    """What the shipped defaults' run (``shipped``: rung, Δt, scheme, ranks) costs against the cheapest
    configuration within the target (``cheapest_within``'s ``best``): a difference within TIMING_SPREAD is
    not resolved by runs timed in different sessions, so the defaults do not move on it. Empty without
    ``best`` or without the defaults' run for every set."""
    rung, dt, scheme, ranks = shipped
    mine = [r for r in rows if (r["rung"], float(r["dt"]), r["scheme"], int(r["ranks"])) == (rung, float(dt), scheme, ranks)]
    own, _ = cheapest_within(mine, sets, target=math.inf, key=key)
    if best is None or own is None:
        return []
    name = Run(0, rung, dt, scheme, ranks).name
    if (best["rung"], float(best["dt"]), best["scheme"]) == (rung, float(dt), scheme):
        return [f"The shipped defaults (`scenarios/phalanx_set{{n}}.toml`, {name}) are this configuration."]
    ratio = own["wall_time_s"] / best["wall_time_s"] - 1.0
    verdict = (f"within the ±{TIMING_SPREAD:.0%} by which wall times of runs timed in different sessions vary on this "
               "machine: not resolved without a side-by-side timing, so the defaults stay" if abs(ratio) <= TIMING_SPREAD
               else f"beyond the ±{TIMING_SPREAD:.0%} spread of wall times between sessions: the defaults should move")
    return [f"The shipped defaults (`scenarios/phalanx_set{{n}}.toml`, {name}): wall {own['wall_time_s']:.0f} s over the "
            f"three sets ({ratio:+.1%}); RMSE {rmse_per_set(own)}. The difference is {verdict}."]


def corrected_cheapest_lines(rows: Sequence[Mapping], sets: Sequence[int] = SETS) -> list[str]:
    """The cheapest configuration within the target against the time-corrected references (the
    reference plus its estimated time error: the best estimate of the converged solution there is),
    and the shipped defaults against it; empty where a set has no time-corrected reference."""
    key = "rmse_time_corrected"
    if not all(any(r["set"] == s and np.isfinite(r.get(key, math.nan)) for r in rows) for s in sets):
        return []
    best, _ = cheapest_within(rows, sets, key=key)
    if best is None:
        return ["Against the time-corrected references: no configuration has all three sets' errors "
                "within 1 %-point yet."]
    lines = [f"Against the time-corrected references (their column in the ladder tables): {best['rung']}, "
             f"Δt = {best['dt']:g} s, {best['scheme']}: wall {best['wall_time_s']:.0f} s over the three sets; "
             f"RMSE {rmse_per_set(best)}. The correction is an estimate (see 'Reference convergence')."]
    against = defaults_against_cheapest(rows, best, key=key)
    return lines + (["", *against] if against else [])


# ---------------------------------------------------------------- files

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


def _json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def state_of(run: Run, work: Path, results: Path) -> str:
    """``done`` (in RESULTS), ``failed`` (recorded so), ``collect`` (completed in WORK, not copied),
    ``resume`` (a good checkpoint, not completed), ``damaged`` (checkpoints, none of them good:
    left for a person to look at), ``new``."""
    recorded = _json(result_paths(results, run)[1])
    if recorded is not None:
        return "done" if recorded.get("status") == "completed" else "failed"
    d = run_dir(work, run)
    info = _json(d / "run.json") or {}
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
    return (_json(d / "driver.json") or {}).get("segments", [])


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
    info = _json(d / "run.json") or {"status": "failed", "message": "no run.json"}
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
    return [j for j in (_json(p) for p in sorted(results.glob("set*/*.json"))) if j]


# ---------------------------------------------------------------- running

class Stopper:
    """SIGINT/SIGTERM to the driver: pass STOP_SIGNAL on to the running run and start nothing more."""

    def __init__(self):
        self.requested, self.child = False, None

    def __enter__(self):
        self._old = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)

    def _handle(self, signum, frame):
        self.requested = True
        self.stop_child()

    def stop_child(self):
        if self.child is not None and self.child.poll() is None:
            os.killpg(self.child.pid, STOP_SIGNAL)


def _detach() -> None:
    """In the child before exec: its own process group (signals reach every rank) and, on Linux,
    STOP_SIGNAL when the driver dies (even by SIGKILL), so that no run goes on unwatched."""
    os.setsid()
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(STOP_SIGNAL))    # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def resume_command(d: Path, ranks: int, extra: Sequence[str]) -> list[str]:
    """``poroframe run --resume d`` on ``ranks`` ranks with the ``extra`` overrides it accepts (a
    resumed run keeps its scenario; only its solver and checkpoint keys may change)."""
    cmd = [sys.executable, "-m", "poroframe.cli", "run", "--resume", str(d), "--quiet"]
    for s in extra:
        if s.split("=", 1)[0].split(".", 1)[0] in RESUMABLE_TABLES:
            cmd += ["--set", s]
    return _on_ranks(cmd, ranks)


def command(run: Run, scenario: Path, d: Path, resume: bool, checkpoint_steps: int, extra: Sequence[str]) -> list[str]:
    if resume:
        return resume_command(d, run.ranks, extra)
    cmd = [sys.executable, "-m", "poroframe.cli", "run", str(scenario), "--quiet", "--overwrite", "--out", str(d)]
    for s in (*run_overrides(run, checkpoint_steps), *extra):
        cmd += ["--set", s]
    return _on_ranks(cmd, run.ranks)


def _on_ranks(cmd: list[str], ranks: int) -> list[str]:
    return ["mpirun", "-n", str(ranks), *cmd] if ranks > 1 else cmd


def execute(run: Run, args, deadline: float, stopper: Stopper) -> int:
    """One segment of a run (new or resumed); stopped by STOP_SIGNAL at ``deadline``. Exit status."""
    d = run_dir(Path(args.work), run)
    resume = state_of(run, Path(args.work), Path(args.results)) == "resume"
    d.parent.mkdir(parents=True, exist_ok=True)
    scenario = ROOT / "scenarios" / BASE_SCENARIO.format(n=run.set)
    cmd = command(run, scenario, d, resume, args.checkpoint_steps, extra_overrides(run, args.set or []))
    t0 = _time.monotonic()
    rc = watched(cmd, d.parent / f"{run.name}.driver.log", deadline, stopper, args.grace_s)
    if d.exists():
        append_segment(d, _json(d / "run.json") or {}, _time.monotonic() - t0, rc)
    return rc


def watched(cmd: Sequence[str], log_path: Path, deadline: float, stopper: Stopper, grace_s: float) -> int:
    """Run ``cmd`` (a run's segment) in its own process group, its output appended to ``log_path``;
    STOP_SIGNAL at ``deadline`` (monotonic clock) or when the driver is stopped, SIGKILL of every
    rank ``grace_s`` after that if it has not exited. Its exit status."""
    with open(log_path, "a") as log:
        log.write(f"\n$ {' '.join(cmd)}\n")
        log.flush()
        stopper.child = proc = subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                                                preexec_fn=_detach, env=dict(os.environ, OMP_NUM_THREADS="1"))
        signalled = None
        while proc.poll() is None:
            now = _time.monotonic()
            if signalled is None and (now >= deadline or stopper.requested):
                stopper.stop_child()
                signalled = now
            elif signalled is not None and now - signalled > grace_s:
                os.killpg(proc.pid, signal.SIGKILL)      # every rank: the process group
                proc.wait()
            _time.sleep(0.5)
        stopper.child = None
    return proc.returncode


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


def cmd_run(runs: Sequence[Run], refs: set[Run], args) -> int:
    work, results = Path(args.work), Path(args.results)
    budget = args.budget_minutes * 60 if args.budget_minutes else math.inf
    t_end = _time.monotonic() + budget
    for r in runs:
        if state_of(r, work, results) == "collect":
            collect(r, work, results, r in refs)
    states = {r: state_of(r, work, results) for r in runs}     # once: a resumable state checksums its checkpoint
    for r in runs:
        if states[r] == "damaged":
            print(f"space_time: {r.folder}/{r.name}: left out: no good checkpoint in {run_dir(work, r)} "
                  f"({'; '.join(newest_good(run_dir(work, r)))}); move it away to start the run again", flush=True)
    todo = [r for r in runs if states[r] in ("new", "resume") or (args.retry_failed and states[r] == "failed")]
    est = estimates(todo, args)
    todo = affordable(todo, refs, est, args.max_hours)
    with Stopper() as stopper:
        for r in order_by_cost(todo, est):
            left = t_end - _time.monotonic()
            decision = budget_decision(est[r], left - args.grace_s, args.partial)
            if stopper.requested or decision == "stop":
                why = "stop requested" if stopper.requested else \
                    f"estimate {est[r] / 60:.1f} min, {max(left, 0) / 60:.1f} min of the budget left"
                print(f"space_time: stopping before {r.folder}/{r.name} ({why})", flush=True)
                break
            if args.retry_failed:
                result_paths(results, r)[1].unlink(missing_ok=True)
            print(f"space_time: {r.folder}/{r.name}: {state_of(r, work, results)}, estimate "
                  f"{est[r] / 60:.1f} min{' (partial)' if decision == 'partial' else ''}", flush=True)
            if decision == "partial":
                print(f"space_time: it will be stopped at the budget's end; its checkpoint stays in {args.work}: "
                      "that folder must survive until the next session for it to resume", flush=True)
            rc = execute(r, args, t_end - args.grace_s, stopper)
            info = _json(run_dir(work, r) / "run.json") or {}
            if info.get("status") in ("completed", "failed"):     # killed: stays "running", resumable
                rec = collect(r, work, results, r in refs)
                print(f"space_time: {r.folder}/{r.name}: {rec['status']}, wall {rec['wall_time_s']:.0f} s", flush=True)
            else:
                until = keep_partial(r, work, results)
                print(f"space_time: {r.folder}/{r.name}: {info.get('status')} (exit {rc}); resumable"
                      + (f"; its probes up to t = {until:g} s kept in {partial_path(results, r)}" if until else ""),
                      flush=True)
            if decision == "partial":
                break
    left = [r for r in todo if state_of(r, work, results) in ("new", "resume")]
    print(f"space_time: {len(left)} of the selected runs left" + (" (run this again to continue)" if left else ""))
    return 3 if left else 0


def cmd_plan(runs: Sequence[Run], refs: set[Run], args) -> int:
    est = estimates(runs, args)
    runs = affordable(runs, refs, est, args.max_hours)
    states = {r: state_of(r, Path(args.work), Path(args.results)) for r in runs}
    total = 0.0
    print(f"{'run':34s} {'state':8s} estimate")
    for r in order_by_cost(runs, est):
        if states[r] in ("new", "resume"):
            total += est[r]
        mark = " (reference)" if r in refs else ""
        print(f"{r.folder + '/' + r.name:34s} {states[r]:8s} {_hours(est[r])}{mark}")
    counts = {s: list(states.values()).count(s) for s in sorted(set(states.values()))}
    print(f"{len(runs)} runs: {counts}; still to run: about {_hours(total)} (estimate, 1 run at a time)")
    return 0


def _hours(s: float) -> str:
    return f"{s / 3600:.2f} h" if s >= 3600 else f"{s / 60:.1f} min"


# ---------------------------------------------------------------- report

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


def halved_step_rungs(probes: Mapping, set_: int, ref: Run) -> list[str]:
    """The generated rungs other than the reference's, coarsest first, run both at the reference's
    probe tolerance and at 1/8 of it (the steps halved)."""
    tol = scheme_parts(ref.scheme)[1]
    fine = with_tolerance(ref.scheme, tol / HALF_TOLERANCE)
    rungs = sorted({k[1].split("_")[0] for k in probes if k[0] == set_ and k[1][:1] == "L"}, key=rung_level)
    return [g for g in rungs if g != ref.rung and (set_, Run(set_, g, ref.dt, fine).name) in probes
            and (set_, Run(set_, g, ref.dt, ref.scheme).name) in probes]


def scheme_change(probes: Mapping, set_: int, rung: str, dt: float, scheme: str, base: str,
                  times=None) -> dict[str, np.ndarray]:
    """ldf_pct of ``rung`` in ``scheme`` minus in ``base``, both linearly interpolated onto ``times``
    (default: the first's output times)."""
    return probe_difference(probes[set_, Run(set_, rung, dt, scheme).name], probes[set_, Run(set_, rung, dt, base).name],
                            times)


def probe_difference(f: Mapping, c: Mapping, times=None) -> dict[str, np.ndarray]:
    """ldf_pct of ``f`` minus of ``c``, both linearly interpolated onto ``times`` (default: ``f``'s)."""
    t = np.asarray(f["time"] if times is None else times)
    return {"time": t, "ldf_pct": np.interp(t, f["time"], f["ldf_pct"]) - np.interp(t, c["time"], c["ldf_pct"])}


def step_change(probes: Mapping, set_: int, ref: Run, rung: str, times=None) -> dict[str, np.ndarray]:
    """ldf_pct of ``rung`` at 1/8 of the reference's tolerance minus at its tolerance (the steps halved)."""
    tol = scheme_parts(ref.scheme)[1]
    return scheme_change(probes, set_, rung, ref.dt, with_tolerance(ref.scheme, tol / HALF_TOLERANCE), ref.scheme,
                         times)


def time_corrected(probes: Mapping, set_: int, ref: Run) -> tuple[str, dict] | None:
    """The reference corrected by its time error estimated on a cheaper rung, on the reference's times:
    with the fixed-step time ladder in the asymptotic range (``ladder_extrapolation``), ref + (the
    extrapolated solution − TIME_LADDER_RUNG at the reference's scheme); else the change that halving
    the steps (tolerance / 8) makes on the finest generated rung run at both tolerances: ref + (that
    rung at TOL/8 − at TOL); (how it was made, its probes), or None without either. It holds as far
    as the time error does not depend on the mesh (``split_convergence_lines`` measures that)."""
    tol = scheme_parts(ref.scheme)[1]
    if tol is None or (set_, ref.name) not in probes:
        return None
    r = probes[set_, ref.name]
    t = np.asarray(r["time"])
    for g, _, extrapolated in reversed(ladder_extrapolations(probes, set_, ref)):     # the finest ladder first
        same = Run(set_, g, ref.dt, ref.scheme).name
        if extrapolated is None or (set_, same) not in probes:
            continue
        c = probes[set_, same]               # the fixed-step ladder's: every step halved, not only some
        change = np.interp(t, extrapolated["time"], extrapolated["ldf_pct"]) - np.interp(t, c["time"], c["ldf_pct"])
        return (f"{ref.name} + (the extrapolated fixed-step {g} − {g} at {tol:g})",
                {"time": t, "ldf_pct": np.asarray(r["ldf_pct"]) + change})
    both = halved_step_rungs(probes, set_, ref)
    if not both:
        return None
    g = both[-1]
    corrected = np.asarray(r["ldf_pct"]) + step_change(probes, set_, ref, g, t)["ldf_pct"]
    return f"{ref.name} + ({g} at {tol / HALF_TOLERANCE:g} − {g} at {tol:g})", {"time": t, "ldf_pct": corrected}


def error_rows(stats: Sequence[dict], probes: Mapping, refs: Mapping[int, Run]) -> list[dict]:
    """Every recorded run with its errors against its set's reference (NaN without one), and its
    RMSE against the time-corrected reference (``time_corrected``) where there is one."""
    corrected = {s: time_corrected(probes, s, ref) for s, ref in refs.items()}
    rows = []
    for s in sorted(stats, key=lambda s: (s["set"], s.get("cells") or 0, -s["dt"], s["scheme"], s["ranks"])):
        ref = refs.get(s["set"])
        key = (s["set"], s["name"])
        rmse = emax = rmse5 = math.nan
        if ref is not None and (s["set"], ref.name) in probes and key in probes:
            r, p = probes[s["set"], ref.name], probes[key]
            rmse, emax, _ = errors_against(r, p)
            if "ldf" in r and "ldf" in p:
                rmse5 = errors_against(renormalised(r), renormalised(p))[0]
        tc = corrected.get(s["set"])
        rmse_tc = errors_against(tc[1], probes[key])[0] if tc is not None and key in probes else math.nan
        rows.append(dict(s, rmse=rmse, max_err=emax, rmse_at5=rmse5, rmse_time_corrected=rmse_tc,
                         is_reference=ref is not None and one_rank_name(s) == ref.name))
    return rows


def mesh_table(stats: Sequence[dict], probes: Mapping, set_: int, dt: float = PUBLISHED_RUN[1],
               scheme: str = PUBLISHED_RUN[2], against: tuple[str, dict] | None = None) -> list[dict]:
    """The study's metric: each rung at one Δt and scheme (default: Δt = 1 s backward Euler, the
    study's) against the finest such rung, or against ``against`` = (its run name, its probes). The
    run measured against has no row (it would read 0 against itself), so a lone rung gives none."""
    cand = [s for s in stats if s["set"] == set_ and s["dt"] == dt and s["scheme"] == scheme
            and s.get("status") == "completed" and (set_, s["name"]) in probes]
    best = {}
    for s in cand:                                  # one row per rung: its fewest ranks
        if s["rung"] not in best or s["ranks"] < best[s["rung"]]["ranks"]:
            best[s["rung"]] = s
    cand = sorted(best.values(), key=lambda s: s.get("cells") or 0)
    if not cand:
        return []
    if against is None:
        finest = cand[-1]
        against, itself = (finest["rung"], probes[set_, finest["name"]]), finest["name"]
    else:
        itself = against[0]
    rows = []
    for s in cand:
        if s["name"] == itself:                     # the run measured against: not a row of its own
            continue
        metric, rmse, n = study_rmse(against[1], probes[set_, s["name"]])
        rows.append({"set": set_, "rung": s["rung"], "cells": s.get("cells"), "scheme": scheme, "dt": dt,
                     "study_rmse": metric, "rmse": rmse, "n": n, "paper": STUDY_RUNGS.get(s["rung"]),
                     "against": against[0]})
    return rows


def missing_runs(expected: Sequence[Run], stats: Sequence[dict]) -> tuple[list[Run], list[dict]]:
    """The planned runs without a record (a 1-rank run made on more ranks counts as there) and the
    recorded runs that failed."""
    have = {(s["set"], s["rung"], s["dt"], s["scheme"], k) for s in stats for k in {1, s.get("ranks", 1)}}
    missing = [r for r in expected if (r.set, r.rung, r.dt, r.scheme, r.ranks) not in have]
    failed = [s for s in stats if s.get("status") != "completed"]
    return missing, failed


def _f(v, fmt="{:.3f}") -> str:
    return "" if v is None or (isinstance(v, float) and not np.isfinite(v)) else fmt.format(v)


def ladder_md(rows: Sequence[dict], set_: int) -> list[str]:
    lines = [f"### Set{set_}", "", "| run | cells | Δt [s] | scheme | ranks | RMSE [%-pt] | max [%-pt] "
             "| RMSE at 5 s [%-pt] | RMSE, time-corrected reference [%-pt] | wall [s] | memory [MB] | steps | Newton | Krylov "
             "| Newton rtol | solver | geometry |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["set"] != set_:
            continue
        tag = " (reference)" if r["is_reference"] else " (published)" if published_runs([r]) else ""
        if r.get("status") != "completed":
            lines.append(f"| {r['name']}{tag} | {_f(r.get('cells'), '{}')} | {r['dt']:g} | {r['scheme']} "
                         f"| {r['ranks']} | {r.get('status')}: {r.get('message', '')[:80]} | | | | | | | | | | | |")
            continue
        lines.append(f"| {r['rung']}{tag} | {_f(r.get('cells'), '{}')} | {r['dt']:g} | {r['scheme']} | {r['ranks']} | "
                     f"{_f(r['rmse'])} | {_f(r['max_err'])} | {_f(r['rmse_at5'])} | {_f(r.get('rmse_time_corrected'))} | "
                     f"{_f(r['wall_time_s'], '{:.0f}')} | "
                     f"{_f(r.get('peak_memory_mb'), '{:.0f}')} | {r.get('steps')} | {r.get('newton_iterations')} | "
                     f"{r.get('linear_iterations')} | {newton_rtol(r):g} | {r.get('solver_preset') or ''} | {geometry_label(r)} |")
    return lines + [""]


SHIPPED_CONFIGURATIONS = (   # (what ships it, the run that measured it: rung, Δt, scheme, ranks)
    ("`scenarios/phalanx_set{n}.toml` (the defaults)", SHIPPED_RUN),
    ("`scenarios/phalanx_set{n}_quick.toml`", QUICK_RUN),
    ("`scenarios/phalanx_set{n}_draft.toml` (the defaults until issue 18; the oxygen scenes)", (SHIPPED, 1.0, "backward_euler", 1)),
    ("the study's configuration (not shipped)", (*PUBLISHED_RUN, 2)),
)


def shipped_md(rows: Sequence[dict]) -> list[str]:
    """Per set, the error and wall time of the run each shipped configuration is (SHIPPED_CONFIGURATIONS)."""
    lines = ["RMSE (max) [%-points] against each set's reference and wall time [s], of the ladder's run "
             "that is the configuration (`tests/test_space_time_driver.py` checks that the scenario files "
             "and these runs agree).", "",
             "| configuration | run | " + " | ".join(f"Set{s} RMSE (max) | wall" for s in SETS) + " |",
             "|---|---|" + "---|---:|" * len(SETS)]
    done = {(r["set"], r["rung"], float(r["dt"]), r["scheme"], int(r["ranks"])): r
            for r in rows if r.get("status") == "completed" and np.isfinite(r.get("rmse", math.nan))}
    for label, (rung, dt, scheme, ranks) in SHIPPED_CONFIGURATIONS:
        cells = []
        for s in SETS:
            r = done.get((s, rung, float(dt), scheme, ranks))
            cells += [f"{r['rmse']:.2f} ({r['max_err']:.2f})", f"{r['wall_time_s']:.0f}"] if r else ["not run", ""]
        lines.append(f"| {label} | {Run(0, rung, dt, scheme, ranks).name} | " + " | ".join(cells) + " |")
    return lines


def mesh_md(table: Sequence[dict]) -> list[str]:
    lines = ["| set | rung | cells | time scheme | (1/N)·sqrt(Σe²) [%] | paper [%] | RMSE [%-pt] | N | against |",
             "|---|---|---|---|---|---|---|---|---|"]
    for t in table:
        lines.append(f"| Set{t['set']} | {t['rung']} | {_f(t['cells'], '{}')} | Δt {t['dt']:g} s {t['scheme']} | "
                     f"{_f(t['study_rmse'], '{:.4f}')} | {_f(t['paper'], '{}')} | {_f(t['rmse'])} | {t['n']} | "
                     f"{t['against']} |")
    return lines + [""]


def report_md(rows, tables, refs, best, incomplete, missing, failed, partial, converged, source: str) -> str:
    geo = {r["set"]: geometry_label(r) for r in rows if r.get("is_reference")}
    out = ["# Space–time convergence of the phalanx (issue 18)", "",
           "Generated by `bin/fenicsx python3 -m benchmarks.space_time report` from "
           f"{source}/ (see the module docstring for the plan and the metrics).", "",
           "Errors: ldf_pct [%-points] of each run, linearly interpolated onto its set's reference's output "
           f"times t ≥ {T_STABILISATION:g} s to the end of the protocol; RMSE = sqrt(mean e²), max = max |e|: "
           "ldf_pct as each run reports it, i.e. relative to its first output at or after 5 s (8 s for "
           "Δt = 4 s, 6 s for Δt = 2 s). 'RMSE at 5 s': the same with every run's LDF integral "
           "renormalised by its value at 5 s linearly interpolated in time (the shift of the normalisation "
           "removed). 'Time-corrected reference': the reference plus its time error estimated on a cheaper "
           "rung: where a fixed-step time ladder (" + "; ".join(
               f"{g} at Δt = {', '.join(f'{d:g}' for d in dts)} s" for g, dts in TIME_LADDERS.items())
           + f", the latter for Set{', Set'.join(map(str, FINE_TIME_LADDER_SETS))} only, with "
           f"{TIME_LADDER_RUNG}'s order) is in the asymptotic range, the finest such ladder's extrapolated "
           "solution minus that rung at the reference's tolerance; else the change that halving the "
           "steps (tolerance / 8) makes on the finest rung run at both tolerances (see 'Reference "
           "convergence' for how much that change depends on the mesh). "
           "'geometry': how the run updated the mesh in a step (motion = \"updated\"): "
           "'lagged', at the step's start (the published scheme), or 'fixed point (N)', solved with the step "
           f"by at most N re-solves (scheme suffix {FIXED_POINT}; from the run's recorded [solver] table). "
           "Reference: " + ", ".join(f"Set{s}: {r.name}" + (f" (geometry {geo[s]})" if s in geo else "")
                                     + (f" (**partial: not completed, up to t = {partial[s]:.0f} s; "
                                                             "every error of this set is over t ≤ that only**)"
                                                             if s in partial else "")
                                     for s, r in sorted(refs.items())) + ". Wall times: "
           "the runs' own (checkpointed work summed over segments) on the machine named in each .json "
           "(`host`); memory: peak RSS summed over ranks, maximum over segments.", ""]
    out += ["## Reference convergence", ""] + (converged or ["not measured yet (needs the reference and the "
                                                             "run with half the resolution in space and time)"]) + [""]
    out += ["## Ladder", ""]
    for s in sorted({r["set"] for r in rows}):
        out += ladder_md(rows, s)
    out += ["## The study's mesh-convergence table", "",
            f"The study's metric (1/N)·sqrt(Σ(LDF − LDF_ref)²) of ldf_pct over t ∈ [{STUDY_WINDOW[0]:g}, "
            f"{STUDY_WINDOW[1]:g}] s (its first 150 s of the experiment), sampled every {STUDY_SPACING:g} s as its "
            "outputs were (N points; each run linearly interpolated there): at Δt = 1 s backward Euler (the "
            "study's steps) against the finest rung at the same Δt, and at the reference's probe-controlled "
            "steps against the reference (so that the time error, common to the first, is small in the second); "
            "the paper's values next to the rungs taken as its 25k (coarse), 44k (refined, locally refined) and "
            "125k (L7) meshes. RMSE: the plain sqrt(mean e²).", ""]
    out += mesh_md(tables) if tables else ["no runs for it yet", ""]
    out += ["## Cheapest configuration with ≤ 1 %-point RMSE for all three sets", ""]
    completed = [r for r in rows if r.get("status") == "completed"]
    if partial:
        out.append("not determined while a reference is partial (" + ", ".join(f"Set{s}" for s in sorted(partial)) + ")")
    elif best:
        out.append(f"Against the references: {best['rung']}, Δt = {best['dt']:g} s, {best['scheme']}: wall "
                   f"{best['wall_time_s']:.0f} s over the three sets; RMSE {rmse_per_set(best)}")
        against = defaults_against_cheapest(completed, best)
        out += ["", *against] if against else []
    else:
        out.append("not determined: no configuration with all three sets' errors within 1 %-point yet"
                   + (f"; configurations lacking a set: {', '.join(incomplete[:40])}" if incomplete else ""))
    if not partial:
        out += ["", *corrected_cheapest_lines(completed)]
    out += ["", "## The shipped configurations", ""] + shipped_md(rows)
    out += ["", "## Missing runs", ""]
    out.append(f"{len(missing)} planned runs without results" + (":" if missing else "."))
    for s in sorted({r.set for r in missing}):
        out.append(f"- Set{s}: " + ", ".join(r.name for r in missing if r.set == s))
    if failed:
        out += ["", "Failed: " + "; ".join(f"set{f['set']}/{f['name']}: {f.get('message', '')[:120]}" for f in failed)]
    return "\n".join(out) + "\n"


def convergence_lines(probes: Mapping, refs: Mapping[int, Run]) -> list[str]:
    """The reference against the run with half its resolution in space (3 levels coarser) and time;
    with the runs 1 and 2 levels coarser (``coarser``) also the observed order of the difference and
    the Richardson projection of the reference's own error and of the change on halving it."""
    lines = []
    for s, ref in sorted(refs.items()):
        if rung_level(ref.rung) is None:
            continue
        half = half_resolution(ref)
        if (s, ref.name) not in probes or (s, half.name) not in probes:
            lines.append(f"- Set{s}: needs {ref.name} and {half.name}")
            continue
        rmse, emax, _ = errors_against(probes[s, ref.name], probes[s, half.name])
        ok = "meets" if rmse < 0.2 else "does NOT meet"
        lines.append(f"- Set{s}: {half.name} against {ref.name}: RMSE {rmse:.3f}, max {emax:.3f} %-points "
                     f"({ok} the < 0.2 %-point criterion)")
        if scheme_parts(ref.scheme)[1] is None:
            continue
        for k in (2, 1):
            mid = coarser(ref, k)
            if (s, mid.name) not in probes:
                lines.append(f"  - the observed order needs {mid.name} too")
                continue
            d_k = errors_against(probes[s, ref.name], probes[s, mid.name])[0]
            p = observed_order(rmse, d_k, 2.0, 2.0 ** (k / 3))
            e = richardson_error(rmse, 2.0, p)
            lines.append(f"  - {mid.name} against {ref.name}: RMSE {d_k:.3f}; observed order of the space–time "
                         f"difference (with {half.name}) p = {p:.2f}; projection (Richardson, assumes the "
                         f"asymptotic range): the reference's own error {e:.3f}, the change on halving its "
                         f"sizes and steps {e * (1 - 2.0 ** -p):.3f} %-points RMS")
    return lines


def split_convergence_lines(probes: Mapping, refs: Mapping[int, Run], criterion: float = 0.2,
                            partials: Mapping | None = None) -> list[str]:
    """The change of a probe-controlled reference on halving its sizes and its steps, split: in space,
    the runs 1–4 levels coarser at the reference's own tolerance (the two finest of them give the observed
    order p and the Richardson projection of the change on halving the sizes, e·(1 − 2^-p)), and the
    rung one level finer (``finer_rung_lines``; from ``partials`` while it is interrupted); in time,
    measured on a cheaper rung run at the reference's tolerance and at 1/8 of it (Δt ∝ TOL^(1/3): the
    steps halved), taken as independent of the mesh. Their sum bounds the change of both halved
    (triangle inequality); with the finer rung completed, its projection is the space part. The
    fixed-step time ladder (``time_ladder_lines``) gives the time part without probe control's
    caveats: the reference's own time error estimated against the extrapolated fixed-step solution."""
    lines = []
    for s, ref in sorted(refs.items()):
        tol = scheme_parts(ref.scheme)[1]
        lvl = rung_level(ref.rung)
        if tol is None or lvl is None or (s, ref.name) not in probes:
            continue
        r = probes[s, ref.name]
        space = {k: errors_against(r, probes[s, c.name])[0] for k in SPACE_STEPS
                 if (s, (c := rung_below(ref, k)).name) in probes}
        for k, d in sorted(space.items(), reverse=True):
            lines.append(f"- Set{s}, space: {ref.rung[0]}{lvl - k} at the reference's tolerance {tol:g} against it: RMSE {d:.3f}")
        change_space = math.nan
        if len(space) >= 2:
            (kb, db), (ka, da) = sorted(space.items())[:2]          # the two finest: nearest the asymptote
            p = observed_order(da, db, 2.0 ** (ka / 3), 2.0 ** (kb / 3))
            e = richardson_error(da, 2.0 ** (ka / 3), p)
            change_space = e * (1 - 2.0 ** -p) if np.isfinite(p) else math.nan
            lines.append(f"  - observed order p = {p:.2f} ({ref.rung[0]}{lvl - ka}, {ref.rung[0]}{lvl - kb}); projection (Richardson, assumes the "
                         f"asymptotic range): the reference's space error {e:.3f}, the change on halving its sizes "
                         f"{change_space:.3f} %-points RMS")
        elif space:
            lines.append("  - the observed order needs a second coarser rung at the same tolerance")
        finer, change_finer = finer_rung_lines(probes, partials or {}, s, ref)
        lines += finer
        if np.isfinite(change_finer):
            change_space = change_finer
        fine = with_tolerance(ref.scheme, tol / HALF_TOLERANCE)
        pairs = [(g, errors_against(probes[s, Run(s, g, ref.dt, fine).name], probes[s, Run(s, g, ref.dt, ref.scheme).name])[0])
                 for g in halved_step_rungs(probes, s, ref)]
        change_time = pairs[-1][1] if pairs else math.nan          # on the finest such rung
        for g, d in pairs:
            lines.append(f"- Set{s}, time: {g} at tolerance {tol:g} against {g} at {tol / HALF_TOLERANCE:g} (the steps "
                         f"halved): RMSE {d:.3f} (measured)")
        if not pairs:
            lines.append(f"- Set{s}, time: needs a rung run at tolerances {tol:g} and {tol / HALF_TOLERANCE:g}")
        if len(pairs) >= 2:          # does the time error depend on the mesh? (the change's change)
            (ga, _), (gb, _) = pairs[-2], pairs[-1]
            dd = errors_against(step_change(probes, s, ref, gb), step_change(probes, s, ref, ga))[0]
            lines.append(f"  - the change on halving the steps, {ga} against {gb}: RMSE {dd:.3f} (how much the time "
                         "error depends on the mesh)")
        if np.isfinite(change_space) and np.isfinite(change_time):
            lines.append(criterion_line(s, "the reference", change_space, change_time, criterion))
        finest = with_tolerance(ref.scheme, tol / HALF_TOLERANCE ** 2)     # the halved steps halved again
        again = [(g, errors_against(probes[s, Run(s, g, ref.dt, finest).name], probes[s, Run(s, g, ref.dt, fine).name])[0])
                 for g, _ in pairs if (s, Run(s, g, ref.dt, finest).name) in probes]
        for g, d in again:
            lines.append(f"- Set{s}, time: {g} at tolerance {tol / HALF_TOLERANCE:g} against {g} at "
                         f"{tol / HALF_TOLERANCE ** 2:g} (the halved steps halved again): RMSE {d:.3f} (measured; the "
                         "change on halving the time-corrected reference's steps)")
        if np.isfinite(change_space) and again:
            lines.append(criterion_line(s, "the time-corrected reference", change_space, again[-1][1], criterion))
        ladder_lines, time_error = time_ladder_lines(probes, s, ref)
        lines += (ladder_lines + both_estimates_lines(probes, s, ref) + fixed_step_lines(probes, s, ref)
                  + fixed_step_halving_lines(probes, s, ref))
        if np.isfinite(change_space) and np.isfinite(time_error):
            lines.append(criterion_line(s, "the reference (time part: its time error from the fixed-step ladder)",
                                        change_space, time_error, criterion))
    return lines


def ladder_extrapolation(probes: Mapping, set_: int, ref: Run, rung: str = TIME_LADDER_RUNG,
                         order: float | None = None) -> tuple[list[str], dict | None, float]:
    """The fixed-step time ladder of ``ref`` on ``rung`` (``time_ladder``): each Δt against the next
    (halved), the observed order p of those differences (d_k = C·Δt_k^p: d_1/d_2 = 2^p), the Richardson
    estimate of the finest run's own error d_2/(2^p − 1) and, where p is within ORDER_SLACK of the
    scheme's order (the asymptotic range; below it none; above it with p = the scheme's order,
    conservative), the extrapolated solution u_4 + (u_4 − u_2)/(2^p − 1). A ladder of two runs has no
    order of its own: with ``order`` (another rung's, as used there) it extrapolates with that, else not.
    The differences are taken at the coarser run's step times, which the finer run has too: on other
    times the linear interpolation of each run adds an O(Δt²) error of its own (on Set3 0.213 and 0.056
    RMS on L8's times against 0.173 and 0.045). The extrapolated solution is on the reference's output
    times (the finest run's without the reference's probes), as the tables are; (the lines, that
    solution or None, the order it used or NaN)."""
    runs = [Run(set_, r.rung, r.dt, r.scheme) for r in time_ladder(ref, rung)]        # 1-rank names
    have = [(r, probes[set_, r.name]) for r in runs if (set_, r.name) in probes]
    if len(have) < 2:
        return [f"- Set{set_}, time (fixed steps): needs " + ", ".join(r.name for r in runs
                                                                       if (set_, r.name) not in probes)], None, math.nan
    lines, diffs = [], []
    for (a, pa), (b, pb) in zip(have, have[1:]):
        d, m, _ = errors_against(pa, pb)      # at the coarser run's step times, which the finer one has
        diffs.append((a.dt / b.dt, d))
        lines.append(f"- Set{set_}, time (fixed steps): {a.rung} at Δt = {a.dt:g} s against Δt = {b.dt:g} s "
                     f"({fixed_steps(ref.scheme)}, {', '.join(TIME_LADDER_SOLVER)}): RMSE {d:.3f}, max {m:.3f} (measured)")
    if not all(math.isclose(r, 2.0) for r, _ in diffs):
        return lines, None, math.nan
    if len(diffs) >= 2:
        used, why = observed_ladder_order(diffs[-2][1], diffs[-1][1], SCHEME_ORDER[scheme_parts(ref.scheme)[0]])
    elif order is not None and np.isfinite(order):
        used, why = order, (f"two runs give no order of their own: extrapolated with {TIME_LADDER_RUNG}'s, p = "
                            f"{order:.2f} (assumes this rung's time error converges as that rung's)")
    else:
        return lines, None, math.nan
    if not np.isfinite(used):
        return [*lines, f"  - {why}"], None, math.nan
    lines.append(f"  - {why}; projection (Richardson, assumes the asymptotic range): the Δt = {have[-1][0].dt:g} s "
                 f"run's own time error {diffs[-1][1] / (2.0 ** used - 1.0):.3f} %-points RMS")
    times = (probes[set_, ref.name] if (set_, ref.name) in probes else have[-1][1])["time"]
    coarse, fine = (resampled(pr, times) for _, pr in have[-2:])
    u_fine = np.asarray(fine["ldf_pct"])
    return lines, {"time": fine["time"], "ldf_pct": u_fine + (u_fine - coarse["ldf_pct"]) / (2.0 ** used - 1.0)}, used


def observed_ladder_order(d1: float, d2: float, order: int) -> tuple[float, str]:
    """The order a ladder extrapolates with, from its last two differences d1, d2 (Δt halved between
    them), and what it is: log2(d1/d2) within ORDER_SLACK of the scheme's ``order``; ``order`` where the
    observed one is far above it (pre-asymptotic, or a coarsest run spoilt by something else: it
    overstates the finest run's error, conservative as GCI's min(p, formal)); NaN where it is below or
    there is none."""
    p = math.log2(d1 / d2) if d1 > 0 and d2 > 0 else math.nan
    if not (np.isfinite(p) and p > 0):
        return math.nan, f"no observed order (the differences do not shrink: {d1:.3f}, {d2:.3f})"
    if p < order - ORDER_SLACK:
        return math.nan, (f"observed order p = {p:.2f}, below the scheme's {order} (− {ORDER_SLACK:g}): not in the "
                          "asymptotic range, so no extrapolation")
    if p > order + ORDER_SLACK:
        return float(order), (f"observed order p = {p:.2f}, above the scheme's {order} (+ {ORDER_SLACK:g}): "
                              f"extrapolated with {order}, which overstates the finest run's error (conservative)")
    return p, f"observed order p = {p:.2f}"


def ladder_extrapolations(probes: Mapping, set_: int, ref: Run) -> list[tuple[str, list[str], dict | None]]:
    """Every time ladder of ``set_`` (``time_ladder_rungs``, coarsest first) as (rung, lines, extrapolated
    solution or None); the finer ladders extrapolate with TIME_LADDER_RUNG's order."""
    lines, extrapolated, order = ladder_extrapolation(probes, set_, ref)
    out = [(TIME_LADDER_RUNG, lines, extrapolated)]
    for g in time_ladder_rungs(set_)[1:]:
        lines_g, extrapolated_g, _ = ladder_extrapolation(probes, set_, ref, g, order)
        out.append((g, lines_g, extrapolated_g))
    return out


def resampled(p: Mapping[str, np.ndarray], times) -> dict[str, np.ndarray]:
    """ldf_pct of ``p`` linearly interpolated onto ``times`` [s] (those within its span)."""
    rt = np.asarray(p["time"])
    t = np.asarray(times, dtype=float)
    t = t[(t >= rt[0] - 1e-9) & (t <= rt[-1] + 1e-9)]
    return {"time": t, "ldf_pct": np.interp(t, rt, np.asarray(p["ldf_pct"]))}


def time_ladder_lines(probes: Mapping, set_: int, ref: Run) -> tuple[list[str], float]:
    """``ladder_extrapolations``' lines and, against each extrapolated solution, each probe-controlled run
    of that rung in ``ref``'s scheme (at its tolerance, /8 and /64, and with the fields' estimate held
    too: its time error, estimated; taken as the reference's, as far as the time error does not depend
    on the mesh); (the lines, that estimate for the reference's tolerance on the finest ladder that has
    it, or NaN)."""
    lines, own = [], math.nan
    tol = scheme_parts(ref.scheme)[1]
    for g, ladder_lines, extrapolated in ladder_extrapolations(probes, set_, ref):
        lines += ladder_lines
        if extrapolated is None or tol is None:
            continue
        schemes = [with_tolerance(ref.scheme, tol / HALF_TOLERANCE ** k) for k in range(3)]
        for k, sc in enumerate([*schemes, with_fields(ref.scheme, BOTH_FIELDS)]):
            run = Run(set_, g, ref.dt, sc)
            if (set_, run.name) not in probes:
                continue
            d, m, _ = errors_against(extrapolated, probes[set_, run.name])
            own = d if k == 0 else own
            what = f"tolerance {scheme_parts(sc)[1]:g}" if k < 3 else sc
            lines.append(f"  - {g} at {what} against the extrapolated solution: RMSE {d:.3f}, max {m:.3f} (its "
                         "time error, estimated)")
    return lines, own


def both_estimates_lines(probes: Mapping, set_: int, ref: Run) -> list[str]:
    """What holding the fields' estimate too (at BOTH_FIELDS) changes, on each rung run both ways in
    ``ref``'s scheme, and how much that change differs between the coarsest and the finest such rung: a
    measure of how much the time error depends on the mesh (the time-corrected reference assumes it
    does not). Empty where no rung has both runs."""
    if scheme_parts(ref.scheme)[1] is None:
        return []
    both = with_fields(ref.scheme, BOTH_FIELDS)
    pairs = [(g, Run(set_, g, ref.dt, both), Run(set_, g, ref.dt, ref.scheme)) for g in FIXED_POINT_RUNGS]
    return mesh_dependence_lines(probes, set_, pairs, f"in {both} against {{g}} in {ref.scheme} (the fields' "
                                 "estimate held too)")


def fixed_step_lines(probes: Mapping, set_: int, ref: Run) -> list[str]:
    """On each time ladder's rung, its coarsest fixed-step run against the same rung in ``ref``'s
    (adaptive) scheme, and how much that difference differs between the coarsest and the finest ladder:
    where the time error did not depend on the mesh the two differences would be the same (the
    time-corrected reference takes L3's time error as the reference's). One run a rung, so measurable
    before the finer ladders have their second run. Empty for a fixed-step reference."""
    if scheme_parts(ref.scheme)[1] is None:
        return []
    pairs = [(g, Run(set_, g, TIME_LADDERS[g][0], fixed_steps(ref.scheme)), Run(set_, g, ref.dt, ref.scheme))
             for g in time_ladder_rungs(set_)]
    return mesh_dependence_lines(probes, set_, pairs, f"at Δt = {{dt:g}} s ({fixed_steps(ref.scheme)}) against "
                                 f"{{g}} in {ref.scheme}")


def fixed_step_halving_lines(probes: Mapping, set_: int, ref: Run) -> list[str]:
    """How much the change that halving the fixed step makes (each ladder's first Δt against its second;
    the ladder's own lines give each change) differs between the coarsest and the finest time ladder
    that has both runs: the fixed-step time error's dependence on the mesh, with no step control in it
    (``fixed_step_lines`` has it in). At the coarser runs' step times, which the finer runs have too.
    Empty where fewer than two ladders have both runs."""
    fixed = fixed_steps(ref.scheme)
    changes = []
    for g in time_ladder_rungs(set_):
        if len(TIME_LADDERS[g]) < 2:
            continue
        dt, half = TIME_LADDERS[g][:2]
        a, b = (probes.get((set_, Run(set_, g, d, fixed).name)) for d in (dt, half))
        if a is not None and b is not None:
            changes.append((g, dt, half, probe_difference(a, b, times=a["time"])))
    if len(changes) < 2:
        return []
    (ga, dt, half, coarse), (gb, dt_b, half_b, fine) = changes[0], changes[-1]
    d, m, _ = errors_against(fine, coarse)
    return [f"- Set{set_}, time (fixed steps): the change from Δt = {dt:g} to {half:g} s on {ga} against the one from "
            f"{dt_b:g} to {half_b:g} s on {gb} ({fixed}): RMSE {d:.3f}, max {m:.3f} (how much the fixed-step time "
            "error depends on the mesh)"]


def mesh_dependence_lines(probes: Mapping, set_: int, pairs: Sequence[tuple[str, Run, Run]], what: str) -> list[str]:
    """For each (rung, run, base) of ``pairs`` that has both runs, run − base (``what`` says how they
    differ; ``{g}`` and ``{dt}`` stand for the rung and the run's Δt), and, between the first and the last
    such rung, how much that difference differs (RMSE, max; each run's base interpolated onto its
    times, the coarser rung's difference onto the finer's): how much the time error depends on the mesh."""
    lines, changes = [], []
    for g, run, base in pairs:
        a, b = probes.get((set_, run.name)), probes.get((set_, base.name))
        if a is None or b is None:
            continue
        changes.append((g, probe_difference(a, b)))
        lines.append(f"- Set{set_}, time: {g} " + what.format(g=g, dt=run.dt)
                     + f": RMSE {errors_against(b, a)[0]:.3f} (measured)")
    if len(changes) >= 2:
        (ga, coarse), (gb, fine) = changes[0], changes[-1]
        d, m, _ = errors_against(fine, coarse)
        lines.append(f"  - that change, {ga} against {gb}: RMSE {d:.3f}, max {m:.3f} (how much the time error "
                     "depends on the mesh)")
    return lines


def criterion_line(set_: int, what: str, space: float, time: float, criterion: float) -> str:
    """The verdict on halving both sizes and steps of ``what``: the sum of the two parts against ``criterion``."""
    total = space + time
    ok = "meets" if total < criterion else "does NOT meet"
    return (f"- Set{set_}: halving both changes {what} by at most {space:.3f} + {time:.3f} = {total:.3f} %-points "
            f"RMS (space part projected; {ok} the < {criterion:g} criterion)")


def finer_rung_lines(probes: Mapping, partials: Mapping, set_: int, ref: Run) -> tuple[list[str], float]:
    """The rung one level finer than the reference at its tolerance, against it (measured) — over the
    times it has reached while it is interrupted (its probes in ``partials``) — and, with the finest coarser
    rung at the same tolerance against that finer run over the same times, the observed order p and the
    Richardson projection of the reference's space error e and of the change on halving its sizes,
    e·(1 − 2^-p), with the finer run as the finest (it is the space part of the criterion once the
    finer run is completed); (the lines, that change or NaN while partial or without an order)."""
    finer = rung_below(ref, -1)
    done = (set_, finer.name) in probes
    f = probes.get((set_, finer.name)) if done else partials.get((set_, finer.name))
    if f is None:
        return [], math.nan
    r = probes[set_, ref.name]
    reached = float(np.asarray(f["time"])[-1])
    d_b, m_b, n = errors_against(f, r, t_to=reached)
    span = "" if done else f" over t = {T_STABILISATION:g}–{reached:.0f} s (partial: it has reached t = {reached:.0f} of {float(r['time'][-1]):.0f} s)"
    lines = [f"- Set{set_}, space: {finer.rung} (one rung finer, twice the cells) at tolerance "
             f"{scheme_parts(ref.scheme)[1]:g} against the reference{span}: RMSE {d_b:.3f}, max {m_b:.3f} (measured, "
             f"{n} times)"]
    coarse = sorted(k for k in SPACE_STEPS if (set_, rung_below(ref, k).name) in probes)
    if not coarse or not np.isfinite(d_b):
        return lines, math.nan
    k = coarse[0]                                   # the finest coarser rung: nearest the asymptote
    c = rung_below(ref, k)
    d_a = errors_against(f, probes[set_, c.name], t_to=reached)[0]
    p = observed_order(d_a, d_b, 2.0 ** ((k + 1) / 3), 2.0 ** (1 / 3))
    e = richardson_error(d_b, 2.0 ** (1 / 3), p) * 2.0 ** (p / 3) if np.isfinite(p) else math.nan   # L_lvl's own
    change = e * (1 - 2.0 ** -p) if np.isfinite(p) else math.nan
    lines.append(f"  - {c.rung} against {finer.rung} over the same times: RMSE {d_a:.3f}; observed order p = {p:.2f}; "
                 f"projection (Richardson, assumes the asymptotic range): the reference's space error {e:.3f}, the "
                 f"change on halving its sizes {change:.3f} %-points RMS" + ("" if done else " (over those times only)"))
    return lines, change if done else math.nan


def partial_runs(results: Path, refs: Mapping[int, Run]) -> dict[tuple[int, str], dict]:
    """The probes so far of the interrupted runs other than the references (``.partial.csv``), by
    (set, the run's 1-rank name): kept apart from the completed runs' probes, which every table uses."""
    found = {}
    for path in sorted(Path(results).glob("set*/*.partial.csv")):
        if not path.parent.name[3:].isdigit():      # not a set's folder
            continue
        set_, name = int(path.parent.name[3:]), path.name[:-len(".partial.csv")]
        base, _, ranks = name.rpartition("_r")
        name = base if base and ranks.isdigit() else name
        ref = refs.get(set_)
        if ref is None or Run(set_, ref.rung, ref.dt, ref.scheme).name != name:
            found[set_, name] = read_probes(path)
    return found


def pareto_front(points: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """The (wall time, error) points that no faster point beats in error, by increasing wall time."""
    front, best = [], math.inf
    for w, e in sorted(points):
        if e < best:
            front.append((w, e))
            best = e
    return front


def published_runs(rows: Sequence[dict]) -> list[dict]:
    """The rows of the study's own configuration (PUBLISHED_RUN: its refined mesh, Δt = 1 s, backward
    Euler), at any rank count: the ladder runs it on 2 ranks (its wall time is what that costs here)."""
    return [r for r in rows if (r["rung"], r["dt"], r["scheme"]) == PUBLISHED_RUN]


def plot_groups(runs: Sequence[dict]) -> dict[tuple[str, str, str, bool], list[dict]]:
    """The plot's point groups, (label, marker, colour, filled) → runs: fixed steps by scheme and Δt
    (backward Euler, BDF2 and their geometry-fixed-point variants), probe-controlled ones by scheme.
    Every run is in exactly one group."""
    groups: dict[tuple[str, str, str, bool], list[dict]] = {}
    colours = dict(zip(DTS, ("C0", "C1", "C2", "C3", "C4")))
    controlled = sorted({r["scheme"] for r in runs if scheme_parts(r["scheme"])[1] is not None})
    # the controlled schemes' colours are not the Δt colours of the fixed steps
    palette = {s: f"C{5 + i % 5}" for i, s in enumerate(controlled)}
    for r in runs:
        if r["scheme"] in palette:
            key = (f"{r['scheme']} (probe-controlled Δt)", "^", palette[r["scheme"]], True)
        else:
            marker = "o" if scheme_parts(r["scheme"])[0] == "backward_euler" else "s"
            fixed_point = r["scheme"] != scheme_parts(r["scheme"])[0]
            key = (f"Δt {r['dt']:g} s, {r['scheme']}", "D" if fixed_point else marker,
                   colours.get(r["dt"], "k"), r["scheme"] != "bdf2")
        groups.setdefault(key, []).append(r)
    return dict(sorted(groups.items(), key=lambda kv: kv[0][0]))


def plot_set(rows: Sequence[dict], set_: int, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5))
    mine = [r for r in rows if r["set"] == set_ and r.get("status") == "completed" and np.isfinite(r["rmse"])
            and not r["is_reference"]]
    for (label, marker, colour, filled), pts in plot_groups(mine).items():
        ax.loglog([r["wall_time_s"] for r in pts], [max(r["rmse"], 1e-3) for r in pts], marker,
                  color=colour, mfc=colour if filled else "none", label=label)
    for r in mine:
        ax.annotate(r["rung"], (r["wall_time_s"], max(r["rmse"], 1e-3)), fontsize=6, xytext=(2, 2),
                    textcoords="offset points")
    front = pareto_front([(r["wall_time_s"], max(r["rmse"], 1e-3)) for r in mine])
    if front:
        ax.step(*zip(*front), where="post", color="grey", lw=0.8, label="Pareto front")
    for r in published_runs(mine):
        ax.loglog(r["wall_time_s"], max(r["rmse"], 1e-3), "*", ms=16, color="k", mfc="none",
                  label=f"published: refined, Δt 1 s, BE ({r['ranks']} rank{'s' if r['ranks'] > 1 else ''})")
    ax.axhline(TARGET_RMSE, color="grey", ls="--", lw=0.8)
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("RMSE of ldf_pct against the reference [%-points]")
    ax.set_title(f"Set{set_}: speed versus error (mesh × Δt × scheme)")
    if mine:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _shown(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def cmd_report(expected: Sequence[Run], refs_all: Mapping[int, Run], args) -> dict:
    results, out = Path(args.results), Path(args.out or Path(args.results).parent)
    stats, probes = load_results(results)
    partial = partial_references(results, refs_all, probes)
    rows = error_rows(stats, probes, refs_all)
    tables = [t for s in SETS for t in mesh_table(stats, probes, s)]
    for s, ref in sorted(refs_all.items()):        # the same metric at the reference's own steps
        if (s, ref.name) in probes:
            tables += [t for t in mesh_table(stats, probes, s, ref.dt, ref.scheme, (ref.name, probes[s, ref.name]))
                       if t["rung"] != ref.rung]
    best, incomplete = cheapest_within([r for r in rows if r.get("status") == "completed"])
    missing, failed = missing_runs(expected, stats)
    out.mkdir(parents=True, exist_ok=True)
    (out / "space_time.md").write_text(report_md(rows, tables, refs_all, best, incomplete, missing, failed, partial,
                                                 convergence_lines(probes, refs_all)
                                                 + split_convergence_lines(probes, refs_all,
                                                                           partials=partial_runs(results, refs_all)),
                                                 _shown(results)))
    keys = ["set", "rung", "cells", "dofs", "dt", "scheme", "ranks", "status", "is_reference", "rmse", "max_err",
            "rmse_at5",
            "rmse_time_corrected", "wall_time_s", "peak_memory_mb", "steps", "newton_iterations", "linear_iterations", "segments", "host"]
    with open(out / "space_time.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    for s in sorted({r["set"] for r in rows}):
        plot_set(rows, s, out / f"space_time_set{s}.png")
    print(f"space_time: {len(rows)} runs reported, {len(missing)} missing; {out / 'space_time.md'}")
    return {"rows": rows, "tables": tables, "best": best, "missing": missing}


# ---------------------------------------------------------------- command line

def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python3 -m benchmarks.space_time", description=__doc__.splitlines()[0])
    p.add_argument("command", choices=("plan", "run", "report"))
    p.add_argument("--sets", type=int, nargs="+", default=list(SETS), choices=SETS)
    p.add_argument("--grid", action="store_true", help="the cross product of --levels, --dt, --schemes "
                   "and --ranks (default: each one's full list, 1 rank) instead of the default ladder "
                   "(LADDER and the reference's checks) filtered by them")
    p.add_argument("--levels", nargs="+", default=None,
                   help=f"rungs: refinement levels (hxt), R<k> (rim refined) and/or {', '.join(NAMED_RUNGS)}")
    p.add_argument("--dt", type=float, nargs="+", default=None)
    p.add_argument("--schemes", nargs="+", default=None, type=_scheme,
                   help=f"{', '.join(SCHEMES)}, or SCHEME{ADAPTIVE}TOL: probe-controlled steps at TOL %%-points")
    p.add_argument("--ranks", type=int, nargs="+", default=None)
    p.add_argument("--ref-level", default=str(REF_LEVEL), help="the reference's rung (default L8)")
    p.add_argument("--ref-dt", type=float, default=REF_DT, help="the reference's Δt (its first Δt if adaptive)")
    p.add_argument("--ref-scheme", type=_scheme, default=None,
                   help=f"the references' scheme (default: each set's, {REF_SCHEME} or REF_SCHEMES: "
                   + ", ".join(f"Set{k} {v}" for k, v in REF_SCHEMES.items()) + ")")
    p.add_argument("--only-reference", action="store_true", help="only the references of the sets")
    p.add_argument("--without-reference", action="store_true", help="the selected runs without the "
                   "references (which a run selection otherwise includes)")
    p.add_argument("--max-hours", type=float, default=0.0, help="leave out the runs estimated to take "
                   "longer (not the references); 0: none left out")
    p.add_argument("--work", default=str(WORK), help="run directories (fields, checkpoints: not committed)")
    p.add_argument("--results", default=str(RESULTS), help="the small committed outputs")
    p.add_argument("--out", default="", help="report folder (default: the parent of --results)")
    p.add_argument("--budget-minutes", type=float, default=0.0, help="0: no limit")
    p.add_argument("--partial", action="store_true", help="start the next run even if it does not fit "
                   "the budget; it is stopped (checkpointed) when the budget ends")
    p.add_argument("--grace-s", type=float, default=300.0, help="time left for a stopped run to write its "
                   "checkpoint and exit before it is killed; also kept free at the budget's end")
    p.add_argument("--checkpoint-steps", type=int, default=50)
    p.add_argument("--retry-failed", action="store_true")
    p.add_argument("--set", action="append", metavar="TABLE.KEY=VALUE",
                   help="extra scenario override for every run (e.g. time.end=6 for a smoke test)")
    return p


def selection(args) -> tuple[list[Run], int]:
    """The selected runs and the references' rank count: with ``--grid`` the cross product of the
    dimensions given (the reference on the most ranks given); else the default ladder with the
    given dimensions as filters, the references always included and on REF_RANKS (``--ranks 1``
    selects the 1-rank runs, not a second reference on 1 rank)."""
    if args.grid:
        ranks = args.ranks or [1]
        return plan(args.sets, args.levels or [*map(str, LEVELS), *PUBLISHED], args.dt or DTS,
                    args.schemes or SCHEMES, ranks, args.ref_level, args.ref_dt, args.only_reference,
                    args.ref_scheme), max(ranks)
    ref_ranks = REF_RANKS
    by_set = {s: reference_of(s, args.ref_level, args.ref_dt, ref_ranks, args.ref_scheme) for s in args.sets}
    if args.only_reference:
        return list(by_set.values()), ref_ranks
    runs = list(dict.fromkeys(r for s in args.sets for r in ladder([s], by_set[s])))
    refs = set(by_set.values())
    chosen = set(select(runs, rungs=args.levels, dts=args.dt, schemes=args.schemes, ranks=args.ranks))
    return [r for r in runs if r in chosen or r in refs], ref_ranks      # the references whatever the filters


def _scheme(value: str) -> str:
    try:
        scheme_parts(value)
    except SystemExit as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return value


def main(argv=None):
    args = parser().parse_args(argv)
    runs, ref_ranks = selection(args)
    refs = {reference_of(s, args.ref_level, args.ref_dt, ref_ranks, args.ref_scheme) for s in args.sets}
    if args.without_reference:
        if args.only_reference:
            raise SystemExit("space_time: --only-reference and --without-reference exclude each other")
        runs = [r for r in runs if r not in refs]
    if args.command == "plan":
        return cmd_plan(runs, refs, args)
    if args.command == "run":
        return cmd_run(runs, refs, args)
    return cmd_report(runs, {s: reference_of(s, args.ref_level, args.ref_dt, 1, args.ref_scheme)
                             for s in args.sets}, args)


if __name__ == "__main__":
    r = main()
    sys.exit(r if isinstance(r, int) else 0)
