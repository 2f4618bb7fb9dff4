"""Calibration against LDF recordings: ``poroframe calibrate CALIBRATION.toml``.

A calibration names a base scenario, the parameters to fit (scenario keys, bounds, log scale
for permeabilities), the target — the median and quartiles of the ``ldf_pct`` signal (% of basal
flow) across a group of recordings (all, men, women, or the recordings of listed subjects) in a
folder in the format of ``data/ldf`` —, the objective and the optimiser.

Objective: the residuals r_k = (s(t_k) − m(t_k)) / w_k on the recordings' 0.5 s grid over the
window [start, end] (s from the first load ramp), s the simulated probe, m the target median;
w_k = 1 (``rmse``: the RMSE in %-points) or w_k = IQR_k / mean(IQR) (``iqr_weighted``: times where
subjects disagree count less; still in %-points on average). Least squares minimises Σ r_k².

Parameters are optimised in normalised coordinates z ∈ [0, 1] over their bounds (in log10 for
``log = true``). Optimisers (scipy.optimize): ``least_squares`` (bounded trust-region reflective,
from the initial values), ``multistart`` (least squares from the initial point and ``starts``
scrambled Sobol points, the best kept), ``differential_evolution`` (global, then polished by least
squares). The Jacobian is forward differences of step ``fd_step`` (a fraction of each range),
its columns run in parallel with the point itself (``jobs`` runs at once).

Resumable: every evaluation is a results directory ``evals/NNNNN`` with its point in
``evals/NNNNN.json``; the optimisers are deterministic, so a calibration started again replays
the finished evaluations from disk and runs only the missing ones. A failed evaluation (failed
solve, refused value) is recorded and costs a penalty residual of ``PENALTY`` %-points.

Uncertainty (at the optimum, linearised): cov(θ) = s² (JᵀJ)⁻¹ (1 + ρ)/(1 − ρ), with θ the
parameters in their transformed units (log10 for log parameters), J = ∂r/∂θ, s² = Σr²/(n − p) and
ρ the lag-1 autocorrelation of the residuals — the residuals of a smooth model against a smooth
median are strongly correlated in time, and the factor (1 + ρ)/(1 − ρ) (AR(1) effective sample
size) keeps n = 1,500 grid points from pretending to be 1,500 independent observations.
Identifiability: the Jacobian over *all* listed parameters (fitted and fixed) at the optimum; its
singular values and vectors (flat directions), the correlation matrix, and per parameter the RMS
change of the curve over its whole range and the standard error it would have if fitted. A
parameter is *determined* when its 95 % interval is narrower than half its range
(1.96·SE < 0.25 in normalised units). Parameters can be fixed by hand (``fixed = true``) or from a
sensitivity result (``fix_from``: an indices.csv; index below ``fix_below``).

Outputs: ``parameters.csv``, ``fit.json``, ``fit_metrics.csv`` (RMSE, fraction of the time inside
the IQR band, ischaemia and hyperaemia errors per cycle; the fit, the initial point and the
``compare`` scenarios), ``evaluations.csv``, ``fit.png`` and ``fitted.toml`` (the base scenario
with the fitted values, ready for ``poroframe run``).
"""

from __future__ import annotations

import csv
import json
import math
import os
import threading
import time as _time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from poroframe_ldf import experiment
from poroframe.core import scenario as sc
from poroframe.studies.batch import message_of, run_point, status_of, wall_of
from poroframe.errors import ScenarioError
from poroframe.run.output import atomic_write
from poroframe.core.parameter import REQUIRED, Parameter, validate_table

CALIBRATION = (
    Parameter("name", "-", REQUIRED, "name of the calibration (default results directory)", str),
    Parameter("scenario", "-", REQUIRED, "base scenario file, relative to the calibration file", str),
    Parameter("data", "-", REQUIRED, "folder of LDF recordings (index.csv + one CSV per recording), "
              "relative to the calibration file", str),
    Parameter("group", "-", "all", "recordings of the target (ignored when subjects are listed)", str,
              choices=tuple(experiment.GROUPS)),
    Parameter("probe", "-", "ldf_pct", "simulated probe compared with the recordings' % of basal flow", str),
    Parameter("start", "s", 0.0, "window start (time from the first load ramp)", float),
    Parameter("end", "s", math.inf, "window end (default: the end of the simulated protocol)", float),
    Parameter("objective", "-", "rmse", "residual weights", str, choices=("rmse", "iqr_weighted")),
    Parameter("optimiser", "-", "least_squares", "scipy.optimize method", str,
              choices=("least_squares", "multistart", "differential_evolution")),
    Parameter("starts", "-", 4, "multistart: Sobol starting points besides the initial one", int, 1, 1000),
    Parameter("max_iterations", "-", 30, "least squares: most evaluations of the residuals "
              "(Jacobians not counted)", int, 1, 100000),
    Parameter("population", "-", 8, "differential evolution: population per parameter", int, 2, 1000),
    Parameter("generations", "-", 10, "differential evolution: most generations", int, 1, 100000),
    Parameter("tolerance", "-", 1e-3, "least squares: relative change of the cost and of the "
              "parameters that stops it", float, 1e-12, 1.0),
    Parameter("fd_step", "-", 0.02, "finite-difference step, fraction of each (transformed) range",
              float, 1e-6, 0.5),
    Parameter("jobs", "-", 2, "runs at once on this machine (0: one by one in this process)", int, 0, 1024),
    Parameter("ranks", "-", 1, "MPI ranks per run", int, 1, 4096),
    Parameter("seed", "-", 1, "seed of the Sobol starts and of differential evolution", int, 0, None),
    Parameter("fix_from", "-", "", "sensitivity indices.csv (relative to this file): parameters whose "
              "index is below fix_below stay at their initial value", str),
    Parameter("fix_index", "-", "ST", "column of fix_from compared with fix_below (ST, S1, ST_pce…; "
              "METHOD:COLUMN picks the rows of one method in benchmarks/results/sensitivity.csv)", str),
    Parameter("fix_below", "-", 0.02, "fix a parameter whose index is below this", float, 0.0, 1.0),
)
CALIBRATION_EXTRA = ("set", "subjects", "compare")
PARAMETER = (
    Parameter("key", "-", REQUIRED, "scenario key, dotted (phases.solid.E)", str),
    Parameter("minimum", "unit of the key", REQUIRED, "lower bound", float),
    Parameter("maximum", "unit of the key", REQUIRED, "upper bound", float),
    Parameter("initial", "unit of the key", math.nan, "initial value (default: the scenario's)", float),
    Parameter("log", "-", False, "fit log10 of the value (permeabilities)", bool),
    Parameter("fixed", "-", False, "keep at the initial value (still analysed for identifiability)", bool),
)
PENALTY = 1000.0                    # %-points: the residual of a failed evaluation
DETERMINED = 0.25                   # 1.96·SE below this fraction of the range: determined


@dataclass(frozen=True)
class Calibration:
    source: Path
    table: dict
    scenario: Path
    sets: tuple[str, ...]
    data: Path
    subjects: tuple[str, ...]
    compare: tuple[Path, ...]
    parameters: tuple[dict, ...]         # name, key, minimum, maximum, initial, log, fixed

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p["name"] for p in self.parameters)

    @property
    def free(self) -> tuple[int, ...]:
        return tuple(i for i, p in enumerate(self.parameters) if not p["fixed"])


@dataclass(frozen=True)
class Target:
    label: str
    recordings: int
    t: np.ndarray            # s from the first load ramp (the window)
    median: np.ndarray       # % of basal
    q25: np.ndarray
    q75: np.ndarray
    levels: dict             # "ischaemia 1" … "hyperaemia 4": median over the recordings [%]


# ----------------------------------------------------------------------------- input
def load(path: Path, registry=None) -> Calibration:
    path = Path(path)
    where = str(path)
    raw = sc.read_toml(path)
    for key in raw:
        if key not in ("calibration", "parameters"):
            raise ScenarioError(where, key, "unknown table; allowed: calibration, parameters")
    table = validate_table(CALIBRATION, raw.get("calibration", {}), where, "calibration", extra=CALIBRATION_EXTRA)
    sets = table.get("set", [])
    if not isinstance(sets, list) or not all(isinstance(s, str) and "=" in s for s in sets):
        raise ScenarioError(where, "calibration.set", "expected a list of \"TABLE.KEY=VALUE\" strings")
    subjects = table.get("subjects", [])
    if not isinstance(subjects, list) or not all(isinstance(s, str) for s in subjects):
        raise ScenarioError(where, "calibration.subjects", "expected a list of subject ids as strings (\"008\")")
    compare = table.get("compare", [])
    if not isinstance(compare, list) or not all(isinstance(s, str) for s in compare):
        raise ScenarioError(where, "calibration.compare", "expected a list of scenario files")
    compare = [(path.parent / c).resolve() for c in compare]
    for c in compare:
        if not c.is_file():
            raise ScenarioError(where, "calibration.compare", f"no such scenario file: {c}")
    scenario = (path.parent / table["scenario"]).resolve()
    if not scenario.is_file():
        raise ScenarioError(where, "calibration.scenario", f"no such scenario file: {scenario}")
    data = (path.parent / table["data"]).resolve()
    if not (data / "index.csv").is_file():
        raise ScenarioError(where, "calibration.data", f"{data} holds no index.csv: not a folder of LDF recordings")
    with open(data / "index.csv", newline="") as f:
        known = sorted({row["subject"] for row in csv.DictReader(f)})
    missing = [s for s in subjects if s not in known]
    if missing:
        raise ScenarioError(where, "calibration.subjects",
                            f"no recordings of {', '.join(missing)} in {data}; subjects: {', '.join(known)}")
    if not raw.get("parameters"):
        raise ScenarioError(where, "parameters", "no parameter: add [parameters.NAME] key/minimum/maximum")
    parameters = []
    for name, p in raw["parameters"].items():
        p = validate_table(PARAMETER, p, where, f"parameters.{name}")
        if not p["minimum"] < p["maximum"] or (p["log"] and p["minimum"] <= 0):
            raise ScenarioError(where, f"parameters.{name}", "needs minimum < maximum (and > 0 with log)")
        parameters.append(dict(p, name=name))
    if table["fix_from"]:
        parameters = _fix_from(path, table, parameters)
    if all(p["fixed"] for p in parameters):
        raise ScenarioError(where, "parameters", "every parameter is fixed: nothing to fit")
    cal = Calibration(path, table, scenario, tuple(sets), data, tuple(subjects), tuple(compare), tuple(parameters))
    return _with_initial(cal, registry)


def _fix_from(path: Path, table: dict, parameters: list[dict]) -> list[dict]:
    source = (path.parent / table["fix_from"]).resolve()
    try:
        with open(source, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        raise ScenarioError(str(path), "calibration.fix_from", f"cannot read {source}: {e}") from e
    method, _, column = table["fix_index"].rpartition(":")
    index = {}
    for r in rows:
        if r.get(column) not in (None, "") and (not method or r.get("method") == method):
            index.setdefault(r["parameter"], float(r[column]))
    if not index:
        raise ScenarioError(str(path), "calibration.fix_index", f"{source} has no values in column {column!r}"
                            + (f" for method {method!r}" if method else ""))
    out = []
    for p in parameters:
        if p["name"] in index and index[p["name"]] < table["fix_below"]:
            p = dict(p, fixed=True, fixed_by=f"{column} = {index[p['name']]:.3g} < {table['fix_below']:g} in {source.name}")
        out.append(p)
    return out


def _with_initial(cal: Calibration, registry) -> Calibration:
    """Fill each missing initial value from the scenario (validated through a load)."""
    from poroframe.core.plugin import load_registry
    from poroframe.studies.sensitivity import scenario_value

    scenario = sc.load(cal.scenario, registry or load_registry(), list(cal.sets))
    params = []
    for p in cal.parameters:
        if math.isnan(p["initial"]):
            value = scenario_value(scenario, p["key"])
            if value is None:
                raise ScenarioError(str(cal.source), f"parameters.{p['name']}.initial",
                                    f"{p['key']} has no numeric value in the scenario; give initial")
            p = dict(p, initial=value)
        if not p["minimum"] <= p["initial"] <= p["maximum"]:
            raise ScenarioError(str(cal.source), f"parameters.{p['name']}",
                                f"initial value {p['initial']:g} outside [{p['minimum']:g}, {p['maximum']:g}]")
        params.append(p)
    raw_time = scenario.raw.get("time", {})
    end = raw_time.get("end", math.inf) - raw_time.get("stabilisation", 0.0)
    table = dict(cal.table, protocol_end=end)
    return Calibration(cal.source, table, cal.scenario, cal.sets, cal.data, cal.subjects, cal.compare, tuple(params))


def target(cal: Calibration) -> Target:
    """The median and quartiles of the selected recordings over the window."""
    recordings = experiment.read(cal.data)
    if cal.subjects:
        chosen = [r for r in recordings if r.subject in cal.subjects]
        label = "subject " + ", ".join(cal.subjects)
    else:
        chosen = [r for r in recordings if r.sex in experiment.GROUPS[cal.table["group"]]]
        label = cal.table["group"]
    t = experiment.grid(chosen)
    end = min(cal.table["end"], cal.table["protocol_end"], t[-1])
    t = t[(t >= cal.table["start"]) & (t <= end)]
    if len(t) < 10:
        raise ScenarioError(str(cal.source), "calibration.start", f"the window [{cal.table['start']:g}, {end:g}] s "
                            "holds fewer than 10 samples of the recordings")
    values = np.array([np.interp(t, r.time, r.pct) for r in chosen])
    q25, q50, q75 = np.percentile(values, [25, 50, 75], axis=0)
    levels = _target_levels(chosen, t[0], t[-1])
    for name in list(levels):       # and the same levels of the median curve itself
        kind, c = name.split()
        levels[f"{name} of the median curve"] = (experiment.ischaemia if kind == "ischaemia" else
                                                 experiment.hyperaemia)(t, q50, int(c) - 1)
    return Target(label, len(chosen), t, q50, q25, q75, levels)


def _target_levels(recordings, start: float, end: float) -> dict:
    out = {}
    for c in range(4):
        if experiment.HOLDS[c][0] >= start and experiment.HOLDS[c][1] <= end:
            out[f"ischaemia {c + 1}"] = float(np.median([experiment.ischaemia(r.time, r.pct, c) for r in recordings]))
        if experiment.RELEASES[c][0] >= start and experiment.RELEASES[c][0] + 60.0 <= end:   # the peak comes early
            out[f"hyperaemia {c + 1}"] = float(np.median([experiment.hyperaemia(r.time, r.pct, c) for r in recordings]))
    return out


# ----------------------------------------------------------------------------- coordinates
def _spans(cal: Calibration) -> tuple[np.ndarray, np.ndarray]:
    lo = np.array([math.log10(p["minimum"]) if p["log"] else p["minimum"] for p in cal.parameters])
    hi = np.array([math.log10(p["maximum"]) if p["log"] else p["maximum"] for p in cal.parameters])
    return lo, hi - lo


def to_values(cal: Calibration, z: Sequence[float]) -> np.ndarray:
    """Parameter values [their units] of normalised coordinates z ∈ [0, 1]."""
    lo, span = _spans(cal)
    theta = lo + np.asarray(z, dtype=float) * span
    return np.array([10.0 ** t if p["log"] else t for t, p in zip(theta, cal.parameters)])


def to_z(cal: Calibration, values: Sequence[float]) -> np.ndarray:
    lo, span = _spans(cal)
    theta = np.array([math.log10(v) if p["log"] else v for v, p in zip(values, cal.parameters)])
    return (theta - lo) / span


def weights(cal: Calibration, tg: Target) -> np.ndarray:
    if cal.table["objective"] == "rmse":
        return np.ones_like(tg.t)
    iqr = tg.q75 - tg.q25
    return np.maximum(iqr / np.mean(iqr), 0.1)


# ----------------------------------------------------------------------------- evaluations
class Evaluations:
    """Runs of the model at points z (all parameters), cached on disk and in memory, ``jobs`` at a
    time; thread-safe (multi-start runs its starts in threads)."""

    def __init__(self, cal: Calibration, out: Path, tg: Target, registry=None):
        self.cal, self.out, self.tg, self.registry = cal, out, tg, registry
        self.w = weights(cal, tg)
        self.lock = threading.Lock()
        self.pool = ThreadPoolExecutor(max(cal.table["jobs"], 1))
        self.futures: dict[tuple, Future] = {}
        self.index: dict[tuple, int] = {}
        (out / "evals").mkdir(parents=True, exist_ok=True)
        for f in sorted((out / "evals").glob("*.json")):
            point = json.loads(f.read_text())
            self.index[tuple(point["z"])] = int(f.stem)

    @staticmethod
    def key(z) -> tuple:
        return tuple(float(v) for v in np.clip(z, 0.0, 1.0))

    def sets(self, z) -> list[str]:
        return list(self.cal.sets) + [f"{p['key']}={float(v)!r}" for p, v in zip(self.cal.parameters, to_values(self.cal, z))]

    def submit(self, z) -> Future:
        key = self.key(z)
        with self.lock:
            if key in self.futures:
                return self.futures[key]
            if key not in self.index:
                i = max(self.index.values(), default=-1) + 1
                self.index[key] = i
                atomic_write(self.out / "evals" / f"{i:05d}.json", json.dumps(
                    {"z": list(key), "values": dict(zip(self.cal.names, map(float, to_values(self.cal, key))))}) + "\n")
            run_dir = self.out / "evals" / f"{self.index[key]:05d}"
            if self.cal.table["jobs"] == 0 or status_of(run_dir) in ("completed", "failed"):
                future: Future = Future()
                future.set_result(self._run(key, run_dir))
            else:
                future = self.pool.submit(self._run, key, run_dir)
            self.futures[key] = future
            return future

    def _run(self, key, run_dir: Path) -> Path:
        run_point(self.cal.scenario, self.sets(key), run_dir, in_process=self.cal.table["jobs"] == 0,
                  ranks=self.cal.table["ranks"], registry=self.registry)
        return run_dir

    def run_dir(self, z) -> Path:
        return self.submit(z).result()

    def residuals(self, z) -> np.ndarray:
        """r_k = (s(t_k) − m(t_k)) / w_k [%-points]; PENALTY everywhere if the run failed."""
        return residuals_of(self.run_dir(z), self.cal, self.tg, self.w)

    def rows(self) -> list[dict]:
        out = []
        for key, i in sorted(self.index.items(), key=lambda kv: kv[1]):
            run_dir = self.out / "evals" / f"{i:05d}"
            status = status_of(run_dir) or "missing"
            rmse = (float(np.sqrt(np.mean(residuals_of(run_dir, self.cal, self.tg, self.w) ** 2)))
                    if status == "completed" else math.nan)
            out.append({"index": i, **dict(zip(self.cal.names, map(float, to_values(self.cal, key)))),
                        "objective_rms": rmse, "status": status,
                        "message": "" if status == "completed" else message_of(run_dir)[-300:].replace("\n", " ")})
        return out


def simulated(run_dir: Path, probe: str) -> tuple[np.ndarray, np.ndarray]:
    """(time from the first load ramp [s], probe values) of a completed run."""
    from poroframe.run.output import read_csv

    header, data = read_csv(Path(run_dir) / "probes.csv")
    if probe not in header:
        raise ScenarioError(str(run_dir), "calibration.probe", f"no probe {probe!r}; probes: {', '.join(header[1:])}")
    shift = sc.read_toml(Path(run_dir) / "scenario.toml").get("time", {}).get("stabilisation", 0.0)
    t, y = data[:, 0] - shift, data[:, header.index(probe)]
    ok = np.isfinite(y)
    return t[ok], y[ok]


def residuals_of(run_dir: Path, cal: Calibration, tg: Target, w: np.ndarray) -> np.ndarray:
    if status_of(run_dir) != "completed":
        return np.full(len(tg.t), PENALTY)
    t, y = simulated(run_dir, cal.table["probe"])
    return (np.interp(tg.t, t, y) - tg.median) / w


# ----------------------------------------------------------------------------- optimisers
def jacobian(ev: Evaluations, z: np.ndarray, columns: Sequence[int], r0: np.ndarray | None = None) -> np.ndarray:
    """Forward differences ∂r/∂z_j (backward where z_j + h > 1), the columns run in parallel."""
    h = ev.cal.table["fd_step"]
    points = []
    for j in columns:
        zj = np.array(z, dtype=float)
        step = h if zj[j] + h <= 1.0 else -h
        zj[j] += step
        points.append((zj, step))
    for zj, _ in points:
        ev.submit(zj)
    r0 = ev.residuals(z) if r0 is None else r0
    return np.column_stack([(ev.residuals(zj) - r0) / step for zj, step in points])


def least_squares_from(ev: Evaluations, z_start: np.ndarray) -> dict:
    """Bounded least squares over the free parameters from ``z_start`` (all parameters)."""
    from scipy.optimize import least_squares

    free = ev.cal.free
    n = len(ev.tg.t)
    h = ev.cal.table["fd_step"]

    def full(x):
        z = np.array(z_start, dtype=float)
        z[list(free)] = x
        return z

    def fun(x):
        z = full(x)
        ev.submit(z)                # first: the optimiser needs it before anything else
        for j in free if ev.cal.table["jobs"] > 0 else ():   # the Jacobian's points alongside (speculative)
            zj = z.copy()
            zj[j] += h if zj[j] + h <= 1.0 else -h
            ev.submit(zj)
        return ev.residuals(z) / math.sqrt(n)

    def jac(x):
        z = full(x)
        return jacobian(ev, z, free) / math.sqrt(n)

    tol = ev.cal.table["tolerance"]
    x0 = np.clip(np.asarray(z_start, dtype=float)[list(free)], 0.0, 1.0)
    r = least_squares(fun, x0, jac=jac, bounds=(0.0, 1.0), method="trf", x_scale=1.0,
                      ftol=tol, xtol=tol, gtol=tol, max_nfev=ev.cal.table["max_iterations"])
    return {"z": full(r.x), "rms": float(math.sqrt(2.0 * r.cost)), "nfev": int(r.nfev),
            "njev": int(r.njev or 0), "status": int(r.status), "message": str(r.message),
            "start": list(map(float, z_start))}


def optimise(ev: Evaluations) -> tuple[dict, list[dict]]:
    """(best result, every start's result)."""
    cal = ev.cal
    z0 = to_z(cal, [p["initial"] for p in cal.parameters])
    method = cal.table["optimiser"]
    if method == "least_squares":
        r = least_squares_from(ev, z0)
        return r, [r]
    if method == "multistart":
        from scipy.stats import qmc

        free = list(cal.free)
        sobol = qmc.Sobol(len(free), scramble=True, seed=cal.table["seed"]).random(cal.table["starts"])
        starts = [z0]
        for s in sobol:
            z = z0.copy()
            z[free] = s
            starts.append(z)
        with ThreadPoolExecutor(len(starts)) as pool:
            results = list(pool.map(lambda z: least_squares_from(ev, z), starts))
        return min(results, key=lambda r: r["rms"]), results
    # differential evolution over the free parameters, then least squares from its best point
    from scipy.optimize import differential_evolution

    free = list(cal.free)

    def full(x):
        z = z0.copy()
        z[free] = x
        return z

    def cost(x):
        return float(np.mean(ev.residuals(full(x)) ** 2))

    def workers(f, xs):
        xs = list(xs)
        for x in xs:
            ev.submit(full(x))
        return [f(x) for x in xs]

    de = differential_evolution(cost, [(0.0, 1.0)] * len(free), popsize=cal.table["population"],
                                maxiter=cal.table["generations"], seed=cal.table["seed"], polish=False,
                                updating="deferred", workers=workers, init="sobol", x0=z0[free])
    r = least_squares_from(ev, full(de.x))
    r["global"] = {"method": "differential_evolution", "rms": float(math.sqrt(de.fun)), "nfev": int(de.nfev),
                   "z": list(map(float, full(de.x)))}
    return r, [r]


# ----------------------------------------------------------------------------- analysis
def uncertainty(cal: Calibration, r: np.ndarray, J_z: np.ndarray, columns: Sequence[int]) -> dict:
    """Linearised covariance of the parameters ``columns`` (transformed units) from the
    residuals ``r`` and their Jacobian ``J_z`` (∂r/∂z over those columns)."""
    _, span = _spans(cal)
    J = J_z / span[list(columns)]
    n, p = J.shape
    rho = float(np.clip(np.corrcoef(r[:-1], r[1:])[0, 1], 0.0, 0.999)) if n > 2 and np.std(r) > 0 else 0.0
    inflation = (1.0 + rho) / (1.0 - rho)
    s2 = float(np.sum(r ** 2) / max(n - p, 1))
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    tiny = sv <= sv[0] * 1e-10
    inv_sv2 = np.where(tiny, np.inf, 1.0 / np.where(tiny, 1.0, sv) ** 2)
    with np.errstate(invalid="ignore"):
        cov = (Vt.T * inv_sv2) @ Vt * s2 * inflation if not tiny.any() else np.full((p, p), np.inf)
    se = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    Uz, svz, Vtz = np.linalg.svd(J_z / math.sqrt(n), full_matrices=False)
    return {"n": n, "rho_lag1": rho, "n_effective": n / inflation, "s": math.sqrt(s2), "cov": cov, "se": se,
            "corr": corr, "singular_values_pct_per_range": svz, "singular_vectors": Vtz}


def metrics(t: np.ndarray, y: np.ndarray, tg: Target, w: np.ndarray) -> dict:
    """Fit metrics of a curve (time from the first load [s], % of basal) against the target."""
    s = np.interp(tg.t, t, y)
    out = {"rmse_pct_points": float(np.sqrt(np.mean((s - tg.median) ** 2))),
           "weighted_rmse_pct_points": float(np.sqrt(np.mean(((s - tg.median) / w) ** 2))),
           "fraction_in_iqr": float(np.mean((s >= tg.q25) & (s <= tg.q75)))}
    for name, level in tg.levels.items():
        kind, c, *of_median = name.split(maxsplit=2)
        sim = (experiment.ischaemia if kind == "ischaemia" else experiment.hyperaemia)(t, y, int(c) - 1)
        if of_median:
            out[f"{kind}_{c}_error_vs_median_curve_pct_points"] = sim - level
        else:
            out[f"{kind}_{c}_pct"] = sim
            out[f"{kind}_{c}_error_pct_points"] = sim - level
    return out


def execute(path: Path, out: Path | None = None, registry=None, quiet: bool = False) -> dict:
    from poroframe.core.plugin import load_registry

    registry = registry or load_registry()
    cal = load(path, registry)
    tg = target(cal)
    out = Path(out) if out else Path("results") / cal.table["name"]
    out.mkdir(parents=True, exist_ok=True)
    _check_same(out, cal)
    t0 = _time.perf_counter()
    ev = Evaluations(cal, out, tg, registry)
    before = len(ev.index)
    if not quiet:
        print(f"poroframe calibrate: {cal.table['optimiser']} of {', '.join(cal.names[i] for i in cal.free)} "
              f"against the median of {tg.recordings} recordings ({tg.label}), {len(tg.t)} samples over "
              f"[{tg.t[0]:g}, {tg.t[-1]:g}] s; {len(ev.index)} evaluations on disk", flush=True)
    try:
        best, starts = optimise(ev)
        z = best["z"]
        r = ev.residuals(z)
        J_all = jacobian(ev, z, list(range(len(cal.parameters))), r)
        compare_dirs = _run_compare(cal, out, registry)
        z0 = to_z(cal, [p["initial"] for p in cal.parameters])
        ev.run_dir(z0)
    finally:
        ev.pool.shutdown(wait=True)
    wall = _time.perf_counter() - t0
    with open(out / "sessions.csv", "a") as f:        # the wall time of every invocation, summed in the report
        if f.tell() == 0:
            f.write("started_utc,wall_s,evaluations_on_disk_before,evaluations_after\n")
        f.write(f"{_time.strftime('%Y-%m-%dT%H:%M:%SZ', _time.gmtime(_time.time() - wall))},{wall:.1f},"
                f"{before},{len(ev.index)}\n")
    return report(cal, out, tg, ev, best, starts, r, J_all, z0, compare_dirs, wall, registry)


def _check_same(out: Path, cal: Calibration) -> None:
    """A calibration directory serves one calibration: its points mean nothing for another."""
    stamp = {"scenario": sc.dumps(sc.read_toml(cal.scenario)), "set": list(cal.sets),
             "parameters": [{k: p[k] for k in ("name", "key", "minimum", "maximum", "log")} for p in cal.parameters],
             "probe": cal.table["probe"]}
    text = json.dumps(stamp, indent=1, sort_keys=True) + "\n"
    f = out / "calibration.json"
    if f.exists() and f.read_text() != text:
        raise ScenarioError(str(out), "", "this directory holds the evaluations of another calibration (scenario, "
                            "set, parameter keys or bounds differ): use another --out")
    if not f.exists():
        atomic_write(f, text)


def _run_compare(cal: Calibration, out: Path, registry) -> list[Path]:
    """Run the ``compare`` scenarios in the calibration's configuration (its ``set``)."""
    jobs = cal.table["jobs"]
    dirs = [out / "compare" / c.stem for c in cal.compare]
    with ThreadPoolExecutor(max(jobs, 1)) as pool:
        list(pool.map(lambda c, d: run_point(c, list(cal.sets), d, in_process=jobs == 0, ranks=cal.table["ranks"],
                                             registry=registry), cal.compare, dirs))
    return dirs


def report(cal, out, tg, ev, best, starts, r, J_all, z0, compare_dirs, wall, registry) -> dict:
    free = list(cal.free)
    values = to_values(cal, best["z"])
    unc = uncertainty(cal, r, J_all[:, free], free)
    unc_all = uncertainty(cal, r, J_all, range(len(cal.parameters)))
    n = len(tg.t)
    _, span = _spans(cal)
    rows = []
    for i, p in enumerate(cal.parameters):
        k = free.index(i) if i in free else None
        se = float(unc["se"][k]) if k is not None else math.nan
        se_if_free = float(unc_all["se"][i])
        theta = math.log10(values[i]) if p["log"] else values[i]
        lo, hi = (theta - 1.96 * se, theta + 1.96 * se) if k is not None else (math.nan, math.nan)
        back = (lambda v: 10.0 ** v) if p["log"] else (lambda v: v)
        clipped = bool(back(lo) < p["minimum"] or back(hi) > p["maximum"])
        rel = (se if k is not None else se_if_free) / span[i]
        rows.append({
            "parameter": p["name"], "key": p["key"], "fitted": k is not None, "value": float(values[i]),
            "initial": p["initial"], "minimum": p["minimum"], "maximum": p["maximum"], "log": p["log"],
            "se" + ("_log10" if p["log"] else ""): se,
            "ci95_low": max(back(lo), p["minimum"]), "ci95_high": min(back(hi), p["maximum"]),
            "ci95_clipped_to_bounds": clipped,
            "at_bound": bool(k is not None and min(best["z"][i], 1 - best["z"][i]) < 1e-3),
            "se_if_fitted_with_all": se_if_free,
            "curve_rms_change_over_range_pct_points": float(np.linalg.norm(J_all[:, i]) / math.sqrt(n)),
            "determined": bool(1.96 * rel < DETERMINED),
            "fixed_by": p.get("fixed_by", "fixed = true" if p["fixed"] else ""),
        })
    w = ev.w
    curves = {"fit": simulated(ev.run_dir(best["z"]), cal.table["probe"]),
              "initial": simulated(ev.run_dir(z0), cal.table["probe"]) if status_of(ev.run_dir(z0)) == "completed" else None}
    for d in compare_dirs:
        curves[d.name] = simulated(d, cal.table["probe"]) if status_of(d) == "completed" else None
    metric_rows = [{"model": name, **metrics(*curve, tg, w)} for name, curve in curves.items() if curve is not None]
    evaluations = ev.rows()
    summary = {
        "calibration": str(cal.source), "target": {"label": tg.label, "recordings": tg.recordings,
                                                   "window_s": [float(tg.t[0]), float(tg.t[-1])], "samples": n,
                                                   "levels": tg.levels},
        "objective": cal.table["objective"], "optimiser": cal.table["optimiser"], "jobs": cal.table["jobs"],
        "objective_rms_pct_points": best["rms"], "result": {k: v for k, v in best.items() if k != "z"},
        "starts": [{k: v for k, v in s.items() if k != "z"} | {"values": dict(zip(cal.names, map(float, to_values(cal, s["z"]))))}
                   for s in starts],
        "parameters": rows, "correlation": _matrix([cal.names[i] for i in free], unc["corr"]),
        "residuals": {"n": n, "rho_lag1": unc["rho_lag1"], "n_effective": unc["n_effective"], "s_pct_points": unc["s"]},
        "identifiability": {
            "parameters": list(cal.names),
            "singular_values_pct_points_per_range": list(map(float, unc_all["singular_values_pct_per_range"])),
            "singular_vectors": [dict(zip(cal.names, map(float, v))) for v in unc_all["singular_vectors"]],
            "correlation_all": _matrix(list(cal.names), unc_all["corr"]),
            "flat": [dict(zip(cal.names, map(float, v))) for s, v in zip(unc_all["singular_values_pct_per_range"],
                                                                         unc_all["singular_vectors"])
                     if s < 0.01 * unc_all["singular_values_pct_per_range"][0]]},
        "metrics": metric_rows,
        "evaluations": len(evaluations), "failed_evaluations": sum(e["status"] != "completed" for e in evaluations),
        "wall_s": round(wall, 1), "wall_s_all_sessions": round(_sessions_wall(out), 1),
        "run_wall_s": round(sum(wall_of(out / "evals" / f"{e['index']:05d}") for e in evaluations), 1),
        "out": str(out),
    }
    _write_rows(out / "parameters.csv", rows)
    _write_rows(out / "fit_metrics.csv", metric_rows)
    _write_rows(out / "evaluations.csv", evaluations)
    (out / "fit.json").write_text(json.dumps(summary, indent=1, default=_json) + "\n")
    write_fitted(cal, out, values, best["rms"], tg, registry)
    try:
        plot(out / "fit.png", tg, curves, f"{cal.table['name']}: {tg.label} ({tg.recordings} recordings)")
    except Exception as e:  # a plot must not hide the numbers
        print(f"poroframe calibrate: plot failed: {e}")
    return summary


def _sessions_wall(out: Path) -> float:
    with open(out / "sessions.csv", newline="") as f:
        return sum(float(r["wall_s"]) for r in csv.DictReader(f))


def _matrix(names, M) -> dict:
    return {a: {b: float(M[i, j]) for j, b in enumerate(names)} for i, a in enumerate(names)}


def _json(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    raise TypeError(type(v))


def _write_rows(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows({k: (repr(float(v)) if isinstance(v, (float, np.floating)) else v) for k, v in r.items()}
                    for r in rows)


def write_fitted(cal: Calibration, out: Path, values, rms: float, tg: Target, registry) -> Path:
    """``fitted.toml``: the base scenario (``extends``) with the fitted values; validated before
    it is written."""
    raw: dict = {"extends": os.path.relpath(cal.scenario, out.resolve()),
                 "metadata": {"name": f"{cal.table['name']}_fitted",
                              "description": f"calibrated against the median LDF of {tg.label} "
                                             f"({tg.recordings} recordings): RMSE {rms:.1f} %-points"}}
    for p, v in zip(cal.parameters, values):
        node = raw
        *tables, key = p["key"].split(".")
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


def plot(path: Path, tg: Target, curves: dict, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(12, 4.5))
    ax.fill_between(tg.t, tg.q25, tg.q75, color="grey", alpha=0.3, label="recordings: IQR")
    ax.plot(tg.t, tg.median, color="k", lw=1.0, label="recordings: median")
    for name, curve in curves.items():
        if curve is not None:
            style = {"fit": dict(lw=2.0, color="C3"), "initial": dict(lw=1.0, ls="--", color="C0")}.get(name, dict(lw=1.0))
            ax.plot(*curve, label=name, **style)
    ax.set_xlim(tg.t[0], tg.t[-1])
    ax.set_ylim(bottom=0)
    ax.set_xlabel("time from the first load [s]")
    ax.set_ylabel("LDF [% of basal]")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
