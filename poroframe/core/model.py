"""From a validated scenario to the cross-checked phases, state quantities and conditions of one
run, before any mesh exists."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping

from poroframe.errors import PluginError, ScenarioError
from poroframe.core.geometry import Region
from poroframe.core.law import build_law
from poroframe.core.load import Value
from poroframe.core.parameter import did_you_mean
from poroframe.core.phase import (COMPONENTS, VECTOR, Field, InternalVariable, NaturalCondition, Output,
                                  Phase, PhaseType)
from poroframe.core.plugin import Registry
from poroframe.core.scenario import Scenario
from poroframe.core.state import Provided, resolve_quantities

DOMAIN = "domain"
BOUNDARY_REDUCTIONS = ("normal_flux", "normal_average")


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
    """Everything about a run that is decided before the mesh exists.

    ``quantities``: the resolved state quantities; ``probe_quantities``: the names a probe or
    field output may use (fields and their components, outputs, internal variables).
    """

    scenario: Scenario
    phases: tuple[Phase, ...]
    fields: tuple[Field, ...]
    quantities: Mapping[str, Provided]
    regions: Mapping[str, Region]
    gdim: int
    dirichlet: tuple[DirichletSpec, ...]
    natural: tuple[NaturalSpec, ...]
    initial: Mapping[str, float]
    probe_quantities: tuple[str, ...]
    active_internal: frozenset[str] = frozenset()

    @property
    def laws(self) -> Mapping[str, Provided]:
        """The former name of :attr:`quantities`."""
        return self.quantities

    def field_index(self, name: str) -> int:
        return [f.name for f in self.fields].index(name)


@dataclass(frozen=True)
class Declared:
    """The names the selected phases declare, each unique across phases."""

    fields: Mapping[str, Field]
    naturals: Mapping[str, NaturalCondition]
    outputs: Mapping[str, Output]
    internals: Mapping[str, InternalVariable]

    @property
    def whole(self) -> list[str]:
        """What field output and slices may name."""
        return list(self.fields) + list(self.outputs) + list(self.internals)


# ----------------------------------------------------------------------------- phases
def build_laws(phase_type: PhaseType, parameters: Mapping[str, Any], chosen: Mapping[str, str],
               registry: Registry) -> Mapping[str, Any]:
    """Slot key -> what the chosen law built, checked against the slot's contract."""
    return MappingProxyType({slot.key: build_law(registry.laws[(slot.kind, chosen[slot.key])], slot,
                                              phase_type.name, parameters)
                             for slot in phase_type.slots})


def build_phases(scenario: Scenario, registry: Registry) -> tuple[Phase, ...]:
    phases = []
    for spec in scenario.phases:
        phase_type = registry.phases[spec.name]
        laws = build_laws(phase_type, spec.parameters, spec.laws, registry)
        phases.append(phase_type.build(spec.parameters, laws))
    return tuple(phases)


def _known_providers(registry: Registry) -> dict[str, set[str]]:
    """Quantity name -> phase types that provide it with default parameters (for error hints)."""
    known: dict[str, set[str]] = {}
    for name, phase_type in registry.phases.items():
        try:
            defaults = {p.name: p.example() for p in phase_type.parameters}
            for slot in phase_type.slots:
                law = registry.laws[(slot.kind, slot.default)]
                defaults.update({p.name: p.example() for p in law.parameters})
            chosen = {slot.key: slot.default for slot in phase_type.slots}
            phase = phase_type.build(defaults, build_laws(phase_type, defaults, chosen, registry))
        except Exception:  # a phase that needs required parameters gives no hint
            continue
        for quantity in phase.quantities:
            known.setdefault(quantity.name, set()).add(name)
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


def _declared(phases: tuple[Phase, ...]) -> Declared:
    """Fields, natural conditions, outputs and internal variables, each name used once."""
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
    return Declared(fields, naturals, outputs, internals)


def _resolve(scenario: Scenario, registry: Registry, phases: tuple[Phase, ...]) -> Mapping[str, Provided]:
    """The state quantities, one provider each; no name both a quantity and a law kind."""
    try:
        quantities = resolve_quantities(phases, _known_providers(registry))
    except PluginError as e:  # the scenario selected phases that do not work together
        raise ScenarioError(scenario.blame("phases"), "phases", str(e)) from None
    for spec in scenario.phases:
        for slot in registry.phases[spec.name].slots:
            if slot.kind in quantities:
                raise PluginError(f"{slot.kind!r} is both the law kind of slot {slot.key!r} of phase "
                                  f"{spec.name!r} and a state quantity of phase "
                                  f"{quantities[slot.kind].phase!r}; one name, one concept: rename one")
    return quantities


def _initial_values(phases: tuple[Phase, ...], fields: Mapping[str, Field]) -> dict[str, float]:
    """Initial values of the fields; a declared override wins."""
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
    return initial


# ----------------------------------------------------------------------------- boundary conditions
def _dirichlet_keys(fields: Mapping[str, Field], gdim: int) -> dict[str, tuple[str, int | None]]:
    """Boundary key -> (field, component or None): each field, and each component of a vector."""
    keys = {}
    for name, f in fields.items():
        keys[name] = (name, None)
        if f.shape == VECTOR:
            for i, c in enumerate(COMPONENTS[:gdim]):
                keys[f"{name}_{c}"] = (name, i)
    return keys


def _boundary_region(scenario: Scenario, regions: Mapping[str, Region], region: str, facet_dim: int) -> Region:
    where = f"boundary.{region}"
    if region not in regions or regions[region].dim != facet_dim:
        facets = sorted(n for n, r in regions.items() if r.dim == facet_dim)
        raise ScenarioError(scenario.blame(where), where,
                            f"unknown boundary region {region!r}; boundary regions of the "
                            f"geometry: {', '.join(facets)}" + did_you_mean(region, facets))
    return regions[region]


def _boundary_conditions(scenario: Scenario, regions: Mapping[str, Region], gdim: int, declared: Declared,
                         keys: Mapping[str, tuple[str, int | None]], initial: Mapping[str, float]):
    """(Dirichlet specs, natural specs) of ``[boundary.REGION]``, each key checked."""
    dirichlet, natural = [], []
    for bc in scenario.boundary:
        where = f"boundary.{bc.region}"
        region = _boundary_region(scenario, regions, bc.region, gdim - 1)
        if bc.key in keys:
            field, component = keys[bc.key]
            value = bc.value
            if value.from_initial:
                value = dataclasses.replace(value, offset=initial.get(field, 0.0))
            if component is None and declared.fields[field].shape == VECTOR:   # every component
                dirichlet.extend(DirichletSpec(region, field, i, value) for i in range(gdim))
            else:
                dirichlet.append(DirichletSpec(region, field, component, value))
        elif bc.key in declared.naturals:
            if bc.value.from_initial:
                raise ScenarioError(scenario.blame(f"{where}.{bc.key}"), f"{where}.{bc.key}",
                                    "'initial' is only allowed for a field's Dirichlet value")
            natural.append(NaturalSpec(region, declared.naturals[bc.key], bc.value))
        else:
            allowed = sorted(keys) + sorted(declared.naturals)
            raise ScenarioError(scenario.blame(f"{where}.{bc.key}"), f"{where}.{bc.key}",
                                f"unknown condition {bc.key!r}; allowed: {', '.join(allowed)} "
                                "(a field or component sets a Dirichlet value; the others are "
                                "natural conditions of the selected phases)" + did_you_mean(bc.key, allowed))
    _no_two_dirichlet_values(scenario, dirichlet)
    return tuple(dirichlet), tuple(natural)


def _no_two_dirichlet_values(scenario: Scenario, dirichlet) -> None:
    seen = set()
    for d in dirichlet:
        key = (d.region.name, d.field, d.component)
        if key in seen:
            raise ScenarioError(scenario.blame(f"boundary.{d.region.name}"), f"boundary.{d.region.name}",
                                f"field {d.field!r} is given two Dirichlet values on this region")
        seen.add(key)


# ----------------------------------------------------------------------------- probes and output
def _check_probe(scenario: Scenario, probe, regions: Mapping[str, Region], gdim: int, declared: Declared,
                 names: list[str]) -> None:
    where = f"probes.{probe.name}"

    def bad(key: str, message: str) -> ScenarioError:
        return ScenarioError(scenario.blame(f"{where}.{key}"), f"{where}.{key}", message)

    if probe.quantity.startswith("curve."):
        if probe.quantity[6:] not in scenario.curves:
            raise bad("quantity", f"unknown curve {probe.quantity[6:]!r}; curves: "
                                  f"{', '.join(sorted(scenario.curves)) or 'none'}")
        return
    if probe.quantity not in names:
        raise bad("quantity", f"unknown quantity {probe.quantity!r}; available with these phases: "
                              f"{', '.join(names)}" + did_you_mean(probe.quantity, names))
    fields = declared.fields
    if probe.quantity in fields and fields[probe.quantity].shape == VECTOR and \
            probe.reduce not in BOUNDARY_REDUCTIONS:
        raise bad("quantity", f"{probe.quantity!r} is a vector; probe one component "
                              f"({', '.join(f'{probe.quantity}_{c}' for c in COMPONENTS[:gdim])})")
    if probe.region != DOMAIN and probe.region not in regions:
        allowed = [DOMAIN] + sorted(regions)
        raise bad("region", f"unknown region {probe.region!r}; allowed: {', '.join(allowed)}"
                            + did_you_mean(probe.region, allowed))
    on_boundary = probe.region != DOMAIN and regions[probe.region].dim == gdim - 1
    if probe.reduce in BOUNDARY_REDUCTIONS and not on_boundary:
        raise bad("reduce", f"{probe.reduce} is taken over a boundary region")
    if probe.reduce in ("minimum", "maximum") and on_boundary:
        raise bad("reduce", f"{probe.reduce} is taken over a volume region or 'domain'")


def _check_output(scenario: Scenario, gdim: int, declared: Declared) -> None:
    """``[output] fields``, the slices' quantities and the mesh motion against the phases."""
    whole = declared.whole
    for name in scenario.output_fields or ():
        if name not in whole:
            raise ScenarioError(scenario.blame("output.fields"), "output.fields",
                                f"unknown field {name!r}; available: {', '.join(whole)}"
                                + did_you_mean(name, whole))
    for name, spec in scenario.slices.items():
        where = f"output.slices.{name}.quantity"
        if spec["quantity"] not in whole:
            raise ScenarioError(scenario.blame(where), where, f"unknown quantity {spec['quantity']!r}; "
                                f"available: {', '.join(whole)}" + did_you_mean(spec["quantity"], whole))
        if gdim < 3:
            raise ScenarioError(scenario.blame(f"output.slices.{name}"), f"output.slices.{name}",
                                "slices cut a 3D mesh; this one is 2D (plot its fields instead)")
    if scenario.geometry.motion == "updated" and not any(f.moves_mesh for f in declared.fields.values()):
        raise ScenarioError(scenario.blame("geometry.motion"), "geometry.motion",
                            "'updated' needs a displacement field that moves the mesh; the selected "
                            "phases have none (select a solid)")


def _requested(scenario: Scenario) -> set[str]:
    """What the probes, field output and slices ask for."""
    return {p.quantity for p in scenario.probes} | set(scenario.output_fields or ()) | \
        {spec["quantity"] for spec in scenario.slices.values()}


# ----------------------------------------------------------------------------- the model
def prepare(scenario: Scenario, registry: Registry) -> Model:
    """Build and cross-check the run's phases; raise ScenarioError / PluginError on bad input.

    It builds no mesh and no form, so that ``poroframe check`` and ``poroframe run`` reject bad
    input (boundary keys, probe quantities, output fields, regions, state quantities) before
    anything is computed.
    """
    regions = registry.geometries[scenario.geometry.kind].regions(scenario.geometry.parameters,
                                                                  scenario.blame("geometry"))
    gdim = max(r.dim for r in regions.values())
    phases = build_phases(scenario, registry)
    declared = _declared(phases)
    quantities = _resolve(scenario, registry, phases)
    initial = _initial_values(phases, declared.fields)
    keys = _dirichlet_keys(declared.fields, gdim)
    dirichlet, natural = _boundary_conditions(scenario, regions, gdim, declared, keys, initial)
    probe_quantities = list(keys) + list(declared.outputs) + list(declared.internals)
    for probe in scenario.probes:
        _check_probe(scenario, probe, regions, gdim, declared, probe_quantities)
    _check_output(scenario, gdim, declared)
    active = _active_internal(phases, quantities, declared.outputs, declared.internals, _requested(scenario))
    return Model(scenario, phases, tuple(declared.fields.values()), quantities, regions, gdim, dirichlet,
                 natural, MappingProxyType(initial), tuple(probe_quantities), active)


def _active_internal(phases, quantities, outputs, internals, requested) -> frozenset[str]:
    """Internal variables the run needs: exposed through a state quantity that terms, requested
    outputs or other needed internal variables use (transitively), or requested themselves."""
    needed: set[str] = set()
    stack = [r for p in phases for t in p.terms for r in t.requires + t.optional if r in quantities]
    stack += [r for name in requested if name in outputs for r in outputs[name].requires]
    active = {name for name in requested if name in internals}
    stack += [r for name in active for r in internals[name].requires]
    by_quantity = {v.quantity: v for v in internals.values()}
    while stack:
        name = stack.pop()
        if name in needed:
            continue
        needed.add(name)
        if name in quantities:
            stack.extend(quantities[name].quantity.requires + quantities[name].quantity.optional)
        if name in by_quantity and by_quantity[name].name not in active:
            active.add(by_quantity[name].name)
            stack.extend(by_quantity[name].requires)
    return frozenset(active)
