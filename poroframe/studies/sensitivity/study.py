"""A sensitivity study file (``[study]``, ``[parameters.*]``, ``[quantities.*]``) read into a frozen Study."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from poroframe.core import scenario as sc
from poroframe.core.parameter import REQUIRED, Parameter, did_you_mean, validate_table
from poroframe.errors import ScenarioError
from poroframe.studies import overrides, ranges
from poroframe.studies.scheduler import Scheduler, parse as parse_scheduler
from poroframe.studies.ranges import ParameterRange
from poroframe.studies.sensitivity.methods import METHODS
from poroframe.studies.sensitivity.published import Design, read_design
from poroframe.studies.sensitivity.quantity import QUANTITY

STUDY = (
    Parameter("name", "-", REQUIRED, "name of the study (default results directory)", str),
    Parameter("scenario", "-", REQUIRED, "base scenario file, relative to the study file", str),
    Parameter("method", "-", "saltelli", "sampling and estimator", str, choices=tuple(METHODS)),
    Parameter("samples", "-", 8, "saltelli: base samples N (runs N(2D+2) with second order, N(D+2) "
              "without); morris: trajectories (runs N(D+1)); study: perturbations per parameter",
              int, 1, 100000),
    Parameter("pair_samples", "-", 2, "study: perturbations per parameter pair", int, 0, 100000),
    Parameter("second_order", "-", True, "saltelli: also second-order indices", bool),
    Parameter("levels", "-", 4, "morris: grid levels", int, 2, 100),
    Parameter("seed", "-", 1, "random seed of the design and of the bootstrap", int, 0, None),
    Parameter("jobs", "-", 2, "runs at once on this machine (0: one by one in this process)", int, 0, 1024),
    Parameter("ranks", "-", 1, "MPI ranks per run", int, 1, 4096),
    Parameter("quantity", "-", "", "the [quantities.NAME] analysed (default: the first)", str),
    Parameter("surrogate_degree", "-", 0, "also Sobol indices of a polynomial-chaos surrogate fitted to the "
              "completed runs, of total degree up to this (chosen by leave-one-out error; 0: none)", int, 0, 8),
)
STUDY_EXTRA = ("set",)
TABLES = ("study", "parameters", "quantities", "scheduler", "design")
DESIGN = (      # [design]: the published method's runs (poroframe.studies.sensitivity.published)
    Parameter("file", "-", REQUIRED, "the design file (CSV: a run per row, absolute values as written), "
              "relative to the study file", Path),
    Parameter("written_variations", "-", False, "the published estimator uses the relative variations "
              "as the published implementation wrote them (the file's written_x column)", bool),
)
DESIGN_EXTRA = ("scale", "coupled")
PARAMETER = ranges.schema("base", "base value (default: the scenario's)",
                          "sample log10 of the value uniformly (for permeabilities)")


@dataclass(frozen=True)
class Study:
    """A validated study: its table, base scenario and overrides, parameters and quantities."""

    source: Path
    table: dict
    scenario: Path
    sets: tuple[str, ...]
    parameters: tuple[ParameterRange, ...]
    quantities: dict
    quantity: str
    scheduler: Scheduler = Scheduler()
    design: Design | None = None
    written_variations: bool = False

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def method(self):
        return METHODS[self.table["method"]]


def load(path: Path) -> Study:
    """Read and validate a study file (nothing is run)."""
    path = Path(path)
    raw = sc.read_toml(path)
    where = str(path)
    for key in raw:
        if key not in TABLES:
            raise ScenarioError(where, key, f"unknown table; allowed: {', '.join(TABLES)}")
    table = validate_table(STUDY, raw.get("study", {}), where, "study", extra=STUDY_EXTRA)
    sets = overrides.set_list(table, where, "study")
    scenario = (path.parent / table["scenario"]).resolve()
    if not scenario.is_file():
        raise ScenarioError(where, "study.scenario", f"no such scenario file: {scenario}")
    parameters = ranges.parse(raw.get("parameters", {}), PARAMETER, "base", where)
    quantities = {n: validate_table(QUANTITY, q, where, f"quantities.{n}") for n, q in raw.get("quantities", {}).items()}
    if not quantities:
        raise ScenarioError(where, "quantities", "no quantity: add [quantities.NAME] probe/reduce")
    quantity = table["quantity"] or next(iter(quantities))
    if quantity not in quantities:
        raise ScenarioError(where, "study.quantity", f"unknown quantity {quantity!r}; defined: {', '.join(quantities)}")
    where_runs = parse_scheduler(raw.get("scheduler"), where, table["ranks"])
    design, written = _design(raw, table["method"], parameters, where)
    return Study(path, table, scenario, sets, parameters, quantities, quantity, where_runs, design, written)


def _design(raw: dict, method: str, parameters, where: str) -> tuple[Design | None, bool]:
    """The ``[design]`` table and its file: required by method ``published``, refused by others."""
    if (method == "published") != ("design" in raw):
        raise ScenarioError(where, "design", "method 'published' needs a [design] table (file = the runs), "
                            "and only it takes one")
    if method != "published":
        return None, False
    t = validate_table(DESIGN, raw["design"], where, "design", extra=DESIGN_EXTRA)
    names = [p.name for p in parameters]
    scale, coupled = t.get("scale", {}), t.get("coupled", [])
    if not isinstance(scale, dict) or any(k not in names or isinstance(v, bool) or not isinstance(v, (int, float))
                                          or not v > 0 for k, v in scale.items()):
        raise ScenarioError(where, "design.scale", f"expected a table NAME = factor > 0 with NAME one of "
                            f"{', '.join(names)} (the scenario value is factor × the design file's)")
    if not isinstance(coupled, list) or any(c not in names for c in coupled) or len(coupled) >= len(names):
        raise ScenarioError(where, "design.coupled", f"expected a list of parameters among {', '.join(names)} "
                            "set by the design but not analysed (at least one left analysed)")
    return read_design(t["file"], parameters, scale, coupled), t["written_variations"]


def base_values(study: Study, registry) -> list[float]:
    """Each parameter's base value: given, else the scenario's; the scenario (a full check, no
    mesh), the parameter keys and bounds and the quantities' probes are checked first."""
    scenario = sc.load(study.scenario, registry, list(study.sets))
    check(study, scenario, registry)
    return [ranges.with_nominal(p, scenario, str(study.source), "base").nominal for p in study.parameters]


def check(study: Study, scenario, registry) -> None:
    """Refuse a study its scenario cannot run: a scenario the model refuses, a parameter key
    without a numeric value or with bounds the key does not allow, a quantity of no probe."""
    from poroframe.core.model import prepare

    prepare(scenario, registry)
    ranges.check_keys(study.parameters, scenario, registry, str(study.source), "base")
    probes = [p.name for p in scenario.probes]
    for name, q in study.quantities.items():
        if q["probe"] not in probes:
            raise ScenarioError(str(study.source), f"quantities.{name}.probe", f"no probe {q['probe']!r} in "
                                f"{study.scenario}{did_you_mean(q['probe'], probes)}; probes: "
                                f"{', '.join(probes) or 'none'}")
