"""Laws and their slots (poroframe.core.law): contracts checked at build time, parameter clashes, kind names."""

import itertools

import pytest

from poroframe.core import Law, LawSlot, Parameter, Phase, PhaseType, hookimpl
from poroframe.core import scenario as sc
from poroframe.core.law import build_law, fields_of, members
from poroframe.core.model import prepare
from poroframe.core.plugin import load_registry
from poroframe.core.schema import contract
from poroframe.errors import PluginError
from poroframe_builtins.laws.arctan_porosity import COMPRESSIBILITY
from poroframe_builtins.laws.contracts import POROSITY_LAW, Porosity, PorosityLaw, SaturationLaw
from tests.helpers import SCENARIOS

COLUMN = SCENARIOS / "column_monophasic.toml"
SLOT = LawSlot("porosity_law", POROSITY_LAW, "arctan", "vascular porosity law", PorosityLaw)


def plugin(*laws, phases=()):
    class Plugin:
        @hookimpl
        def poroframe_register_laws(self, register):
            for law in laws:
                register(law)

        @hookimpl
        def poroframe_register_phases(self, register):
            for phase in phases:
                register(phase)

    return Plugin()


def porosity_law(name, build, parameters=()):
    return Law(POROSITY_LAW, name, "a test law", tuple(parameters), build)


def column(registry, *sets):
    return sc.load(COLUMN, registry, list(sets))


# ----------------------------------------------------------------------------- contracts
def test_a_law_that_builds_a_pair_names_law_slot_and_what_is_missing():
    pair = porosity_law("pair", lambda p: (lambda gap, eps0: gap, lambda gap, eps0: gap), [COMPRESSIBILITY])
    registry = load_registry([plugin(pair)])
    with pytest.raises(PluginError, match=r"law 'pair' of kind 'vascular.porosity_law' \(slot "
                                          r"'porosity_law' of phase 'vascular'\) does not satisfy the "
                                          r"contract PorosityLaw: it is not callable as "
                                          r"law\(gap, initial_porosity\)"):
        prepare(column(registry, 'phases.vascular.porosity_law="pair"'), registry)


def test_a_law_with_the_wrong_arity_is_refused():
    with pytest.raises(PluginError, match=r"cannot be called as law\(gap, initial_porosity\)"):
        build_law(porosity_law("one", lambda p: (lambda gap: gap)), SLOT, "vascular", {})


def test_a_missing_method_is_named():
    slot = LawSlot("saturation_law", "cells.saturation_law", "arctan", "", SaturationLaw)
    law = Law("cells.saturation_law", "no_inverse", "", (), lambda p: (lambda plc: plc))
    with pytest.raises(PluginError, match=r"it has no law.inverse\(saturation\)"):
        build_law(law, slot, "cells", {})


def test_a_result_of_the_wrong_type_is_refused_when_called():
    built = build_law(porosity_law("tuple", lambda p: (lambda gap, eps0: (gap, eps0))), SLOT, "vascular", {})
    with pytest.raises(PluginError, match=r"law 'tuple' .* law\(\.\.\.\) returned tuple, but the contract "
                                          r"returns Porosity\(value, derivative\)"):
        built(1.0, 0.04)
    good = build_law(porosity_law("ok", lambda p: (lambda gap, eps0: Porosity(gap, eps0))), SLOT, "vascular", {})
    assert good(1.0, 0.04) == Porosity(1.0, 0.04)


def test_contract_description_has_signature_and_fields_with_units():
    (call,) = members(PorosityLaw)
    assert call.parameters == ("gap", "initial_porosity") and call.returns is Porosity
    assert [(n, u) for n, u, _ in fields_of(Porosity)] == [("value", "-"), ("derivative", "1/Pa")]
    text = "\n".join(contract(SLOT))
    assert "`PorosityLaw`" in text and "law(gap: Expr, initial_porosity: float) -> Porosity" in text
    assert "`value` [-]" in text and "`derivative` [1/Pa]" in text


def test_every_builtin_slot_declares_a_contract_its_laws_satisfy():
    registry = load_registry()
    for name, phase_type in registry.phases.items():
        for slot in phase_type.slots:
            assert slot.contract is not None, (name, slot.key)
            for law in registry.laws_of_kind(slot.kind).values():
                defaults = {p.name: p.example() for p in law.parameters}
                build_law(law, slot, name, defaults)


# ----------------------------------------------------------------------------- parameter clashes
def test_builtin_laws_do_not_clash_with_their_phase_or_each_other():
    registry = load_registry()
    for name, phase_type in registry.phases.items():
        options = [list(registry.laws_of_kind(slot.kind).values()) for slot in phase_type.slots]
        for laws in itertools.product(*options):
            names = [p.name for p in phase_type.parameters] + [s.key for s in phase_type.slots]
            names += [p.name for law in laws for p in law.parameters]
            assert len(names) == len(set(names)), (name, [law.name for law in laws])


def test_a_law_parameter_named_like_a_phase_parameter_is_an_error():
    leaky = porosity_law("leaky", lambda p: None,
                         [Parameter("permeability", "m^2", 1e-15, "wall permeability", float, 0.0, None)])
    registry = load_registry([plugin(leaky)])
    with pytest.raises(PluginError, match=r"phase 'vascular': parameter 'permeability' of law 'leaky' "
                                          r"\(kind 'vascular.porosity_law', slot 'porosity_law'\) has the "
                                          r"name of a parameter of phase 'vascular'"):
        column(registry, 'phases.vascular.porosity_law="leaky"', "phases.vascular.compressibility=1.0")


def test_a_law_parameter_named_like_another_laws_is_an_error():
    stiff = Law("vascular.permeability", "stiff", "a test law",
                (Parameter("compressibility", "Pa", 1.0, "clashes with the arctan porosity law's"),),
                lambda p: None)
    registry = load_registry([plugin(stiff)])
    with pytest.raises(PluginError, match=r"parameter 'compressibility' of law 'stiff' .* has the name of "
                                          r"a parameter of law 'arctan' \(kind 'vascular.porosity_law'"):
        column(registry, 'phases.vascular.permeability_law="stiff"')


# ----------------------------------------------------------------------------- one name, one concept
def test_a_law_kind_that_is_also_a_state_quantity_is_an_error():
    kind = "solid.volumetric_strain"                  # a state quantity of the solid
    odd = PhaseType("odd", "a phase whose slot kind is a state quantity", (),
                    lambda p, laws: Phase("odd"), slots=(LawSlot("strain_law", kind, "x", "a bad slot"),))
    registry = load_registry([plugin(Law(kind, "x", "a law", (), lambda p: None), phases=(odd,))])
    raw = sc.read_toml(SCENARIOS / "terzaghi_column.toml")
    raw["phases"]["odd"] = {}
    with pytest.raises(PluginError, match=r"'solid.volumetric_strain' is both the law kind of slot "
                                          r"'strain_law' of phase 'odd' and a state quantity of phase 'solid'"):
        prepare(sc.parse(raw, "test", registry), registry)


def test_builtin_law_kinds_are_no_state_quantities():
    registry = load_registry()
    model = prepare(sc.load(SCENARIOS / "column_monophasic.toml", registry), registry)
    kinds = {kind for kind, _ in registry.laws}
    assert kinds.isdisjoint(model.quantities) and "vascular.porosity" in model.quantities


def test_the_old_names_still_work():
    from poroframe.core.phase import ConstitutiveLaw
    from poroframe.core.state import resolve_laws, resolve_quantities

    assert ConstitutiveLaw is Law and resolve_laws is resolve_quantities
    with pytest.raises(TypeError, match="StateQuantity"):
        Law("x.y", lambda s: 1.0, "-", "a state quantity written the old way", ("a.b",))
