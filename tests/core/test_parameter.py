"""Declared parameters (poroframe.core.parameter)."""

import pytest

from poroframe.errors import ScenarioError
from poroframe.core.parameter import REQUIRED, Parameter, validate_table

K = Parameter("k", "m^2", 1e-14, "permeability", float, 0.0, None, open_minimum=True)
NU = Parameter("nu", "-", REQUIRED, "Poisson", float, -1.0, 0.5, open_minimum=True, open_maximum=True)
N = Parameter("n", "-", 3, "count", int, 1, 10)


@pytest.mark.parametrize("p,value,words", [
    (K, 0.0, "out of range"), (K, -1.0, "out of range"), (NU, 0.5, "(-1, 0.5)"), (NU, True, "expected a number"),
    (N, 2.5, "expected an integer"), (N, 11, "[1, 10]"), (K, float("nan"), "not finite"), (K, "1e-14", "expected a number"),
])
def test_bad_values(p, value, words):
    with pytest.raises(ScenarioError) as e:
        p.validate(value, "file.toml", "t.key")
    assert words in str(e.value) and "file.toml: [t.key]" in str(e.value)


def test_table_defaults_required_and_unknown():
    values = validate_table((K, NU), {"nu": 0.3}, "f.toml", "phases.x")
    assert values == {"k": 1e-14, "nu": 0.3}
    with pytest.raises(ScenarioError, match=r"\[phases.x.nu\]: missing required key"):
        validate_table((K, NU), {}, "f.toml", "phases.x")
    with pytest.raises(ScenarioError, match="unknown key 'kk' \\(did you mean 'k'\\?\\)"):
        validate_table((K, NU), {"kk": 1.0, "nu": 0.3}, "f.toml", "phases.x")


def test_int_accepts_integral_float():
    assert N.validate(4.0, "f", "n") == 4 and isinstance(N.validate(4.0, "f", "n"), int)


def test_a_parameter_declared_twice_is_an_error():
    from poroframe.errors import PluginError

    twice = (Parameter("k", "m^2", 1.0, "first"), Parameter("k", "m^2", 2.0, "second"))
    with pytest.raises(PluginError, match=r"\[phases.x\]: parameters declared twice: k"):
        validate_table(twice, {}, "test.toml", "phases.x")
