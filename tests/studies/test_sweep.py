"""Scenario sweeps (poroframe.studies.sweep)."""

import pytest

from poroframe.errors import ScenarioError
from poroframe.studies.sweep import variants


def test_variants_are_the_cartesian_product_with_readable_labels():
    v = variants({"sweep": {"phases.cells.viscosity": [1.0, 20.0], "time.dt": [0.5, 1]}}, "f.toml")
    assert [label for label, _ in v] == ["cells.viscosity=1.0,time.dt=0.5", "cells.viscosity=1.0,time.dt=1",
                                         "cells.viscosity=20.0,time.dt=0.5", "cells.viscosity=20.0,time.dt=1"]
    assert v[0][1] == ["phases.cells.viscosity=1.0", "time.dt=0.5"]


def test_no_sweep_is_no_variant():
    assert variants({"time": {}}, "f.toml") == []


@pytest.mark.parametrize("table,words", [({"time.dt": []}, "non-empty list"), ({"dt": [1.0]}, "dotted")])
def test_bad_sweeps(table, words):
    with pytest.raises(ScenarioError, match=words):
        variants({"sweep": table}, "f.toml")
