"""A calibration file (``[calibration]``, ``[target]``, ``[parameters.*]``) read into a frozen Calibration."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from poroframe.core import scenario as sc
from poroframe.core.parameter import REQUIRED, Parameter, did_you_mean, validate_table
from poroframe.errors import ScenarioError
from poroframe.studies import overrides, ranges
from poroframe.studies.calibration.correction import check_fine_set
from poroframe.studies.calibration.evaluations import OBJECTIVES
from poroframe.studies.calibration.optimisers import OPTIMISERS
from poroframe.studies.ranges import ParameterRange
from poroframe.studies.scheduler import Scheduler, parse as parse_scheduler

CALIBRATION = (
    Parameter("name", "-", REQUIRED, "name of the calibration (default results directory)", str),
    Parameter("scenario", "-", REQUIRED, "base scenario file, relative to the calibration file", str),
    Parameter("probe", "-", "", "simulated probe compared with the target (default: the target kind's)", str),
    Parameter("start", "s", 0.0, "window start (time from the end of the stabilisation)", float),
    Parameter("end", "s", math.inf, "window end (default: the end of the simulated protocol)", float),
    Parameter("objective", "-", "rmse", "residual weights", str, choices=tuple(OBJECTIVES)),
    Parameter("optimiser", "-", "least_squares", "scipy.optimize method", str, choices=tuple(OPTIMISERS)),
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
    Parameter("corrections", "-", 0, "multi-fidelity: most fine runs correcting the fit (with fine_set; "
              "0: none)", int, 0, 100),
    Parameter("correction_tolerance", "-", 0.01, "multi-fidelity: stop when no parameter moves by more "
              "(normalised coordinates)", float, 1e-6, 1.0),
    Parameter("fine_ranks", "-", 1, "multi-fidelity: MPI ranks of a fine run", int, 1, 4096),
    Parameter("correction_iterations", "-", 0, "multi-fidelity: most residual evaluations of each corrected "
              "fit (0: max_iterations); fewer make the fine runs more frequent", int, 0, 100000),
    Parameter("correct_from", "-", "fit", "multi-fidelity: the first fine run at the plain fit's optimum "
              "(fit) or at the initial values, with no plain fit (initial)", str, choices=("fit", "initial")),
)
CALIBRATION_EXTRA = ("set", "compare", "fine_set")
PARAMETER = ranges.schema("initial", "initial value (default: the scenario's)",
                          "fit log10 of the value (permeabilities)", fixed=True)
TABLES = ("calibration", "target", "parameters", "scheduler")


@dataclass(frozen=True)
class Calibration:
    """A validated calibration: its table, base scenario and overrides, parameters and target."""

    source: Path
    table: Mapping[str, Any]
    scenario: Path
    sets: tuple[str, ...]
    compare: tuple[Path, ...]
    parameters: tuple[ParameterRange, ...]
    kind: Any = None                       # the TargetKind (poroframe.studies.target)
    settings: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    protocol_end: float = math.inf         # s after the stabilisation: the end of the simulated protocol
    scheduler: Scheduler = Scheduler()     # where the evaluations run ([scheduler])
    fine_sets: tuple[str, ...] = ()        # overrides of the fine discretisation (after ``sets``)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def free(self) -> tuple[int, ...]:
        return tuple(i for i, p in enumerate(self.parameters) if not p.fixed)


def load(path: Path, registry=None) -> Calibration:
    """Read and validate a calibration file (nothing is run)."""
    from poroframe.core.plugin import load_registry

    path = Path(path)
    where = str(path)
    registry = registry or load_registry()
    raw = sc.read_toml(path)
    for key in raw:
        if key not in TABLES:
            raise ScenarioError(where, key, f"unknown table; allowed: {', '.join(TABLES)}")
    kind = target_kind(raw, registry, where)
    table = validate_table(CALIBRATION, raw.get("calibration", {}), where, "calibration",
                           extra=CALIBRATION_EXTRA + kind.keys)
    table = {k: v for k, v in table.items() if k not in kind.keys} | {"probe": table["probe"] or kind.probe}
    sets = overrides.set_list(table, where, "calibration")
    fine_sets = overrides.set_list(table, where, "calibration", "fine_set")
    if table["corrections"] and not fine_sets:
        raise ScenarioError(where, "calibration.corrections", "needs fine_set: the overrides of the finer "
                            "discretisation whose runs correct the fit")
    compare = _compare(path, table)
    scenario = (path.parent / table["scenario"]).resolve()
    if not scenario.is_file():
        raise ScenarioError(where, "calibration.scenario", f"no such scenario file: {scenario}")
    settings = target_settings(kind, raw, path)
    parameters = ranges.parse(raw.get("parameters", {}), PARAMETER, "initial", where)
    if table["fix_from"]:
        parameters = _fix_from(path, table, parameters)
    if all(p.fixed for p in parameters):
        raise ScenarioError(where, "parameters", "every parameter is fixed: nothing to fit")
    where_runs = parse_scheduler(raw.get("scheduler"), where, table["ranks"])
    check_fine_set(fine_sets, {p.key for p in parameters}, where)
    if table["corrections"] and where_runs.slurm:
        raise ScenarioError(where, "calibration.corrections", "corrections run their fine runs on this "
                            "machine; not with [scheduler] kind = \"slurm\"")
    if where_runs.slurm and not where_runs.wait:
        raise ScenarioError(where, "scheduler.wait", "a calibration follows its arrays (each optimiser step "
                            "needs the last one's results): wait = false is for studies only")
    cal = Calibration(path, MappingProxyType(table), scenario, sets, compare, parameters, kind,
                      MappingProxyType(dict(settings)), scheduler=where_runs, fine_sets=fine_sets)
    return _with_initial(cal, registry)


def target_kind(raw: dict, registry, source: str):
    """The target kind ``[target] kind`` names; without one, the only kind installed."""
    table = raw.get("target", {})
    if not isinstance(table, dict):
        raise ScenarioError(source, "target", f"expected a table, got {table!r}")
    kinds = registry.targets
    installed = ", ".join(sorted(kinds)) or "none (install a plugin that registers one)"
    if "kind" not in table:
        if len(kinds) != 1:
            raise ScenarioError(source, "target.kind", f"name the target kind; installed: {installed}")
        return next(iter(kinds.values()))
    if table["kind"] not in kinds:
        raise ScenarioError(source, "target.kind", f"unknown target kind {table['kind']!r}"
                            f"{did_you_mean(str(table['kind']), kinds)}; installed: {installed}")
    return kinds[table["kind"]]


def target_settings(kind, raw: dict, path: Path) -> Mapping[str, Any]:
    """The target kind's keys, from ``[target]`` or (older files) ``[calibration]``, checked by the kind."""
    given = {k: v for k, v in raw.get("target", {}).items() if k != "kind"}
    legacy = {k: v for k, v in raw.get("calibration", {}).items() if k in kind.keys}
    if given and legacy:
        raise ScenarioError(str(path), "target", "give the target's keys in [target] or in [calibration], "
                            f"not in both ({', '.join(legacy)} in [calibration])")
    where = "calibration" if legacy else "target"
    values = validate_table(kind.parameters, legacy or given, str(path), where, extra=kind.extra)
    return kind.prepare(values, path.parent, str(path), where)


def _compare(path: Path, table: Mapping) -> tuple[Path, ...]:
    compare = table.get("compare", [])
    if not isinstance(compare, list) or not all(isinstance(s, str) for s in compare):
        raise ScenarioError(str(path), "calibration.compare", "expected a list of scenario files")
    compare = [(path.parent / c).resolve() for c in compare]
    for c in compare:
        if not c.is_file():
            raise ScenarioError(str(path), "calibration.compare", f"no such scenario file: {c}")
    return tuple(compare)


def _fix_from(path: Path, table: Mapping, parameters) -> tuple[ParameterRange, ...]:
    """Fix the parameters whose sensitivity index in ``fix_from`` is below ``fix_below``."""
    source = (path.parent / table["fix_from"]).resolve()
    method, _, column = table["fix_index"].rpartition(":")
    index = _indices(path, source, column, method)
    below = table["fix_below"]
    return tuple(replace(p, fixed=True, fixed_by=f"{column} = {index[p.name]:.3g} < {below:g} in {source.name}")
                 if p.name in index and index[p.name] < below else p for p in parameters)


def _indices(path: Path, source: Path, column: str, method: str) -> dict[str, float]:
    """{parameter: index} of column ``column`` (rows of ``method`` only, if given) of the
    ``fix_from`` table ``source``; a table without them, or with a value that is no number, is
    refused naming it (and the line)."""
    where = "calibration.fix_from"
    try:
        with open(source, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            rows = [(reader.line_num, r) for r in reader]
            header = reader.fieldnames or []
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise ScenarioError(str(path), where, f"cannot read {source}: {getattr(e, 'strerror', None) or e}") from None
    needed = ["parameter", column] + (["method"] if method else [])
    missing = [c for c in needed if c not in header]
    if missing:
        raise ScenarioError(str(path), where, f"{source} has no column {', '.join(missing)} (columns: "
                            f"{', '.join(header) or 'none: the file is empty'}); expected a sensitivity indices.csv")
    index: dict[str, float] = {}
    for line, r in rows:
        if r.get(column) in (None, "") or (method and r.get("method") != method):
            continue
        try:
            value = float(r[column])
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise ScenarioError(str(path), where, f"{source}, line {line}: column {column}: {r[column]!r} "
                                "is not a finite number")
        index.setdefault(r["parameter"], value)
    if not index:
        raise ScenarioError(str(path), "calibration.fix_index", f"{source} has no values in column {column!r}"
                            + (f" for method {method!r}" if method else ""))
    return index


def _with_initial(cal: Calibration, registry) -> Calibration:
    """Fill each missing initial value from the scenario (validated through a load)."""
    from poroframe.core.model import prepare

    scenario = sc.load(cal.scenario, registry, list(cal.sets))
    prepare(scenario, registry)
    if cal.fine_sets:                   # the fine discretisation is checked before anything runs
        prepare(sc.load(cal.scenario, registry, list(cal.sets) + list(cal.fine_sets)), registry)
    ranges.check_keys(cal.parameters, scenario, registry, str(cal.source), "initial")
    probes = [p.name for p in scenario.probes]
    if cal.table["probe"] not in probes:
        raise ScenarioError(str(cal.source), "calibration.probe", f"no probe {cal.table['probe']!r} in "
                            f"{cal.scenario}{did_you_mean(cal.table['probe'], probes)}; probes: "
                            f"{', '.join(probes) or 'none'}")
    params = []
    for p in cal.parameters:
        p = ranges.with_nominal(p, scenario, str(cal.source), "initial")
        if not p.minimum <= p.nominal <= p.maximum:
            raise ScenarioError(str(cal.source), f"parameters.{p.name}",
                                f"initial value {p.nominal:g} outside [{p.minimum:g}, {p.maximum:g}]")
        params.append(p)
    raw_time = scenario.raw.get("time", {})
    end = raw_time.get("end", math.inf) - raw_time.get("stabilisation", 0.0)
    return replace(cal, parameters=tuple(params), protocol_end=end)
