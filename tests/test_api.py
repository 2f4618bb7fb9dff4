"""poroframe.api: the Python interface for scripts and notebooks."""

from __future__ import annotations

import numpy as np
import pytest

import poroframe.api as pf
from poroframe.errors import ScenarioError
from tests.helpers import SCENARIOS, read_probes

TERZAGHI = SCENARIOS / "terzaghi_column.toml"
SHORT = {"time.end": 20.0, "time.dt": 1.0, "output.fields": []}


def test_overrides_are_written_as_toml_literals():
    assert pf.overrides_of({"time.dt": 0.25, "geometry.cells_y": 40, "output.plot": False,
                            "metadata.name": 'a "b"', "output.fields": ["u", "p_l"]}) == [
        "time.dt=0.25", "geometry.cells_y=40", "output.plot=false", 'metadata.name="a \\"b\\""',
        'output.fields=["u", "p_l"]']
    with pytest.raises(ScenarioError, match="time.dt"):
        pf.overrides_of({"time.dt": object()})


def test_load_applies_overrides_and_names_a_bad_key():
    scenario = pf.load(TERZAGHI, {"time.dt": 0.25, "geometry.cells_y": 40})
    assert scenario.time["dt"] == 0.25
    assert scenario.geometry.parameters["cells_y"] == 40
    with pytest.raises(ScenarioError, match="time.dtt"):
        pf.load(TERZAGHI, {"time.dtt": 0.25})
    with pytest.raises(ScenarioError, match="sweep"):
        pf.load(SCENARIOS / "column_biphasic.toml")
    assert len(pf.variants(SCENARIOS / "column_biphasic.toml")) == 3


def test_check_returns_the_model():
    model = pf.check(TERZAGHI)
    assert [f.name for f in model.fields] == ["u", "p_l"]
    assert [p.name for p in model.phases] == ["solid", "interstitial_fluid"]


def test_run_returns_the_results_as_data_frames(tmp_path):
    result = pf.run(TERZAGHI, tmp_path / "r", SHORT)
    assert result.status == "completed"
    assert result.directory == tmp_path / "r"
    probes = result.probes
    assert list(probes.columns) == ["p_bottom", "u_top"]
    assert probes.index.name == "time"
    np.testing.assert_array_equal(probes["p_bottom"].to_numpy(), read_probes(result.directory)["p_bottom"])
    assert probes.index[-1] == pytest.approx(20.0)
    assert len(result.steps) == result.statistics["steps"] == 20
    again = pf.results(tmp_path / "r")
    assert again.info == result.info
    scenario = pf.load(TERZAGHI, SHORT)         # a loaded scenario runs the same
    same = pf.run(scenario, tmp_path / "s")
    np.testing.assert_array_equal(same.probes.to_numpy(), probes.to_numpy())


@pytest.mark.mpi
def test_run_on_two_ranks_equals_serial(tmp_path):
    serial = pf.run(TERZAGHI, tmp_path / "one", SHORT)
    parallel = pf.run(TERZAGHI, tmp_path / "two", SHORT, ranks=2, timeout=600)
    assert parallel.status == "completed"
    np.testing.assert_allclose(parallel.probes.to_numpy(), serial.probes.to_numpy(), rtol=1e-8, atol=1e-14)
    with pytest.raises(ScenarioError, match="time.dtt"):
        pf.run(TERZAGHI, tmp_path / "bad", {"time.dtt": 1.0}, ranks=2, timeout=600)
    assert not (tmp_path / "bad").exists()
