"""benchmarks/calibrated_discretisation.py: its configurations are the shipped discretisations
applied to the calibrated model with the stage-2 fit's values, its ``fit`` configuration reproduces
that fit's RMSE against the 44 recordings (a real run, about 40 s), and the report of the committed
results holds together."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks import calibrated_discretisation as cd
from poroframe.core import scenario as sc

TABLES = ("geometry", "time", "solver")


def test_overrides_are_the_keys_that_differ_with_paths_made_absolute(tmp_path):
    model = {"geometry": {"mesh_file": "", "refinement": 0, "size_probe": 5e-4}, "time": {"dt": 1.0}}
    source = {"geometry": {"mesh_file": "../m.msh", "refinement": 0}, "time": {"dt": 1.0, "adaptive": True}}
    out = cd.discretisation_overrides(model, source, tmp_path / "scenarios")
    assert out == [f'geometry.mesh_file="{(tmp_path / "m.msh").resolve()}"', "time.adaptive=true"]


@pytest.mark.parametrize("name", ["quick", "defaults"])
def test_a_configuration_is_the_shipped_discretisation_on_the_calibrated_model(name):
    config = cd.BY_NAME[name]
    raw, _ = sc.apply_overrides(sc.read_toml(cd.SCENARIO), cd.overrides_of(config))
    shipped = sc.read_toml(cd.ROOT / "scenarios" / config.source)
    for table in TABLES:
        for key, value in shipped[table].items():
            if key == "mesh_file" and value:
                assert Path(raw[table][key]) == (cd.ROOT / "scenarios" / value).resolve()
            else:
                assert raw[table][key] == value, f"{table}.{key}"
    assert raw["phases"] == cd.model()["phases"]                      # the stage-2 fit's values
    assert raw["output"]["fields"] == [] and raw["output"]["plot"] is False


def test_the_split_configurations_change_the_mesh_or_the_steps_only():
    model = cd.model()
    steps, _ = sc.apply_overrides(model, cd.overrides_of(cd.BY_NAME["draft_steps"]))
    mesh, _ = sc.apply_overrides(model, cd.overrides_of(cd.BY_NAME["quick_mesh"]))
    defaults, quick = (sc.read_toml(cd.ROOT / "scenarios" / f) for f in ("phalanx_set2.toml", "phalanx_set2_quick.toml"))
    assert steps["geometry"] == model["geometry"] and mesh["time"] == model["time"] and mesh["solver"] == model["solver"]
    assert all(steps["time"][k] == v for k, v in defaults["time"].items())
    assert all(steps["solver"][k] == v for k, v in defaults["solver"].items())
    assert all(mesh["geometry"][k] == v for k, v in quick["geometry"].items())


def test_the_model_is_the_stage2_fit_on_the_draft_and_the_fit_configuration_the_calibrations():
    """Whatever phalanx_calibrated.toml ships, the benchmark's model is the stage-2 fit's values
    (archived, every digit) on the draft discretisation, which the main job ran until issue 18."""
    from poroframe.core.plugin import load_registry
    from poroframe.studies.calibration import load
    from poroframe.studies.ranges import scenario_value

    model, registry = cd.model(), load_registry()
    assert cd.overrides_of(cd.BY_NAME["fit"]) == cd.model_overrides() + list(
        sc.read_toml(cd.CALIBRATION)["calibration"]["set"])
    assert cd.overrides_of(cd.BY_NAME["draft"]) == cd.model_overrides() + list(cd.OUTPUT_OFF)
    draft = sc.read_toml(cd.DRAFT)
    for t in TABLES:
        assert all(model[t][k] == v for k, v in draft[t].items()), t
    fitted = {p["parameter"]: p["value"] for p in json.loads(cd.FITTED.read_text())["parameters"]}
    scenario = sc.parse(model, "model", registry)
    for p in load(cd.CALIBRATION, registry).parameters:
        assert scenario_value(scenario, p.key) == fitted[p.name], p.name


def test_the_fit_configuration_reproduces_the_fits_rmse(tmp_path):
    """The calibrated model on the calibration's reduced configuration, full protocol: its RMSE
    against the median of the 44 recordings is the one the fit archived (12.4 %-points)."""
    work, results = tmp_path / "work", tmp_path / "results"
    assert cd.main(["run", "--configs", "fit", "--work", str(work), "--results", str(results)]) == 0
    record = json.loads((results / "fit.json").read_text())
    assert record["status"] == "completed" and record["steps"] == 855
    assert cd.state_of(cd.BY_NAME["fit"], work, results) == "done"
    rows = cd.main(["report", "--results", str(results)])["rows"]
    assert [r["config"] for r in rows] == ["fit"]
    assert rows[0]["rmse"] == pytest.approx(cd.FIT_RMSE, abs=0.05) and rows[0]["recordings"] == 44
    assert rows[0]["reference"] == "fit" and rows[0]["ldf_pct_rms"] == 0.0   # the only run: its own reference
    text = (results / "calibrated_discretisation.md").read_text()
    assert "Not run yet: draft, draft_steps, quick_mesh, quick, defaults." in text


def test_the_steps_refit_runs_the_draft_steps_configuration_from_the_stage2_fit():
    """scenarios/calibrations/phalanx_all_tone_steps.toml: its runs are the benchmark's
    ``draft_steps`` configuration (checkpoints off, the tone's gate as fitted) and it starts from
    the stage-2 fit's values."""
    from poroframe.core.plugin import load_registry
    from poroframe.studies.calibration import load

    registry = load_registry()
    cal = load(cd.ROOT / "scenarios" / "calibrations" / "phalanx_all_tone_steps.toml", registry)
    assert cal.scenario == (cd.ROOT / "scenarios" / "phalanx_tone.toml").resolve()
    ran, _ = sc.apply_overrides(sc.read_toml(cal.scenario), list(cal.sets))
    benchmark, _ = sc.apply_overrides(sc.read_toml(cd.SCENARIO), cd.overrides_of(cd.BY_NAME["draft_steps"]))
    for t in TABLES:
        assert ran[t] == benchmark[t], t
    assert "checkpoint.every_steps=0" in cal.sets
    assert ran["phases"]["vascular_tone"]["openness_exponent"] == \
        benchmark["phases"]["vascular_tone"]["openness_exponent"]
    fitted = {p["parameter"]: p["value"] for p in json.loads(cd.FITTED.read_text())["parameters"]}
    for p in cal.parameters:
        assert p.nominal == fitted[p.name], p.name


def test_the_committed_report_is_its_results():
    """benchmarks/results/calibrated_discretisation/: the report is what its records give, and the
    fit's configuration there reproduces the fit's RMSE."""
    rows = cd.rows_of(cd.RESULTS)
    assert (cd.RESULTS / "calibrated_discretisation.md").read_text() == cd.report_md(rows)
    fit = next(r for r in rows if r["config"] == "fit")
    assert fit["rmse"] == pytest.approx(cd.FIT_RMSE, abs=0.05)
    assert all(r["status"] == "completed" for r in rows)
