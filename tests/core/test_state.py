"""State-law resolution (poroframe.core.state): missing, duplicated, circular, overridden laws."""

import pytest

from poroframe.errors import PluginError
from poroframe.core.phase import Law, Phase, Term
from poroframe.core.state import State, resolve_laws


def law(name, requires=(), overrides=False, value=1.0):
    return Law(name, lambda s: value, "-", "test law", requires=requires, overrides=overrides)


def test_single_provider_is_chosen():
    resolved = resolve_laws([Phase("a", laws=(law("x.y"),)), Phase("b", terms=(Term("f", None, "t", ("x.y",)),))])
    assert resolved["x.y"].phase == "a"


def test_missing_law_names_the_consumer_and_the_law():
    with pytest.raises(PluginError, match=r"phase 'b' requires state law 'x.y', which no selected phase provides \(provided by phase a\)"):
        resolve_laws([Phase("b", terms=(Term("f", None, "t", ("x.y",)),))], {"x.y": {"a"}})


def test_duplicated_law_names_both_phases():
    with pytest.raises(PluginError, match=r"'x.y' is provided by phases 'a' and 'b'"):
        resolve_laws([Phase("a", laws=(law("x.y"),)), Phase("b", laws=(law("x.y"),))])


def test_declared_override_wins_regardless_of_order():
    for order in ([0, 1], [1, 0]):
        phases = [Phase("base", laws=(law("x.y", value=1.0),)),
                  Phase("over", laws=(law("x.y", overrides=True, value=2.0),))]
        resolved = resolve_laws([phases[i] for i in order])
        assert resolved["x.y"].phase == "over"


def test_override_of_nothing_is_an_error():
    with pytest.raises(PluginError, match="overrides state law 'x.y', but no selected phase provides it"):
        resolve_laws([Phase("over", laws=(law("x.y", overrides=True),))])


def test_two_overrides_are_an_error():
    with pytest.raises(PluginError, match="overridden by phases 'o1' and 'o2'"):
        resolve_laws([Phase("b", laws=(law("x.y"),)), Phase("o1", laws=(law("x.y", overrides=True),)),
                      Phase("o2", laws=(law("x.y", overrides=True),))])


def test_circular_laws_are_reported_with_their_phases():
    phases = [Phase("a", laws=(law("l.a", requires=("l.b",)),)),
              Phase("b", laws=(law("l.b", requires=("l.c",)),)),
              Phase("c", laws=(law("l.c", requires=("l.a",)),))]
    with pytest.raises(PluginError, match=r"circular state laws: l\.a \(a\) -> l\.b \(b\) -> l\.c \(c\) -> l\.a"):
        resolve_laws(phases)


def test_requirements_of_an_overridden_law_do_not_count():
    phases = [Phase("base", laws=(law("x.y", requires=("absent.law",)),)),
              Phase("over", laws=(law("x.y", overrides=True),))]
    assert resolve_laws(phases)["x.y"].phase == "over"


def _state(phases):
    laws = resolve_laws(phases)
    return State(fields={"f": 3.0}, previous_fields={"f": 1.0}, laws=laws, tests={}, measures=None)


def test_state_builds_laws_once_and_at_the_previous_level():
    calls = []

    def build(s):
        calls.append(1)
        return 2 * s.field("f")

    state = _state([Phase("a", laws=(Law("a.double", build, "-", "2f"),))])
    view = state.restricted(("a.double",), "test")
    assert view.law("a.double") == 6.0 and view.law("a.double") == 6.0
    assert view.previous.law("a.double") == 2.0
    assert len(calls) == 2


def test_undeclared_law_use_is_refused():
    state = _state([Phase("a", laws=(law("a.x"),))])
    with pytest.raises(PluginError, match="uses state law 'a.x' without declaring it"):
        state.restricted((), "output 'q'").law("a.x")
