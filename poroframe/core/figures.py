"""The ``[output.summary]`` table: which probes the summary figure of a run draws, panel by panel,
and which registered target's band it draws behind one of them."""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping, Sequence

from poroframe.core.parameter import did_you_mean, unknown_key, validate_table
from poroframe.errors import ScenarioError

KEYS = ("panels", "title", "reference")


@dataclass(frozen=True)
class Reference:
    """The band of target ``kind`` (a registered calibration-target kind, e.g. a corridor of
    measurements) drawn behind ``probe``; ``values``: the kind's own keys, checked against its
    parameters (its ``prepare`` reads the data before the run writes anything)."""

    kind: str
    probe: str
    values: Mapping[str, Any]


@dataclass(frozen=True)
class SummarySpec:
    """Panels of probe names over one time axis, a title ("" = the scenario's name), a reference."""

    panels: tuple[tuple[str, ...], ...]
    title: str = ""
    reference: Reference | None = None


def _panels(value, probes: Sequence[str], source: str) -> tuple[tuple[str, ...], ...]:
    where = "output.summary.panels"
    if not isinstance(value, list) or not value:
        raise ScenarioError(source, where, "expected a list of panels, each a probe name or a list of "
                            'probe names, e.g. [["ldf_pct"], ["load"]]')
    panels = []
    for panel in value:
        names = [panel] if isinstance(panel, str) else panel
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            raise ScenarioError(source, where, f"a panel is a probe name or a list of them, got {panel!r}")
        for name in names:
            if name not in probes:
                raise ScenarioError(source, where, f"no probe {name!r}{did_you_mean(name, probes)}; "
                                    f"probes: {', '.join(probes)}")
        panels.append(tuple(names))
    return tuple(panels)


def _reference(table, panels, registry, source: str) -> Reference:
    where = "output.summary.reference"
    if not isinstance(table, dict):
        raise ScenarioError(source, where, f"expected a table (probe, kind and the kind's keys), got {table!r}")
    kinds = sorted(registry.targets)
    kind = table.get("kind", kinds[0] if len(kinds) == 1 else None)
    if kind not in registry.targets:
        raise ScenarioError(source, f"{where}.kind", f"unknown target kind {kind!r}"
                            f"{did_you_mean(str(kind), kinds)}; installed: {', '.join(kinds) or 'none'}")
    target = registry.targets[kind]
    probe = table.get("probe", target.probe)
    drawn = [n for panel in panels for n in panel]
    if probe not in drawn:
        raise ScenarioError(source, f"{where}.probe", f"{probe!r} is not drawn: the band goes behind a "
                            f"probe of the panels ({', '.join(drawn)})")
    own = {k: v for k, v in table.items() if k not in ("kind", "probe")}
    values = validate_table(target.parameters, own, source, where, extra=target.extra)
    return Reference(kind, probe, MappingProxyType(dict(values)))


def summary_spec(table, probes: Sequence[str], registry, source: str) -> SummarySpec | None:
    """The validated ``[output.summary]`` table (None when the scenario has none)."""
    if table is None:
        return None
    if not isinstance(table, dict):
        raise ScenarioError(source, "output.summary", f"expected a table, got {table!r}")
    unknown = [k for k in table if k not in KEYS]
    if unknown:
        raise unknown_key(source, "output.summary", unknown[0], KEYS)
    panels = _panels(table.get("panels"), probes, source)
    title = table.get("title", "")
    if not isinstance(title, str):
        raise ScenarioError(source, "output.summary.title", f"expected a string, got {title!r}")
    reference = _reference(table["reference"], panels, registry, source) if "reference" in table else None
    return SummarySpec(panels, title, reference)
