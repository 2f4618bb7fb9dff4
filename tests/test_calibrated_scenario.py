"""scenarios/phalanx_calibrated.toml is what it says: the model of the fit with the lowest BIC among
the comparison's finished fits (read from benchmarks/results/archive, as in a clean clone), with the
values, to all digits, of that model's refit on a finer discretisation (issue 18), that refit's
model settings and the discretisation it ran; the main job is built on it."""

from __future__ import annotations

import json

import pytest

from benchmarks import calibration_compare as cc
from poroframe.core import scenario as sc
from poroframe.core.plugin import load_registry
from poroframe.studies.calibration import load
from poroframe.studies.ranges import scenario_value
from tests.helpers import ROOT, SCENARIOS

CALIBRATED = SCENARIOS / "phalanx_calibrated.toml"
SELECTED = "phalanx_all_tone_stage2"             # the model: the lowest BIC of the comparison
FIT = "phalanx_all_tone_corrected"               # its values: that model refitted (calibration_compare REFITS)
ARCHIVED = cc.ARCHIVE / "calibration_tone_steps" / "fit.json"
MODEL_SETTINGS = ("phases.vascular_tone.openness_exponent",)   # the fits' `set` keys that are model, not configuration
RUN_TABLES = ("geometry", "time", "solver", "discretisation")  # what the fit's coarse runs ran


@pytest.fixture(scope="module")
def registry():
    return load_registry()


@pytest.fixture(scope="module")
def calibration(registry):
    return load(SCENARIOS / "calibrations" / f"{FIT}.toml", registry)


def test_the_refit_is_of_the_selected_model(registry, calibration):
    selected = load(SCENARIOS / "calibrations" / f"{SELECTED}.toml", registry)
    assert [(p.name, p.key) for p in calibration.parameters] == [(p.name, p.key) for p in selected.parameters]
    assert FIT in {name for name, *_ in cc.REFITS}
    for key in MODEL_SETTINGS:
        assert [s for s in calibration.sets if s.startswith(key + "=")] == \
            [s for s in selected.sets if s.startswith(key + "=")], key


def test_the_scenario_runs_what_the_fit_ran(calibration):
    """The shipped model's discretisation is the fit's (its scenario with its `set` applied): the
    values are fitted for these steps and this mesh, corrected by the fine runs' difference."""
    ran, _ = sc.apply_overrides(sc.read_toml(calibration.scenario), list(calibration.sets))
    shipped = sc.read_toml(CALIBRATED)
    for table in RUN_TABLES:
        assert {k: v for k, v in shipped.get(table, {}).items()} == ran.get(table, {}), table


def test_the_values_are_the_archived_fits(registry, calibration):
    fit = json.loads(ARCHIVED.read_text())
    scenario = sc.load(CALIBRATED, registry)
    values = {p["parameter"]: p["value"] for p in fit["parameters"]}
    assert {p.name for p in calibration.parameters} == set(values)
    for p in calibration.parameters:
        assert scenario_value(scenario, p.key) == values[p.name], p.key     # every digit
    settings = dict(s.split("=", 1) for s in calibration.sets)
    for key in MODEL_SETTINGS:
        assert scenario_value(scenario, key) == float(settings[key]), key


def test_the_shipped_fit_has_the_lowest_bic(monkeypatch):
    monkeypatch.setattr(cc, "ROOT", ROOT / "no-results-here")              # the archive only
    fits = cc.default_fits({})
    assert sum(f.status == "fitted" for f in fits) >= 4
    assert cc.best_by_bic(fits).name == SELECTED


def test_the_main_job_is_the_calibrated_model(registry, calibration):
    main, calibrated = sc.load(SCENARIOS / "oxygen_phalanx.toml", registry), sc.load(CALIBRATED, registry)
    assert [p.name for p in main.phases] == [p.name for p in calibrated.phases]
    for key in [p.key for p in calibration.parameters] + list(MODEL_SETTINGS):
        assert scenario_value(main, key) == scenario_value(calibrated, key), key
