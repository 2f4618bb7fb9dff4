"""scenarios/phalanx_calibrated.toml is what it says: the values of the fit it names, to all
digits, and that fit is the one with the lowest BIC among the comparison's finished fits (read from
benchmarks/results/archive, as in a clean clone); the main job's oxygen scene is built on it."""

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
FIT = "phalanx_all_stage2"                       # the fit the scenario ships
ARCHIVED = cc.ARCHIVE / "phalanx_all_stage2" / "fit.json"


@pytest.fixture(scope="module")
def registry():
    return load_registry()


def test_the_values_are_the_archived_fits(registry):
    fit = json.loads(ARCHIVED.read_text())
    cal = load(SCENARIOS / "calibrations" / f"{FIT}.toml", registry)
    scenario = sc.load(CALIBRATED, registry)
    values = {p["parameter"]: p["value"] for p in fit["parameters"]}
    assert {p.name for p in cal.parameters} == set(values)
    for p in cal.parameters:
        assert scenario_value(scenario, p.key) == values[p.name], p.key     # every digit


def test_the_shipped_fit_has_the_lowest_bic(monkeypatch):
    monkeypatch.setattr(cc, "ROOT", ROOT / "no-results-here")              # the archive only
    fits = cc.default_fits({})
    assert sum(f.status == "fitted" for f in fits) >= 3
    assert cc.best_by_bic(fits).name == FIT


def test_the_main_job_uses_the_calibrated_mechanics(registry):
    main, calibrated = sc.load(SCENARIOS / "oxygen_phalanx.toml", registry), sc.load(CALIBRATED, registry)
    for key in ("phases.solid.E", "phases.vascular.exponent", "phases.vascular.compressibility",
                "phases.vascular.permeability", "phases.interstitial_fluid.permeability"):
        assert scenario_value(main, key) == scenario_value(calibrated, key), key
