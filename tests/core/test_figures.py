"""[output.summary]: panels of existing probes, a registered target kind's band behind a drawn probe."""

from __future__ import annotations

import pytest

import poroframe.api as pf
from poroframe.errors import ScenarioError
from tests.helpers import SCENARIOS

OXYGEN = SCENARIOS / "oxygen_phalanx.toml"


def test_the_main_job_declares_its_summary():
    spec = pf.load(OXYGEN).summary
    assert spec.panels == (("ldf_pct",), ("pO2_mean_ldf",), ("hypoxic_volume",), ("tone_signal_ldf",), ("load",))
    assert spec.reference.kind == "ldf" and spec.reference.probe == "ldf_pct"
    assert spec.reference.values["group"] == "all"


@pytest.mark.parametrize("override, key, words", [
    ({"output.summary.panels": [["ldf"]]}, "output.summary.panels", "did you mean 'ldf_pct'"),
    ({"output.summary.panels": "ldf_pct"}, "output.summary.panels", "a list of panels"),
    ({"output.summary.panels": [[1]]}, "output.summary.panels", "a probe name"),
    ({"output.summary.colour": "red"}, "output.summary", "colour"),
    ({"output.summary.reference.kind": "ldff"}, "output.summary.reference.kind", "did you mean 'ldf'"),
    ({"output.summary.reference.probe": "load_x"}, "output.summary.reference.probe", "is not drawn"),
    ({"output.summary.reference.group": "kids"}, "output.summary.reference.group", "'all', 'men', 'women'"),
    ({"output.summary.reference.date": "x"}, "output.summary.reference", "date"),
])
def test_a_wrong_summary_is_refused_naming_the_key(override, key, words):
    with pytest.raises(ScenarioError) as e:
        pf.load(OXYGEN, override)
    assert key in str(e.value) and words in str(e.value)
