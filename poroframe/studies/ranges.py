"""The parameter range every study varies — a scenario key, its bounds, log scale and nominal value — with its TOML schema and transforms."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Mapping, Sequence

import numpy as np

from poroframe.core.parameter import REQUIRED, Parameter, did_you_mean, validate_table
from poroframe.errors import ScenarioError


@dataclass(frozen=True)
class ParameterRange:
    """One varied parameter of a study.

    Attributes:
        name: the study's name for it (the ``[parameters.NAME]`` table).
        key: the dotted scenario key it sets (``phases.solid.E``).
        minimum, maximum: the range, in the key's unit.
        log: vary log10 of the value (permeabilities, over decades).
        nominal: the sensitivity study's ``base`` or the calibration's ``initial`` value; NaN
            until filled from the scenario (:func:`with_nominal`).
        fixed: a calibration keeps it at its nominal value.
        fixed_by: why it is fixed (``fixed = true``, or the sensitivity index that fixed it).
    """

    name: str
    key: str
    minimum: float
    maximum: float
    log: bool = False
    nominal: float = math.nan
    fixed: bool = False
    fixed_by: str = ""

    def theta(self, value: float) -> float:
        """The transformed coordinate of ``value``: log10 for a log parameter."""
        return math.log10(value) if self.log else value

    def value(self, theta: float) -> float:
        """The value [the key's unit] of transformed coordinate ``theta``."""
        return 10.0 ** theta if self.log else theta

    @property
    def bounds(self) -> tuple[float, float]:
        """The range in transformed coordinates."""
        return self.theta(self.minimum), self.theta(self.maximum)


def schema(nominal: str, nominal_doc: str, log_doc: str, fixed: bool = False) -> tuple[Parameter, ...]:
    """The keys of a ``[parameters.NAME]`` table; ``nominal`` names the nominal-value key."""
    keys = (
        Parameter("key", "-", REQUIRED, "scenario key, dotted (phases.solid.E)", str),
        Parameter("minimum", "unit of the key", REQUIRED, "lower end of the range", float),
        Parameter("maximum", "unit of the key", REQUIRED, "upper end of the range", float),
        Parameter(nominal, "unit of the key", math.nan, nominal_doc, float),
        Parameter("log", "-", False, log_doc, bool),
    )
    if fixed:
        keys += (Parameter("fixed", "-", False, "keep at the initial value (still analysed for "
                           "identifiability)", bool),)
    return keys


def parse(tables: Mapping[str, Any], keys: tuple[Parameter, ...], nominal: str,
          source: str) -> tuple[ParameterRange, ...]:
    """The ``[parameters.*]`` tables of a study file, validated against ``keys`` (:func:`schema`
    with nominal-value key ``nominal``)."""
    if not tables:
        raise ScenarioError(source, "parameters", "no parameter: add [parameters.NAME] key/minimum/maximum")
    out = []
    for name, table in tables.items():
        p = validate_table(keys, table, source, f"parameters.{name}")
        if not p["minimum"] < p["maximum"] or (p["log"] and p["minimum"] <= 0):
            raise ScenarioError(source, f"parameters.{name}", "needs minimum < maximum (and > 0 with log)")
        out.append(ParameterRange(name, p["key"], p["minimum"], p["maximum"], p["log"], p[nominal],
                                  p.get("fixed", False)))
    return tuple(out)


def numeric_keys(scenario) -> dict[str, float]:
    """Every dotted key of a loaded scenario that holds a number: those of its TOML, then the
    phase parameters and the keys of its tables left at their defaults."""
    out: dict[str, float] = {}

    def walk(prefix: str, node: Mapping) -> None:
        for k, v in node.items():
            if isinstance(v, Mapping):
                walk(f"{prefix}{k}.", v)
            elif isinstance(v, (int, float)) and not isinstance(v, bool):
                out.setdefault(f"{prefix}{k}", float(v))

    walk("", scenario.raw)                      # the file's own values first
    for spec in scenario.phases:
        walk(f"phases.{spec.name}.", spec.parameters)
    for table, values in (("geometry", scenario.geometry.parameters), ("time", scenario.time),
                          ("discretisation", scenario.discretisation), ("solver", scenario.solver),
                          ("checkpoint", scenario.checkpoint)):
        walk(f"{table}.", values)
    return out


def scenario_value(scenario, key: str) -> float | None:
    """The numeric value of a dotted key in a loaded scenario (a parameter left at its default:
    the parsed one), or None."""
    return numeric_keys(scenario).get(key)


def check_keys(ranges: Sequence[ParameterRange], scenario, registry, source: str, nominal: str) -> None:
    """Refuse (before anything runs) a range whose key holds no number in ``scenario``, or whose
    minimum, maximum, a value inside (an integer key) or nominal value ``nominal`` the scenario
    refuses for that key (the range of the Parameter it declares)."""
    known = numeric_keys(scenario)
    for r in ranges:
        if r.key not in known:
            raise ScenarioError(source, f"parameters.{r.name}.key", f"{r.key!r} is not a key of "
                                f"{scenario.source} with a numeric value{did_you_mean(r.key, known)}")
        lo, hi = r.bounds
        values = [("minimum", r.minimum), ("maximum", r.maximum), ("", r.value(lo + 0.381966 * (hi - lo)))]
        for where, value in values + ([(nominal, r.nominal)] if math.isfinite(r.nominal) else []):
            _check_value(r, where, value, scenario, registry, source)


def _check_value(r: ParameterRange, where: str, value: float, scenario, registry, source: str) -> None:
    """Refuse ``value`` of range ``r`` if its scenario, with the key at that value, is refused."""
    from poroframe.core import scenario as sc
    from poroframe.studies.overrides import override

    raw, extra = sc.apply_overrides(dict(scenario.raw), [override(r.key, value)])
    try:
        sc.parse(raw, scenario.source, registry, list(scenario.overridden) + extra)
    except ScenarioError as e:
        what = f"{value:g}" if where else f"{value:g}, a value inside [{r.minimum:g}, {r.maximum:g}],"
        raise ScenarioError(source, f"parameters.{r.name}" + (f".{where}" if where else ""),
                            f"{what} is not a value {r.key} accepts: {e.message}") from None


def with_nominal(r: ParameterRange, scenario, source: str, nominal: str) -> ParameterRange:
    """``r`` with its nominal value, from the scenario when the study file gives none."""
    if not math.isnan(r.nominal):
        return r
    value = scenario_value(scenario, r.key)
    if value is None:
        raise ScenarioError(source, f"parameters.{r.name}.{nominal}",
                            f"{r.key} has no numeric value in the scenario; give {nominal}")
    return replace(r, nominal=value)


# ----------------------------------------------------------------------------- transforms
# A point (a calibration's z) is transformed one parameter at a time (libm), a design matrix (a
# sensitivity study's samples) with numpy's vectorised functions; the two differ in the last bit
# on SIMD machines, and each keeps the numbers its study has always had.
def spans(ranges: Sequence[ParameterRange]) -> tuple[np.ndarray, np.ndarray]:
    """(lower bounds, widths) of the ranges in transformed coordinates."""
    lo = np.array([r.bounds[0] for r in ranges])
    hi = np.array([r.bounds[1] for r in ranges])
    return lo, hi - lo


def to_values(ranges: Sequence[ParameterRange], z: Sequence[float]) -> np.ndarray:
    """Parameter values [their units] of normalised coordinates z ∈ [0, 1]."""
    lo, span = spans(ranges)
    theta = lo + np.asarray(z, dtype=float) * span
    return np.array([r.value(t) for t, r in zip(theta, ranges)])


def to_z(ranges: Sequence[ParameterRange], values: Sequence[float]) -> np.ndarray:
    """Normalised coordinates z ∈ [0, 1] of parameter values."""
    lo, span = spans(ranges)
    theta = np.array([r.theta(v) for v, r in zip(values, ranges)])
    return (theta - lo) / span


def design_values(ranges: Sequence[ParameterRange], X: np.ndarray) -> np.ndarray:
    """Values of a design in transformed coordinates (one row per sample)."""
    logs = np.array([r.log for r in ranges])
    return np.where(logs, 10.0 ** X, X)


def design_thetas(ranges: Sequence[ParameterRange], X: np.ndarray) -> np.ndarray:
    """Transformed coordinates of a design's values (one row per sample)."""
    logs = np.array([r.log for r in ranges])
    return np.where(logs, np.log10(np.where(logs, X, 1.0)), X)
