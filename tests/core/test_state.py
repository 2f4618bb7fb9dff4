"""State-quantity resolution (poroframe.core.state): missing, duplicated, circular, overridden quantities."""

import pytest

from poroframe.errors import PluginError
from poroframe.core.phase import Phase, StateQuantity, Term
from poroframe.core.state import State, resolve_quantities


def quantity(name, requires=(), overrides=False, value=1.0):
    return StateQuantity(name, lambda s: value, "-", "test quantity", requires=requires, overrides=overrides)


def test_single_provider_is_chosen():
    resolved = resolve_quantities([Phase("a", quantities=(quantity("x.y"),)), Phase("b", terms=(Term("f", None, "t", ("x.y",)),))])
    assert resolved["x.y"].phase == "a"


def test_missing_quantity_names_the_consumer_and_the_quantity():
    with pytest.raises(PluginError, match=r"phase 'b' requires state quantity 'x.y', which no selected phase provides \(provided by phase a\)"):
        resolve_quantities([Phase("b", terms=(Term("f", None, "t", ("x.y",)),))], {"x.y": {"a"}})


def test_duplicated_quantity_names_both_phases():
    with pytest.raises(PluginError, match=r"'x.y' is provided by phases 'a' and 'b'"):
        resolve_quantities([Phase("a", quantities=(quantity("x.y"),)), Phase("b", quantities=(quantity("x.y"),))])


def test_declared_override_wins_regardless_of_order():
    for order in ([0, 1], [1, 0]):
        phases = [Phase("base", quantities=(quantity("x.y", value=1.0),)),
                  Phase("over", quantities=(quantity("x.y", overrides=True, value=2.0),))]
        resolved = resolve_quantities([phases[i] for i in order])
        assert resolved["x.y"].phase == "over"


def test_override_of_nothing_is_an_error():
    with pytest.raises(PluginError, match="overrides state quantity 'x.y', but no selected phase provides it"):
        resolve_quantities([Phase("over", quantities=(quantity("x.y", overrides=True),))])


def test_two_overrides_are_an_error():
    with pytest.raises(PluginError, match="overridden by phases 'o1' and 'o2'"):
        resolve_quantities([Phase("b", quantities=(quantity("x.y"),)), Phase("o1", quantities=(quantity("x.y", overrides=True),)),
                      Phase("o2", quantities=(quantity("x.y", overrides=True),))])


def test_circular_quantities_are_reported_with_their_phases():
    phases = [Phase("a", quantities=(quantity("l.a", requires=("l.b",)),)),
              Phase("b", quantities=(quantity("l.b", requires=("l.c",)),)),
              Phase("c", quantities=(quantity("l.c", requires=("l.a",)),))]
    with pytest.raises(PluginError, match=r"circular state quantities: l\.a \(a\) -> l\.b \(b\) -> l\.c \(c\) -> l\.a"):
        resolve_quantities(phases)


def test_requirements_of_an_overridden_quantity_do_not_count():
    phases = [Phase("base", quantities=(quantity("x.y", requires=("absent.quantity",)),)),
              Phase("over", quantities=(quantity("x.y", overrides=True),))]
    assert resolve_quantities(phases)["x.y"].phase == "over"


def _state(phases):
    quantities = resolve_quantities(phases)
    return State(fields={"f": 3.0}, previous_fields={"f": 1.0}, quantities=quantities, tests={}, measures=None)


def test_state_builds_quantities_once_and_at_the_previous_level():
    calls = []

    def build(s):
        calls.append(1)
        return 2 * s.field("f")

    state = _state([Phase("a", quantities=(StateQuantity("a.double", build, "-", "2f"),))])
    view = state.restricted(("a.double",), "test")
    assert view.quantity("a.double") == 6.0 and view.quantity("a.double") == 6.0
    assert view.previous.quantity("a.double") == 2.0
    assert len(calls) == 2


def test_undeclared_quantity_use_is_refused():
    state = _state([Phase("a", quantities=(quantity("a.x"),))])
    with pytest.raises(PluginError, match="uses state quantity 'a.x' without declaring it"):
        state.restricted((), "output 'q'").quantity("a.x")
