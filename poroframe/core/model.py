"""From a validated scenario to the list of phases, laws and conditions of one run.

:func:`prepare` builds the selected phases from their validated parameters, resolves their
state laws and checks every name the scenario uses (boundary keys, probe quantities, output
fields, regions) against what those phases declare. It builds no mesh and no form, so that
``poroframe check`` and ``poroframe run`` reject bad input before anything is computed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

from poroframe.errors import PluginError, ScenarioError
from poroframe.core.geometry import Region
from poroframe.core.load import Value
from poroframe.core.parameter import did_you_mean
from poroframe.core.phase import COMPONENTS, VECTOR, Field, NaturalCondition, Phase
from poroframe.core.plugin import Registry
from poroframe.core.scenario import Scenario
from poroframe.core.state import Provided, resolve_laws

DOMAIN = "domain"


@dataclass(frozen=True)
class DirichletSpec:
    """Field (component) = value on a facet region [unit of the field]."""

    region: Region
    field: str
    component: int | None
    value: Value


@dataclass(frozen=True)
class NaturalSpec:
    region: Region
    condition: NaturalCondition
    value: Value


@dataclass(frozen=True)
class Model:
    """Everything about a run that is decided before the mesh exists."""

    scenario: Scenario
    phases: tuple[Phase, ...]
    fields: tuple[Field, ...]
    laws: Mapping[str, Provided]
    regions: Mapping[str, Region]
    gdim: int
    dirichlet: tuple[DirichletSpec, ...]
    natural: tuple[NaturalSpec, ...]
    initial: Mapping[str, float]
    quantities: tuple[str, ...]
    active_internal: frozenset[str] = frozenset()

    def field_index(self, name: str) -> int:
        return [f.name for f in self.fields].index(name)


def build_phases(scenario: Scenario, registry: Registry) -> tuple[Phase, ...]:
    phases = []
    for spec in scenario.phases:
        phase_type = registry.phases[spec.name]
        laws = {slot.key: registry.laws[(slot.kind, spec.laws[slot.key])].build(spec.parameters)
                for slot in phase_type.slots}
        phases.append(phase_type.build(spec.parameters, MappingProxyType(laws)))
    return tuple(phases)


def _known_providers(registry: Registry) -> dict[str, set[str]]:
    """Law name -> phase types that provide it with default parameters (for error hints)."""
    known: dict[str, set[str]] = {}
    for name, phase_type in registry.phases.items():
        try:
            defaults = {p.name: p.example() for p in phase_type.parameters}
            laws = {}
            for slot in phase_type.slots:
                law = registry.laws[(slot.kind, slot.default)]
                defaults.update({p.name: p.example() for p in law.parameters})
                laws[slot.key] = law.build(defaults)
            phase = phase_type.build(defaults, laws)
        except Exception:  # a phase that needs required parameters gives no hint
            continue
        for law in phase.laws:
            known.setdefault(law.name, set()).add(name)
    return known


def _unique(items, what: str) -> dict:
    seen: dict[str, str] = {}
    out = {}
    for phase, name, item in items:
        if name in seen:
            raise PluginError(f"{what} {name!r} is declared by phases {seen[name]!r} and {phase!r}")
        seen[name] = phase
        out[name] = item
    return out


def prepare(scenario: Scenario, registry: Registry) -> Model:
    """Build and cross-check the run's phases; raise ScenarioError / PluginError on bad input."""
    gtype = registry.geometries[scenario.geometry.kind]
    regions = gtype.regions(scenario.geometry.parameters, scenario.blame("geometry"))
    gdim = max(r.dim for r in regions.values())

    phases = build_phases(scenario, registry)
    fields = _unique(((p.name, f.name, f) for p in phases for f in p.fields), "field")
    naturals = _unique(((p.name, c.name, c) for p in phases for c in p.natural_conditions),
                       "natural boundary condition")
    outputs = _unique(((p.name, o.name, o) for p in phases for o in p.outputs), "output")
    internals = _unique(((p.name, v.name, v) for p in phases for v in p.internal), "internal variable")
    clash = (set(fields) & set(outputs)) | (set(fields) & set(internals)) | (set(outputs) & set(internals))
    if clash:
        raise PluginError(f"names used twice among fields, outputs and internal variables: {sorted(clash)}")
    for p in phases:
        for term in p.terms:
            if term.equation not in fields:
                raise PluginError(f"phase {p.name!r} adds a term to equation {term.equation!r}, but no "
                                  f"selected phase has that field (fields: {', '.join(fields)})")
    try:
        laws = resolve_laws(phases, _known_providers(registry))
    except PluginError as e:  # the scenario selected phases that do not work together
        raise ScenarioError(scenario.blame("phases"), "phases", str(e)) from None

    # initial values: a declared override wins
    initial: dict[str, float] = {}
    owner: dict[str, tuple[str, bool]] = {}
    for p in phases:
        for ic in p.initial:
            if ic.field not in fields:
                raise PluginError(f"phase {p.name!r} sets the initial value of unknown field {ic.field!r}")
            if ic.field in owner:
                other, other_overrides = owner[ic.field]
                if ic.overrides == other_overrides:
                    raise PluginError(f"initial value of {ic.field!r} is set by phases {other!r} and "
                                      f"{p.name!r}; one must declare an override")
                if not ic.overrides:
                    continue
            initial[ic.field] = ic.value
            owner[ic.field] = (p.name, ic.overrides)

    # boundary conditions
    facet_dim = gdim - 1
    dirichlet, natural = [], []
    dirichlet_keys = {}
    for name, f in fields.items():
        dirichlet_keys[name] = (name, None)
        if f.shape == VECTOR:
            for i, c in enumerate(COMPONENTS[:gdim]):
                dirichlet_keys[f"{name}_{c}"] = (name, i)
    for bc in scenario.boundary:
        where = f"boundary.{bc.region}"
        if bc.region not in regions or regions[bc.region].dim != facet_dim:
            facets = sorted(n for n, r in regions.items() if r.dim == facet_dim)
            raise ScenarioError(scenario.blame(where), where,
                                f"unknown boundary region {bc.region!r}; boundary regions of the "
                                f"geometry: {', '.join(facets)}" + did_you_mean(bc.region, facets))
        region = regions[bc.region]
        if bc.key in dirichlet_keys:
            field, component = dirichlet_keys[bc.key]
            value = bc.value
            if value.from_initial:
                value = dataclasses.replace(value, offset=initial.get(field, 0.0))
            if component is None and fields[field].shape == VECTOR:   # every component
                dirichlet.extend(DirichletSpec(region, field, i, value) for i in range(gdim))
            else:
                dirichlet.append(DirichletSpec(region, field, component, value))
        elif bc.key in naturals:
            if bc.value.from_initial:
                raise ScenarioError(scenario.blame(f"{where}.{bc.key}"), f"{where}.{bc.key}",
                                    "'initial' is only allowed for a field's Dirichlet value")
            natural.append(NaturalSpec(region, naturals[bc.key], bc.value))
        else:
            allowed = sorted(dirichlet_keys) + sorted(naturals)
            raise ScenarioError(scenario.blame(f"{where}.{bc.key}"), f"{where}.{bc.key}",
                                f"unknown condition {bc.key!r}; allowed: {', '.join(allowed)} "
                                "(a field or component sets a Dirichlet value; the others are "
                                "natural conditions of the selected phases)" + did_you_mean(bc.key, allowed))
    seen = set()
    for d in dirichlet:
        key = (d.region.name, d.field, d.component)
        if key in seen:
            raise ScenarioError(scenario.blame(f"boundary.{d.region.name}"), f"boundary.{d.region.name}",
                                f"field {d.field!r} is given two Dirichlet values on this region")
        seen.add(key)

    # quantities for probes and field output
    quantities = list(dirichlet_keys) + list(outputs) + list(internals)
    for probe in scenario.probes:
        where = f"probes.{probe.name}"
        if probe.quantity.startswith("curve."):
            if probe.quantity[6:] not in scenario.curves:
                raise ScenarioError(scenario.blame(f"{where}.quantity"), f"{where}.quantity",
                                    f"unknown curve {probe.quantity[6:]!r}; curves: "
                                    f"{', '.join(sorted(scenario.curves)) or 'none'}")
            continue
        if probe.quantity not in quantities:
            raise ScenarioError(scenario.blame(f"{where}.quantity"), f"{where}.quantity",
                                f"unknown quantity {probe.quantity!r}; available with these phases: "
                                f"{', '.join(quantities)}" + did_you_mean(probe.quantity, quantities))
        if probe.quantity in fields and fields[probe.quantity].shape == VECTOR and \
                probe.reduce not in ("normal_flux", "normal_average"):
            raise ScenarioError(scenario.blame(f"{where}.quantity"), f"{where}.quantity",
                                f"{probe.quantity!r} is a vector; probe one component "
                                f"({', '.join(f'{probe.quantity}_{c}' for c in COMPONENTS[:gdim])})")
        if probe.region != DOMAIN and probe.region not in regions:
            names = [DOMAIN] + sorted(regions)
            raise ScenarioError(scenario.blame(f"{where}.region"), f"{where}.region",
                                f"unknown region {probe.region!r}; allowed: {', '.join(names)}"
                                + did_you_mean(probe.region, names))
        on_boundary = probe.region != DOMAIN and regions[probe.region].dim == facet_dim
        if probe.reduce in ("normal_flux", "normal_average") and not on_boundary:
            raise ScenarioError(scenario.blame(f"{where}.reduce"), f"{where}.reduce",
                                f"{probe.reduce} is taken over a boundary region")
        if probe.reduce in ("minimum", "maximum") and on_boundary:
            raise ScenarioError(scenario.blame(f"{where}.reduce"), f"{where}.reduce",
                                f"{probe.reduce} is taken over a volume region or 'domain'")
    whole = list(fields) + list(outputs) + list(internals)
    for name in scenario.output_fields or ():
        if name not in whole:
            raise ScenarioError(scenario.blame("output.fields"), "output.fields",
                                f"unknown field {name!r}; available: {', '.join(whole)}" + did_you_mean(name, whole))

    for name, spec in scenario.slices.items():
        where = f"output.slices.{name}.quantity"
        if spec["quantity"] not in whole:
            raise ScenarioError(scenario.blame(where), where, f"unknown quantity {spec['quantity']!r}; "
                                f"available: {', '.join(whole)}" + did_you_mean(spec["quantity"], whole))
        if gdim < 3:
            raise ScenarioError(scenario.blame(f"output.slices.{name}"), f"output.slices.{name}",
                                "slices cut a 3D mesh; this one is 2D (plot its fields instead)")

    if scenario.geometry.motion == "updated" and not any(f.moves_mesh for f in fields.values()):
        raise ScenarioError(scenario.blame("geometry.motion"), "geometry.motion",
                            "'updated' needs a displacement field that moves the mesh; the selected "
                            "phases have none (select a solid)")

    requested = {p.quantity for p in scenario.probes} | set(scenario.output_fields or ()) | \
        {spec["quantity"] for spec in scenario.slices.values()}
    active = _active_internal(phases, laws, outputs, internals, requested)
    return Model(scenario, phases, tuple(fields.values()), laws, regions, gdim, tuple(dirichlet),
                 tuple(natural), MappingProxyType(initial), tuple(quantities), active)


def _active_internal(phases, laws, outputs, internals, requested) -> frozenset[str]:
    """Internal variables the run needs: exposed through a law that terms, requested outputs or
    other needed internal variables use (transitively), or requested themselves."""
    needed: set[str] = set()
    stack = [r for p in phases for t in p.terms for r in t.requires + t.optional if r in laws]
    stack += [r for name in requested if name in outputs for r in outputs[name].requires]
    active = {name for name in requested if name in internals}
    stack += [r for name in active for r in internals[name].requires]
    by_law = {v.law: v for v in internals.values()}
    while stack:
        name = stack.pop()
        if name in needed:
            continue
        needed.add(name)
        if name in laws:
            stack.extend(laws[name].law.requires)
        if name in by_law and by_law[name].name not in active:
            active.add(by_law[name].name)
            stack.extend(by_law[name].requires)
    return frozenset(active)

