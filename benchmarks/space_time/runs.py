"""The plan of the space–time ladder (pure: nothing here reads or writes a file but the mesh paths).

A run is one set (``scenarios/phalanx_set{n}_draft.toml``, ``BASE_SCENARIO``: the set on the draft
discretisation, with every setting a run's name stands for given by the run's overrides) on one mesh
rung — ``L<k>``: the generated mesh with ``geometry.refinement = k`` and ``algorithm = "hxt"`` (sizes
/ 2^(k/3), about 2^k × 1,605 cells; benchmarks/results/mesh_ladder.md), ``R<k>``: the same with the
probe's rim refined, ``shipped``: the draft's generated mesh (1,733 cells, what the phalanx scenarios
shipped with until issue 18 moved them to ``SHIPPED_RUN``), ``coarse``/``refined``: the published
meshes of data/meshes — with a fixed Δt and a scheme (``time.scheme``), or with probe-controlled
steps (scheme ``bdf2@TOL``: BDF2 whose step is chosen by the ldf_pct probe's error estimate at
tolerance TOL %-points, the step control of issue 17; ``bdf2@TOL,FTOL``: the fields' relative
estimate held to FTOL too, ``time.error_tolerance``), on R ranks. A scheme ending in ``+fp``
(``bdf2@0.05+fp``) solves each step's geometry with the step (``solver.geometry_iterations = 5``)
instead of lagging it at the step's start as the published scheme does (``geometry_iterations = 0``,
set explicitly for every other scheme).

The reference of each set is level 8 (236,803 cells) under probe control at 0.05 %-points, Set3's
with the geometry fixed point (``REF_SCHEMES``: its lagged steps stalled on fine meshes), and the
reference's checks in its scheme (on the largest of the ranks; it is the ladder's own run when that
is in the ladder, not a second one). Its convergence check is the run with half its resolution in
space and time: 3 levels coarser (2× the element sizes) and 2× every Δt — for a controlled run the
tolerance × 8, BDF2's local error growing as Δt³. With the runs 1 and 2 levels coarser at
tolerances × 2 and × 4 (``coarser``: space and time refined together) the report gives the observed
order of the differences and the Richardson projection of the reference's own error. Its time error
is measured apart on a cheap rung: the rung at the reference's tolerance and at / 8 and / 64, and the
fixed-step time ladder (``time_ladder``: every step halved exactly, which probe control does not do
where its cap and restarts set the steps). Every run also records the LDF integral itself (probe
``ldf``, ``LDF_PROBE``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

ROOT = Path(__file__).resolve().parents[2]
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
# a scheme "…+fp": the step's geometry (updated motion) solved with the step by a fixed point of at most
# FIXED_POINT_ITERATIONS re-solves (solver.geometry_iterations), instead of lagged at the step's start as
# the published scheme does (benchmarks/results/geometry_fixed_point/README.md)
FIXED_POINT, FIXED_POINT_ITERATIONS = "+fp", 5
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
FINE_TIME_LADDER_SETS = (3,)            # the sets whose ladder has the refined rung's too
TIME_LADDER_SOLVER = ("solver.rtol=1e-9", "solver.stol=1e-9")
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
# (tests/benchmark_space_time/test_runs.py checks that the scenarios and this run are the same configuration)
SHIPPED_RUN = ("refined", 1.0, "bdf2@0.05+fp", 2)
SHIPPED_SOLVER = ("solver.rtol=1e-7", "solver.stol=1e-7", "solver.refactor_dt_ratio=5.0")
# Every run outside the time ladders solves Newton as the references did (rtol = stol = 1e-7, a kept
# preconditioner rebuilt when Δt changes 5×), set explicitly so that the scenarios' defaults (the core's
# rtol 1e-9, stol 1e-8 since the references ran) do not change what a run's name means; a --set wins.
# Set1's L9 ran before this, at the core's defaults: against 1e-7 that moves L3 by 0.03 %-points RMS
# (findings, twenty-third try).
LADDER_SOLVER = SHIPPED_SOLVER
QUICK_RUN = ("R3", 1.0, "bdf2@0.05+fp", 2)      # scenarios/phalanx_set{n}_quick.toml
PUBLISHED_RUN = ("refined", 1.0, "backward_euler")      # the study's configuration
# the LDF integral itself (∫_LDF |ε_b(v_b − v_s)| dV [m⁴/s]): a run whose steps miss t = 5 s reports
# ldf_pct relative to its first output after it; this probe lets the report renormalise at 5 s
LDF_PROBE = 'probes.ldf={quantity="q_b_norm", region="LDF", reduce="integral"}'
RIM_EDGE_M = 0.25e-3           # m: the R<k> rungs' size_edge before the refinement's scaling (= size_probe / 2,
                               # the rim ladder of benchmarks/results/mesh_ladder.md)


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
    """The ``--set`` overrides of ``run``: for a time-ladder run the user's, then TIME_LADDER_SOLVER (it
    wins over a --set Newton tolerance); for any other run LADDER_SOLVER, then the user's (they win)."""
    in_ladder = run.rung in TIME_LADDERS and run in time_ladder(run, run.rung)
    return [*extra, *TIME_LADDER_SOLVER] if in_ladder else [*LADDER_SOLVER, *extra]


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
