"""scenarios/phalanx_calibrated.toml is what it says: the values of the fit it names, to all
digits, with that fit's model settings, and that fit is the one with the lowest BIC among the
comparison's finished fits (read from benchmarks/results/archive, as in a clean clone); the main
job is built on it."""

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
FIT = "phalanx_all_tone_stage2"                  # the fit the scenario ships
ARCHIVED = cc.ARCHIVE / "calibration_tone_stage2" / "fit.json"
MODEL_SETTINGS = ("phases.vascular_tone.openness_exponent",)   # the fit's `set` keys that are model, not configuration


@pytest.fixture(scope="module")
def registry():
    return load_registry()


@pytest.fixture(scope="module")
def calibration(registry):
    return load(SCENARIOS / "calibrations" / f"{FIT}.toml", registry)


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
    assert cc.best_by_bic(fits).name == FIT


def test_the_main_job_is_the_calibrated_model(registry, calibration):
    main, calibrated = sc.load(SCENARIOS / "oxygen_phalanx.toml", registry), sc.load(CALIBRATED, registry)
    assert [p.name for p in main.phases] == [p.name for p in calibrated.phases]
    for key in [p.key for p in calibration.parameters] + list(MODEL_SETTINGS):
        assert scenario_value(main, key) == scenario_value(calibrated, key), key
