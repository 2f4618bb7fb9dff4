"""The summary figure: units of every probe column, readable prefixes, the figure itself."""

from __future__ import annotations

import numpy as np

import poroframe.api as pf
from poroframe.run.summary import Band, draw, probe_unit, readable
from tests.helpers import SCENARIOS


def test_every_probe_of_the_main_job_has_its_unit():
    model = pf.check(SCENARIOS / "oxygen_phalanx.toml")
    units = {spec.name: probe_unit(model, spec) for spec in model.scenario.probes}
    assert units["ldf_pct"] == "%"                       # relative to its value at 5 s
    assert units["u_probe"] == "m" and units["load"] == "Pa" and units["pO2_mean_ldf"] == "mmHg"
    assert units["hypoxic_volume"] == "m^3" and units["hypoxia_dose"] == "m^3 s"
    assert units["o2_supply"] == "kg/s"                  # a density integrated over the volume
    assert all(units.values()), units


def test_readable_prefixes():
    assert readable("Pa", np.array([0.0, 31600.0])) == (1e-3, "kPa")
    assert readable("m^3", np.array([2.4e-10])) == (1e9, "mm^3")
    assert readable("m", np.array([3e-5])) == (1e6, "µm")
    assert readable("%", np.array([250.0])) == (1.0, "%")
    assert readable("Pa", np.array([np.nan, 0.0])) == (1.0, "Pa")


def test_the_figure_is_drawn_with_its_band(tmp_path):
    t = np.linspace(0.0, 10.0, 11)
    (tmp_path / "probes.csv").write_text("time,a,b\n" + "".join(f"{x},{x * 1e3},{2 * x}\n" for x in t))
    band = Band("a", t, t * 1e3, t * 900.0, t * 1100.0, "data")
    png = draw(tmp_path / "probes.csv", tmp_path / "summary.png", "test", [["a"], ["b"]],
               {"a": "Pa", "b": "m^3"}, band)
    assert png.stat().st_size > 10_000


def test_a_run_writes_its_summary_with_the_reference_band(tmp_path):
    from tests.helpers import SCENARIOS as S

    overrides = {"time.end": 30.0, "output.fields": [],
                 "output.summary": {"panels": [["p_bottom"], ["u_top"]],
                                    "reference": {"kind": "ldf", "probe": "p_bottom", "data": "../data/ldf"}}}
    result = pf.run(S / "terzaghi_column.toml", tmp_path / "r", overrides)
    assert (result.directory / "summary.png").stat().st_size > 10_000
    assert (result.directory / "probes.png").is_file()


def test_a_missing_reference_folder_is_refused_before_anything_is_written(tmp_path):
    import pytest

    from poroframe.errors import ScenarioError
    from tests.helpers import SCENARIOS as S

    overrides = {"time.end": 2.0, "output.summary": {"panels": ["p_bottom"],
                                                     "reference": {"kind": "ldf", "probe": "p_bottom",
                                                                   "data": "no/such/folder"}}}
    with pytest.raises(ScenarioError, match="output.summary.reference.data"):
        pf.run(S / "terzaghi_column.toml", tmp_path / "r", overrides)
    assert not (tmp_path / "r").exists()
