"""Scenario TOML: read once (with ``extends`` and ``--set``) and validated against the plugins'
schemas into frozen, typed objects."""

from __future__ import annotations

import copy
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping, Sequence

from poroframe.errors import PluginError, ScenarioError
from poroframe.core.figures import SummarySpec, summary_spec
from poroframe.core.load import INTERPOLATIONS, Curve, Value
from poroframe.core.parameter import REQUIRED, Parameter, did_you_mean, unknown_key, validate_table
from poroframe.core.plugin import Registry

TOP_LEVEL = ("metadata", "geometry", "discretisation", "phases", "boundary", "curves", "time",
             "solver", "probes", "output", "checkpoint", "sweep")

METADATA = (
    Parameter("name", "-", REQUIRED, "short name of the scenario (default results directory)", str),
    Parameter("description", "-", "", "what the scenario models", str),
    Parameter("reference", "-", "", "source of the parameter values", str),
)
DISCRETISATION = (
    Parameter("quadrature_degree", "-", 4, "quadrature degree of every integral", int, 1, 12),
)
TIME = (
    Parameter("dt", "s", REQUIRED, "time step", float, 0.0, None, open_minimum=True),
    Parameter("end", "s", REQUIRED, "final time", float, 0.0, None, open_minimum=True),
    Parameter("start", "s", 0.0, "initial time", float),
    Parameter("stabilisation", "s", 0.0, "rest period at the start (reference state for "
              "normalised outputs)", float, 0.0, None),
    Parameter("adaptive", "-", False, "adapt Δt (see poroframe.run.stepping): grow it when Newton "
              "converges easily, cut it back and redo the step when Newton fails, land on every "
              "curve breakpoint; false: fixed Δt = dt (the reference)", bool),
    Parameter("dt_min", "s", 0.0, "smallest adaptive Δt (0: dt/1024)", float, 0.0, None),
    Parameter("dt_max", "s", 0.0, "largest adaptive Δt (0: no limit)", float, 0.0, None),
    Parameter("growth", "-", 1.5, "adaptive Δt growth factor after an easy step", float, 1.0, 10.0),
    Parameter("cutback", "-", 0.5, "adaptive Δt factor after a failed step", float, 0.01, 1.0,
              open_maximum=True),
    Parameter("easy_newton", "-", 3, "a step is easy (Δt may grow) when Newton needed at most "
              "this many iterations (not used when error_tolerance > 0)", int, 1, 1000),
    Parameter("error_tolerance", "-", 0.0, "if > 0: also limit the adaptive Δt by this bound on "
              "the relative change of each field against its linear extrapolation (a local "
              "truncation error estimate); with error_probe, both are held", float, 0.0, 1.0),
    Parameter("predictor", "-", "previous", "initial guess of each step: the previous solution, "
              "or its linear extrapolation from the two previous steps", str,
              choices=("previous", "linear")),
    Parameter("scheme", "-", "backward_euler", "time scheme (see poroframe.run.schemes): backward "
              "Euler (first order, the reference) or variable-step BDF2 (second order; its first "
              "step is backward Euler)", str, choices=("backward_euler", "bdf2")),
    Parameter("error_probe", "-", "", "if set (adaptive only): the probe whose local error sets Δt, "
              "estimated as the difference between its value at the solved step and its polynomial "
              "extrapolation from the accepted steps (Milne's device); with error_tolerance > 0 too, both are "
              "held", str),
    Parameter("probe_tolerance", "the probe's unit", 0.0, "target local error of error_probe per "
              "step, in the unit probes.csv reports it in (% for a relative probe); a step with twice "
              "this error is redone (the error at the end may be several times larger: see "
              "poroframe.run.stepping)", float, 0.0, None),
    Parameter("restart_at_onsets", "-", True, "with error_probe only: restart Δt from dt where a load curve "
              "starts to move after a constant stretch (an error estimate from the quiet stretch "
              "misses a long first step into a ramp)", bool),
)
SOLVER = (
    Parameter("preset", "-", "auto", "linear-solver stack of each Newton iteration (see "
              "poroframe.fem.solvers): direct = new LU every iteration (the published solver); lagged = "
              "GMRES preconditioned by a kept LU; chord = kept Jacobian and LU; fieldsplit = "
              "block AMG preconditioner without factorisation (memory linear in the mesh); auto = "
              "chord on small meshes, fieldsplit on big ones (the size chosen by measurement)", str,
              choices=("auto", "direct", "lagged", "chord", "fieldsplit")),
    Parameter("linear_rtol", "-", 1e-8, "relative tolerance of the Krylov solves (lagged, "
              "fieldsplit)", float, 0.0, 1.0, open_minimum=True, open_maximum=True),
    Parameter("max_linear_iterations", "-", 30, "a kept preconditioner is rebuilt after a linear "
              "solve that needed more Krylov iterations than this", int, 1, 10000),
    Parameter("refactor_newton", "-", 4, "a kept preconditioner (or chord Jacobian) is rebuilt after "
              "a step that needed more Newton iterations than this", int, 1, 1000),
    Parameter("refactor_dt_ratio", "-", 2.0, "a kept preconditioner is rebuilt when Δt changed by "
              "more than this factor since it was built", float, 1.0, None),
    Parameter("divergence", "-", 1e10, "a Newton solve stops as diverged when a block's residual "
              "grows above this multiple of its reference", float, 1.0, None, open_minimum=True),
    Parameter("rtol", "-", 1e-9, "a step has converged when every field's residual block is below "
              "rtol times its reference (the largest initial residual of that block so far)",
              float, 0.0, 1.0, open_maximum=True),
    Parameter("atol", "residual units", 0.0, "absolute floor added to each block's tolerance "
              "(0: the blocks differ by many orders of magnitude in SI units)", float, 0.0, None),
    Parameter("stol", "-", 1e-8, "also converged when every block's Newton update is below stol "
              "relative to that block's solution (the published incremental criterion; with Newton's "
              "quadratic convergence 1e-8 leaves an error near 1e-16; catches residuals stuck at "
              "round-off); 0: off", float, 0.0, 1.0),
    Parameter("increment_rtol", "-", 0.0, "a step that passes the rtol or stol test has converged only "
              "when also every block's Newton update is below increment_rtol times that block's change "
              "over the step (or 1e-10 of its solution): an error relative to the step, which does not "
              "add up over many short steps as rtol's and stol's do; 0: off (as published)",
              float, 0.0, 1.0, open_maximum=True),
    Parameter("force_iteration", "-", True, "take at least one Newton iteration per step "
              "(snes_force_iteration), so a tiny residual is never taken as converged", bool),
    Parameter("max_iterations", "-", 30, "maximum Newton iterations per step (the chord method converges linearly)", int, 1, 1000),
    Parameter("line_search", "-", "basic", "SNES line search (basic = full Newton steps; bt = "
              "backtracking, l2 = secant on the residual norm; not cp, which assumes the residual "
              "is the gradient of an objective and stopped a step after one iteration 4 % off)", str,
              choices=("basic", "bt", "l2")),
    Parameter("linear_solver", "-", "mumps", "direct solver for each Newton correction", str,
              choices=("mumps", "superlu_dist", "petsc")),
    Parameter("geometry_iterations", "-", 0, "updated geometry: the most times a step is solved again "
              "on the mesh of its own solution (each step's equilibrium on the configuration it ends in; "
              "0: off, as published: the mesh of t_n, or under BDF2 the extrapolated one)", int, 0, 50),
    Parameter("geometry_rtol", "-", 1e-2, "the geometry has converged when the mesh is within geometry_rtol "
              "times the step's largest displacement increment of the solution's configuration (or within "
              "geometry_atol)", float, 0.0, 1.0, open_minimum=True),
    Parameter("geometry_atol", "m", 0.0, "the geometry has also converged when the mesh is within this "
              "distance of the solution's configuration: the floor for steps that hardly move, below which "
              "the miss is the re-solves' own noise (an iterative linear solver's on a fine mesh: about "
              "1e-8 m on the phalanx's 237k-cell mesh, whose diagonal is 16.7 mm: a floor of 1.7e-9 m); "
              "0: 1e-7 times the mesh's diagonal", float, 0.0, None),
)
SOLVER_EXTRA = ("petsc",)
OUTPUT = (
    Parameter("every", "steps", 1, "write fields every N steps (0: only the last)", int, 0, None),
    Parameter("plot", "-", True, "write a PNG of the probes at the end", bool),
)
OUTPUT_EXTRA = ("fields", "snapshots", "slices", "summary")
SLICE = (
    Parameter("quantity", "-", REQUIRED, "scalar field or phase output drawn on the plane", str),
    Parameter("normal", "-", "z", "axis normal to the plane", str, choices=("x", "y", "z")),
    Parameter("position", "m", 0.0, "coordinate of the plane along its normal", float),
    Parameter("resolution", "-", 240, "grid points along the longer side of the plane", int, 10, 4000),
)
CHECKPOINT = (
    Parameter("every_steps", "steps", 0, "write a checkpoint every N accepted steps (0: not by "
              "step count)", int, 0, None),
    Parameter("every_time", "s", 0.0, "write a checkpoint every T seconds of simulated time (0: "
              "not by simulated time)", float, 0.0, None),
    Parameter("every_wall", "s", 0.0, "write a checkpoint every T seconds of wall-clock time (0: "
              "not by wall time; not reproducible: see docs/checkpoints.md)", float, 0.0, None),
    Parameter("keep", "-", 2, "number of good checkpoints kept (older ones are removed)", int, 1, 1000),
    Parameter("on_failure", "-", True, "write a checkpoint of the last accepted step when a solve "
              "fails or the run is stopped by SIGTERM/SIGUSR1 (if any schedule is set)", bool),
)

PROBE = (
    Parameter("quantity", "-", REQUIRED, "field (u, u_x, p_l, ...), phase output, or curve.NAME "
              "(the value of a curve)", str),
    Parameter("region", "-", "domain", "region name of the mesh, or 'domain'", str),
    Parameter("reduce", "-", "average", "reduction over the region: average or integral of a "
              "scalar; normal_flux ∫ q·n or normal_average ∫ q·n / ∫ 1 of a vector over a boundary "
              "region; minimum or maximum over a volume region", str,
              choices=("average", "integral", "normal_flux", "normal_average", "minimum", "maximum")),
    Parameter("accumulate", "-", False, "report the time integral Σ Δt·value from the start "
              "[unit·s] (e.g. the hypoxic volume into a hypoxia dose)", bool),
    Parameter("relative_to_time", "s", -1.0, "if >= 0: report 100·value(t)/value(t_ref) [%], "
              "t_ref the first output time >= this; blank before it", float),
)
CURVE = (
    Parameter("interpolation", "-", "linear", "between points", str, choices=INTERPOLATIONS),
)
CURVE_EXTRA = ("points",)


MOTIONS = ("fixed", "updated")


@dataclass(frozen=True)
class GeometrySpec:
    """``motion``: ``fixed`` (small strain on the reference mesh) or ``updated`` (the mesh is
    moved by each step's displacement increment, as the published runs did)."""

    kind: str
    parameters: Mapping[str, Any]
    motion: str = "fixed"


@dataclass(frozen=True)
class PhaseSpec:
    """A selected phase: its validated parameters (the chosen laws' ones included)."""

    name: str
    parameters: Mapping[str, Any]
    laws: Mapping[str, str]          # slot key -> chosen law name


@dataclass(frozen=True)
class BoundarySpec:
    """``[boundary.REGION] KEY = value``: a Dirichlet value of a field (component) or a natural
    condition of a phase; ``value`` in the unit of that field or condition."""

    region: str
    key: str
    value: Value


@dataclass(frozen=True)
class ProbeSpec:
    name: str
    quantity: str
    region: str
    reduce: str
    relative_to_time: float = -1.0     # < 0: absolute values
    accumulate: bool = False           # report Σ Δt·value (a time integral)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``raw`` is the TOML content as run (with ``--set`` applied)."""

    source: str
    raw: Mapping[str, Any]
    metadata: Mapping[str, Any]
    geometry: GeometrySpec
    discretisation: Mapping[str, Any]
    phases: tuple[PhaseSpec, ...]
    boundary: tuple[BoundarySpec, ...]
    curves: Mapping[str, Curve]
    time: Mapping[str, Any]
    solver: Mapping[str, Any]
    petsc_options: Mapping[str, Any]
    probes: tuple[ProbeSpec, ...]
    output_fields: tuple[str, ...] | None
    output: Mapping[str, Any]
    snapshots: tuple[float, ...] = ()
    slices: Mapping[str, Mapping[str, Any]] = MappingProxyType({})
    checkpoint: Mapping[str, Any] = MappingProxyType({p.name: p.default for p in CHECKPOINT})

    overridden: tuple[str, ...] = ()
    summary: SummarySpec | None = None

    def blame(self, dotted: str) -> str:
        """The source of key ``dotted``: the file, or the ``--set`` option that overrode it."""
        return _Blame(self.source, self.overridden)(dotted)


class _Blame:
    """Names the file, or the ``--set`` option, that a key came from."""

    def __init__(self, path: str, overridden: Sequence[str]):
        self.path, self.overridden = path, tuple(overridden)

    def __call__(self, dotted: str) -> str:
        for o in self.overridden:
            if dotted == o or dotted.startswith(o + ".") or o.startswith(dotted + "."):
                return f"--set {o}"
        return self.path


def read_toml(path: str | Path, _seen: tuple = ()) -> dict:
    """The TOML content of a scenario file; ``extends = "OTHER.toml"`` (relative to this file)
    takes OTHER's content and deep-merges this file's tables over it. ``extends = ["A.toml",
    "B.toml"]`` composes several: A, then B merged over it, then this file (e.g. a model and a
    discretisation, ``scenarios/phalanx_set1_quick.toml``). Relative file paths in any of them (a
    mesh file, data) are read relative to the scenario that is run, not to the file that names them."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(str(path), "", "no such scenario file")
    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(str(path), "", f"not valid TOML: {e}") from None
    except UnicodeDecodeError as e:
        raise ScenarioError(str(path), "", f"not UTF-8 text: {e}") from None
    base = raw.pop("extends", None)
    if base is None:
        return raw
    bases = [base] if isinstance(base, str) else base
    if not isinstance(bases, list) or not bases or not all(isinstance(b, str) and b for b in bases):
        raise ScenarioError(str(path), "extends", f"expected the path of a scenario file or a non-empty "
                                                  f"list of them (merged in order), got {base!r}")
    merged: dict = {}
    for b in bases:
        base_path = (path.parent / b).resolve()
        if base_path in _seen or base_path == path.resolve():
            raise ScenarioError(str(path), "extends", f"circular extends through {base_path}")
        merged = _merge(merged, read_toml(base_path, _seen + (path.resolve(),)))
    return _merge(merged, raw)


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def apply_overrides(raw: dict, overrides: Sequence[str], source: str = "--set") -> tuple[dict, list[str]]:
    """Apply ``TABLE.KEY=VALUE`` overrides; VALUE is read as TOML (else as a bare string). An
    override of a phase the scenario does not select is refused: selecting a phase changes the
    model, and a ``set`` shared by several scenarios (a calibration's, applied to its ``compare``
    runs too) would silently add it to the ones without it."""
    raw = copy.deepcopy(raw)
    paths = []
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(source, item, "expected TABLE.KEY=VALUE")
        dotted, text = (s.strip() for s in item.split("=", 1))
        keys = dotted.split(".")
        if len(keys) < 2 or not all(keys):
            raise ScenarioError(f"--set {dotted}", dotted, "expected TABLE.KEY=VALUE with a dotted key")
        phases = raw.get("phases", {})
        if keys[0] == "phases" and len(keys) > 2 and isinstance(phases, dict) and keys[1] not in phases:
            raise ScenarioError(f"{source} {dotted}", dotted,
                                f"the scenario has no phase {keys[1]!r} (its phases: {', '.join(phases) or 'none'}); "
                                f"an override changes values, it does not select a phase: add [phases.{keys[1]}] "
                                "to the scenario file")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        node = raw
        for k in keys[:-1]:
            child = node.setdefault(k, {})
            if not isinstance(child, dict):
                raise ScenarioError(f"--set {dotted}", dotted, f"{k!r} is a value, not a table")
            node = child
        node[keys[-1]] = value
        paths.append(dotted)
    return raw, paths


def _table(raw: Mapping, key: str, blame: _Blame, where: str | None = None) -> dict:
    value = raw.get(key, {})
    where = where or key
    if not isinstance(value, dict):
        raise ScenarioError(blame(where), where, f"expected a table, got {value!r}")
    return value


def _curve(name: str, table: Mapping, blame: _Blame) -> Curve:
    where = f"curves.{name}"
    values = validate_table(CURVE, table, blame(where), where, extra=CURVE_EXTRA)
    points = values.get("points")
    if not isinstance(points, list) or not points or not all(
            isinstance(p, list) and len(p) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                        for x in p) for p in points):
        raise ScenarioError(blame(where + ".points"), where + ".points",
                            "expected a non-empty list of [time, value] pairs of numbers")
    for i, p in enumerate(points):
        if not all(math.isfinite(x) for x in p):
            raise ScenarioError(blame(where + ".points"), where + ".points",
                                f"point {i + 1} {p!r} is not finite; allowed: finite [time (s), value] pairs")
    times = [float(p[0]) for p in points]
    if any(b < a for a, b in zip(times, times[1:])):
        raise ScenarioError(blame(where + ".points"), where + ".points", "times must not decrease")
    if any(a == b == c for a, b, c in zip(times, times[1:], times[2:])):
        raise ScenarioError(blame(where + ".points"), where + ".points",
                            "at most two points may share a time (a jump)")
    return Curve(tuple(times), tuple(float(p[1]) for p in points), values["interpolation"])


def value_spec(value: Any, curves: Mapping[str, Curve], source: str, where: str) -> Value:
    """A number, ``"initial"`` (the field's initial value), a curve name, or
    ``{curve = NAME, scale = x}``."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        _finite(value, source, where)
        return Value(Curve.constant(value), 1.0, f"{value:g}")
    if value == "initial":
        return Value(Curve.constant(0.0), 1.0, "initial", from_initial=True)
    if isinstance(value, dict):
        allowed = {"curve", "scale"}
        for k in value:
            if k not in allowed:
                raise unknown_key(source, where, k, allowed)
        scale = value.get("scale", 1.0)
        if isinstance(scale, bool) or not isinstance(scale, (int, float)):
            raise ScenarioError(source, where + ".scale", f"expected a number, got {scale!r}")
        _finite(scale, source, where + ".scale")
        name = value.get("curve")
    else:
        name, scale = value, 1.0
    if not isinstance(name, str):
        raise ScenarioError(source, where, f"expected a number, a curve name or {{curve = NAME, "
                                           f"scale = x}}, got {value!r}")
    if name not in curves:
        raise ScenarioError(
            source, where, f"unknown curve {name!r}; curves defined in [curves]: "
                           f"{', '.join(sorted(curves)) or 'none'}")
    return Value(curves[name], float(scale), f"{scale:g}*{name}" if scale != 1 else name)


def _finite(value: float, source: str, where: str) -> None:
    """Refuse NaN and infinities (a boundary value, a scale, a PETSc option...)."""
    if not math.isfinite(value):
        raise ScenarioError(source, where, f"value {value!r} is not finite; allowed: a finite number")


def _metadata(raw: Mapping, blame: _Blame) -> Mapping[str, Any]:
    """``[metadata]``; ``name`` names the default results directory ``results/NAME``, so it is
    one plain folder name (no path separators, not ``.`` or ``..``)."""
    metadata = validate_table(METADATA, _table(raw, "metadata", blame), blame("metadata"), "metadata")
    name = metadata["name"]
    if not name.strip() or "/" in name or "\\" in name or name.strip() in (".", "..") or "\0" in name:
        raise ScenarioError(blame("metadata.name"), "metadata.name",
                            f"{name!r} is not a plain folder name; allowed: a name without '/', '\\' "
                            "or '..' (the default results directory is results/NAME)")
    return metadata


def _law_parameters(name: str, phase_type, chosen: Mapping[str, Any]) -> tuple[Parameter, ...]:
    """The chosen laws' parameters; one that shares a name with a parameter (or slot key) of the
    phase, or with a parameter of another of its laws, is a PluginError naming both."""
    owner = {p.name: f"phase {name!r}" for p in phase_type.parameters}
    owner.update({s.key: f"phase {name!r} (its slot key)" for s in phase_type.slots})
    out: list[Parameter] = []
    for slot in phase_type.slots:
        law = chosen[slot.key]
        for p in law.parameters:
            if p.name in owner:
                raise PluginError(f"phase {name!r}: parameter {p.name!r} of law {law.name!r} "
                                  f"(kind {law.kind!r}, slot {slot.key!r}) has the name of a parameter "
                                  f"of {owner[p.name]}; the value of one would silently set the other: "
                                  "rename one of them")
            owner[p.name] = f"law {law.name!r} (kind {law.kind!r}, slot {slot.key!r})"
            out.append(p)
    return tuple(out)


def _phase(name: str, table: Mapping, registry: Registry, blame: _Blame) -> PhaseSpec:
    where = f"phases.{name}"
    phase_type = registry.phases[name]
    chosen = {}
    for slot in phase_type.slots:
        options = registry.laws_of_kind(slot.kind)
        law_name = table.get(slot.key, slot.default)
        if law_name not in options:
            raise ScenarioError(blame(f"{where}.{slot.key}"), f"{where}.{slot.key}",
                                f"unknown {slot.kind} law {law_name!r}; registered: "
                                f"{', '.join(sorted(options)) or 'none'}")
        chosen[slot.key] = options[law_name]
    parameters = tuple(phase_type.parameters) + _law_parameters(name, phase_type, chosen)
    values = validate_table(parameters, table, blame(where), where,
                            extra=tuple(s.key for s in phase_type.slots))
    for key, message in phase_type.check(values):
        raise ScenarioError(blame(f"{where}.{key}"), f"{where}.{key}", message)
    return PhaseSpec(name, values, MappingProxyType({key: law.name for key, law in chosen.items()}))


def _phases(raw: Mapping, registry: Registry, blame: _Blame) -> tuple[PhaseSpec, ...]:
    phases_raw = _table(raw, "phases", blame)
    if not phases_raw:
        raise ScenarioError(blame("phases"), "phases",
                            f"no phase selected; registered phases: {', '.join(sorted(registry.phases))}")
    phases = []
    for name, table in phases_raw.items():
        if name not in registry.phases:
            raise ScenarioError(
                blame(f"phases.{name}"), f"phases.{name}",
                f"unknown phase {name!r}; registered phases: {', '.join(sorted(registry.phases))}"
                + did_you_mean(name, registry.phases))
        if not isinstance(table, dict):
            raise ScenarioError(blame(f"phases.{name}"), f"phases.{name}", f"expected a table, got {table!r}")
        phases.append(_phase(name, table, registry, blame))
    return tuple(phases)


def _geometry(raw: Mapping, registry: Registry, blame: _Blame) -> GeometrySpec:
    g = dict(_table(raw, "geometry", blame))
    kind = g.pop("kind", None)
    if kind is None:
        raise ScenarioError(blame("geometry.kind"), "geometry.kind",
                            f"missing; allowed: {', '.join(sorted(registry.geometries))}")
    if kind not in registry.geometries:
        raise ScenarioError(
            blame("geometry.kind"), "geometry.kind",
            f"unknown geometry kind {kind!r}; registered: {', '.join(sorted(registry.geometries))}")
    gtype = registry.geometries[kind]
    motion = Parameter("motion", "-", "fixed", "mesh motion", str, choices=MOTIONS).validate(
        g.pop("motion", "fixed"), blame("geometry.motion"), "geometry.motion")
    return GeometrySpec(kind, validate_table(gtype.parameters, g, blame("geometry"), "geometry"), motion)


def _boundary(raw: Mapping, curves: Mapping[str, Curve], blame: _Blame) -> tuple[BoundarySpec, ...]:
    boundary = []
    for region, table in _table(raw, "boundary", blame).items():
        where = f"boundary.{region}"
        if not isinstance(table, dict):
            raise ScenarioError(blame(where), where, f"expected a table of conditions, got {table!r}")
        for key, value in table.items():
            boundary.append(BoundarySpec(region, key, value_spec(value, curves, blame(f"{where}.{key}"),
                                                                 f"{where}.{key}")))
    return tuple(boundary)


def _time(raw: Mapping, blame: _Blame) -> Mapping[str, Any]:
    time = validate_table(TIME, _table(raw, "time", blame), blame("time"), "time")
    if time["end"] <= time["start"]:
        raise ScenarioError(blame("time.end"), "time.end",
                            f"end ({time['end']:g} s) must be after start ({time['start']:g} s)")
    if time["adaptive"] and time["dt_max"] and time["dt_min"] > time["dt_max"]:
        raise ScenarioError(blame("time.dt_min"), "time.dt_min",
                            f"dt_min ({time['dt_min']:g} s) is larger than dt_max ({time['dt_max']:g} s)")
    if time["dt"] > time["end"] - time["start"]:
        raise ScenarioError(blame("time.dt"), "time.dt",
                            f"dt ({time['dt']:g} s) is longer than the simulated interval")
    _check_probe_control(time, blame)
    return time


def _check_probe_control(time: Mapping[str, Any], blame: _Blame) -> None:
    """error_probe needs adaptive steps and a positive probe_tolerance (with error_tolerance > 0 as
    well, both estimates are held)."""
    if time["error_probe"] and not time["adaptive"]:
        raise ScenarioError(blame("time.error_probe"), "time.error_probe",
                            "probe error control adapts Δt: set time.adaptive = true (or remove error_probe)")
    if time["error_probe"] and time["probe_tolerance"] <= 0:
        raise ScenarioError(blame("time.probe_tolerance"), "time.probe_tolerance",
                            f"error_probe = {time['error_probe']!r} needs a probe_tolerance > 0 "
                            "(in the probe's unit)")
    if time["probe_tolerance"] > 0 and not time["error_probe"]:
        raise ScenarioError(blame("time.probe_tolerance"), "time.probe_tolerance",
                            "a probe_tolerance needs time.error_probe = the name of a probe")


def _check_error_probe(time: Mapping[str, Any], probes, blame: _Blame) -> None:
    names = [p.name for p in probes]
    if time["error_probe"] and time["error_probe"] not in names:
        raise ScenarioError(blame("time.error_probe"), "time.error_probe",
                            f"no probe {time['error_probe']!r}; the scenario's probes: "
                            f"{', '.join(names) or 'none'}{did_you_mean(time['error_probe'], names)}")
    if any(p.accumulate for p in probes if p.name == time["error_probe"]):
        raise ScenarioError(blame("time.error_probe"), "time.error_probe",
                            f"probe {time['error_probe']!r} is accumulated (a time integral); the error "
                            "control needs an instantaneous probe")


def _solver(raw: Mapping, blame: _Blame) -> tuple[Mapping[str, Any], Mapping[str, Any]]:
    """The ``[solver]`` table and its raw PETSc options."""
    solver = validate_table(SOLVER, _table(raw, "solver", blame), blame("solver"), "solver", extra=SOLVER_EXTRA)
    petsc = solver.get("petsc", {})
    if not isinstance(petsc, dict) or not all(isinstance(v, (str, int, float, bool)) for v in petsc.values()):
        raise ScenarioError(blame("solver.petsc"), "solver.petsc",
                            "expected a table of PETSc options (name = string, number or boolean)")
    for key, value in petsc.items():
        if isinstance(value, float):
            _finite(value, blame(f"solver.petsc.{key}"), f"solver.petsc.{key}")
    return solver, MappingProxyType(dict(petsc))


def _probes(raw: Mapping, blame: _Blame) -> tuple[ProbeSpec, ...]:
    probes = []
    for name, table in _table(raw, "probes", blame).items():
        where = f"probes.{name}"
        if not isinstance(table, dict):
            raise ScenarioError(blame(where), where, f"expected a table, got {table!r}")
        values = validate_table(PROBE, table, blame(where), where)
        probes.append(ProbeSpec(name, values["quantity"], values["region"], values["reduce"],
                                values["relative_to_time"], values["accumulate"]))
    return tuple(probes)


@dataclass(frozen=True)
class _Output:
    table: Mapping[str, Any]
    fields: tuple[str, ...] | None
    snapshots: tuple[float, ...]
    slices: Mapping[str, Mapping[str, Any]]
    summary: SummarySpec | None = None


def _output(raw: Mapping, time: Mapping[str, Any], blame: _Blame, probes=(), registry=None) -> _Output:
    """``[output]``: its table, field list, snapshot times (up to the end) and slices."""
    output = validate_table(OUTPUT, _table(raw, "output", blame), blame("output"), "output",
                            extra=OUTPUT_EXTRA)
    fields = output.get("fields")
    if fields is not None and (not isinstance(fields, list) or not all(isinstance(f, str) for f in fields)):
        raise ScenarioError(blame("output.fields"), "output.fields", "expected a list of names")
    snapshots = output.get("snapshots", [])
    if not isinstance(snapshots, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                   and math.isfinite(v) and time["start"] < v
                                                   for v in snapshots):
        raise ScenarioError(blame("output.snapshots"), "output.snapshots",
                            f"expected a list of times after the start ({time['start']:g} s); times "
                            "after the end are ignored (a shortened run keeps its scenario)")
    snapshots = [v for v in snapshots if v <= time["end"]]
    slices = {}
    for name, table in _table(output, "slices", blame, "output.slices").items():
        where = f"output.slices.{name}"
        if not isinstance(table, dict):
            raise ScenarioError(blame(where), where, f"expected a table, got {table!r}")
        slices[name] = MappingProxyType(validate_table(SLICE, table, blame(where), where))
    if slices and not output.get("snapshots"):
        raise ScenarioError(blame("output.slices"), "output.slices", "slices are drawn at the snapshot "
                            "times: set output.snapshots")
    summary = summary_spec(output.get("summary"), [p.name for p in probes], registry, blame("output.summary"))
    return _Output(output, tuple(fields) if fields is not None else None,
                   tuple(sorted(float(v) for v in snapshots)), MappingProxyType(slices), summary)


def parse(raw: dict, source: str, registry: Registry, overridden: Sequence[str] = ()) -> Scenario:
    """Validate the TOML content ``raw`` (from file ``source``) into a :class:`Scenario`.

    Every key is checked (unknown keys get a did-you-mean); the values of plugin tables are
    checked against the parameters the plugins declare. What depends on the selected phases
    (boundary keys, probe quantities, state quantities) is checked by
    :func:`poroframe.core.model.prepare`, still before any mesh or form is built.
    """
    blame = _Blame(source, overridden)
    for key in raw:
        if key not in TOP_LEVEL:
            raise unknown_key(blame(key), "", key, TOP_LEVEL)
    if "sweep" in raw:
        raise ScenarioError(blame("sweep"), "sweep", "a sweep is expanded by poroframe.studies.sweep.load_all "
                                                     "before parsing")
    metadata = _metadata(raw, blame)
    geometry = _geometry(raw, registry, blame)
    discretisation = validate_table(DISCRETISATION, _table(raw, "discretisation", blame),
                                    blame("discretisation"), "discretisation")
    phases = _phases(raw, registry, blame)
    # curves, then everything that may refer to them
    curves = {name: _curve(name, _table(raw["curves"], name, blame, f"curves.{name}"), blame)
              for name in _table(raw, "curves", blame)}
    boundary = _boundary(raw, curves, blame)
    time = _time(raw, blame)
    solver, petsc = _solver(raw, blame)
    probes = _probes(raw, blame)
    _check_error_probe(time, probes, blame)
    output = _output(raw, time, blame, probes, registry)
    checkpoint = validate_table(CHECKPOINT, _table(raw, "checkpoint", blame), blame("checkpoint"),
                                "checkpoint")
    return Scenario(source, MappingProxyType(raw), metadata, geometry, discretisation, phases,
                    boundary, MappingProxyType(curves), time, solver, petsc, probes, output.fields,
                    output.table, output.snapshots, output.slices, MappingProxyType(checkpoint),
                    tuple(overridden), output.summary)


def load(path: str | Path, registry: Registry, overrides: Sequence[str] = ()) -> Scenario:
    """Read, override and validate a scenario file."""
    raw = read_toml(path)
    raw, overridden = apply_overrides(raw, overrides)
    return parse(raw, str(path), registry, overridden)


_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def _basic_string(text: str) -> str:
    """A TOML basic string: quote, backslash and every control character escaped."""
    return '"' + "".join(_ESCAPES.get(c) or (f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F else c)
                         for c in text) + '"'


def toml_value(v) -> str:
    """One TOML value written inline (tables as ``{ k = v }``, floats as their repr)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return _basic_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_key(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} as TOML")


def dumps(raw: Mapping[str, Any]) -> str:
    """TOML text of ``raw`` (tables of scalars, lists, and nested tables)."""
    lines: list[str] = []

    def table(prefix: str, t: Mapping) -> None:
        plain = {k: v for k, v in t.items() if not isinstance(v, dict) or _inline(v)}
        nested = {k: v for k, v in t.items() if isinstance(v, dict) and not _inline(v)}
        if prefix and (plain or not nested):
            lines.append(f"\n[{prefix}]")
        for k, v in plain.items():
            lines.append(f"{_key(k)} = {toml_value(v)}")
        for k, v in nested.items():
            table(f"{prefix}.{_key(k)}" if prefix else _key(k), v)

    table("", raw)
    return "\n".join(lines).lstrip("\n") + "\n"


def _inline(d: Mapping) -> bool:
    return bool(d) and all(not isinstance(v, dict) for v in d.values()) and len(d) <= 3 and \
        any(k in d for k in ("curve", "scale"))


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _basic_string(k)
