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


def test_sweep_runs_every_variant(tmp_path):
    runs = pf.sweep(SCENARIOS / "column_biphasic.toml", tmp_path / "sweep",
                    {"time.end": 12.0, "output.fields": [], "output.plot": False})
    assert len(runs) == 3 and all(r.status == "completed" for r in runs.values())
    assert all(r.directory.parent == tmp_path / "sweep" for r in runs.values())
    finals = {label: r.probes.iloc[-1].to_numpy() for label, r in runs.items()}
    assert len({tuple(v) for v in finals.values()}) == 3          # the variants differ


def test_a_sensitivity_study_from_python(tmp_path):
    study = tmp_path / "study.toml"
    study.write_text(f"""[study]
name = "s"
scenario = "{TERZAGHI}"
method = "study"
samples = 2
pair_samples = 0
seed = 1
jobs = 1
set = ["time.end=20.0", "output.fields=[]", "output.plot=false"]
[parameters.E]
key = "phases.solid.E"
minimum = 2e3
maximum = 1e4
[quantities.p]
probe = "p_bottom"
reduce = "mean"
start = 15.0
""")
    summary = pf.sensitivity(study, tmp_path / "out")
    assert summary["runs"] == 3 and not summary["failed_or_missing"]
    assert [row["parameter"] for row in summary["indices"]] == ["E"]
    assert pf.table(tmp_path / "out" / "indices.csv").shape[0] >= 1


def test_a_calibration_from_python(tmp_path):
    import math

    from tests.studies.models import write_recordings
    from tests.studies.test_calibration import WAVE, wave_plugin

    (tmp_path / "wave.toml").write_text(WAVE)
    t = np.arange(0.0, 100.0 + 1e-9, 5.0)
    write_recordings(tmp_path / "data", t, 100 + 40 * np.sin(2 * math.pi * (1 + 4 * 0.7) * t / 100) + 30 * 0.3,
                     noise=0.0, copies=4, seed=1)
    (tmp_path / "c.toml").write_text("""[calibration]\nname = "w"\nscenario = "wave.toml"\ndata = "data"
subjects = ["900"]\noptimiser = "least_squares"\njobs = 0\ntolerance = 1e-8\nmax_iterations = 20
[parameters.b]\nkey = "phases.wave.b"\nminimum = 0.0\nmaximum = 1.0\ninitial = 0.5
[parameters.a]\nkey = "phases.wave.a"\nminimum = 0.6\nmaximum = 0.8\ninitial = 0.69
""")
    fit = pf.calibrate(tmp_path / "c.toml", tmp_path / "fit", plugins=pf.registry([wave_plugin()]))
    values = {p["parameter"]: p["value"] for p in fit["parameters"]}
    assert values["a"] == pytest.approx(0.7, abs=1e-3) and values["b"] == pytest.approx(0.3, abs=1e-3)
    assert (tmp_path / "fit" / "fitted.toml").is_file()
