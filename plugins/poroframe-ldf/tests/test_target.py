"""The ``ldf`` calibration target (poroframe_ldf.target): the shipped calibrations build their target from data/ldf, and its level metrics."""

from pathlib import Path

import numpy as np
import pytest

from poroframe.studies import calibration
from poroframe_ldf import experiment
from poroframe_ldf.target import LDF
from tests.helpers import ROOT

DATA = ROOT / "data" / "ldf"


@pytest.mark.parametrize("path", sorted((ROOT / "scenarios" / "calibrations").glob("*.toml")), ids=lambda p: p.name)
def test_shipped_calibrations_load_and_build_their_target(path: Path):
    cal = calibration.load(path)
    assert cal.kind is LDF and cal.table["probe"] == "ldf_pct"     # the default kind and its probe
    tg = calibration.target(cal)
    assert tg.recordings >= 4 and len(tg.t) > 100 and np.all(tg.q25 <= tg.median) and np.all(tg.median <= tg.q75)
    assert set(tg.levels) >= {"ischaemia 1", "hyperaemia 1"}


def test_metrics_against_the_corridor():
    t = np.arange(0.0, 800.0, 0.5)
    med = 100 + 10 * np.sin(t / 30)
    tg = calibration.Target("x", 4, t, med, med - 5, med + 5, {"ischaemia 1": 40.0})
    m = calibration.metrics(t, med + 2.0, tg, np.ones_like(t), LDF)
    assert m["rmse_pct_points"] == pytest.approx(2.0) and m["fraction_in_iqr"] == 1.0
    m = calibration.metrics(t, med + 6.0, tg, np.ones_like(t), LDF)
    assert m["fraction_in_iqr"] == 0.0
    assert m["ischaemia_1_error_pct_points"] == pytest.approx(experiment.ischaemia(t, med + 6.0, 0) - 40.0)
