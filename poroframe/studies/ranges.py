"""The parameter range every study varies — a scenario key, its bounds, log scale and nominal value — with its TOML schema and transforms."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Mapping, Sequence

import numpy as np

from poroframe.core.parameter import REQUIRED, Parameter, validate_table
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


def scenario_value(scenario, key: str) -> float | None:
    """The numeric value of a dotted key in a loaded scenario (a phase parameter left at its
    default: the parsed phase's), or None."""
    node: Any = scenario.raw
    for k in key.split("."):
        node = node.get(k) if isinstance(node, dict) else None
    if node is None:
        parts = key.split(".")
        spec = next((s for s in scenario.phases if parts[:2] == ["phases", s.name]), None)
        node = spec.parameters.get(parts[2]) if spec is not None and len(parts) == 3 else None
    return float(node) if isinstance(node, (int, float)) and not isinstance(node, bool) else None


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
