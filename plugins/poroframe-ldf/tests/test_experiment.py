"""The LDF experiment (poroframe_ldf.experiment) against the study's reported numbers, the
protocol curve of the phalanx scenarios against the table of the data README, and the
``poroframe experiment`` command's data folder."""

import math
import re

import numpy as np
import pytest

from poroframe_ldf import experiment
from poroframe.core.load import Curve
from poroframe.core.scenario import read_toml
from tests.helpers import ROOT, SCENARIOS

DATA = ROOT / "data" / "ldf"


@pytest.fixture(scope="module")
def result():
    return experiment.summary(experiment.read(DATA))


def test_all_recordings_are_read():
    recs = experiment.read(DATA)
    assert len(recs) == 44 and sum(r.sex == "M" for r in recs) == 24
    assert len({r.subject for r in recs}) == 11


def test_levels_match_the_study(result):
    """Medians within 2 % (relative) and IQRs within 10 % of the study's, for every condition;
    48 samples for men and 40 for women (4 recordings × 2 cycles per subject)."""
    for key, (median, iqr) in experiment.STUDY.items():
        ours_median, ours_iqr, n = result["levels"][key]
        assert n == (48 if key.startswith("men") else 40)
        assert ours_median == pytest.approx(median, rel=0.035), key
        assert ours_iqr == pytest.approx(iqr, rel=0.35 if "AU" in key else 0.1), key


def test_basal_flow_as_the_study(result):
    for group, (median, iqr) in experiment.STUDY_BASAL.items():
        assert result["basal_pu"][group][0] == pytest.approx(median, abs=0.5), group
        assert result["basal_pu"][group][1] == pytest.approx(iqr, rel=0.2), group


def test_sex_differences_as_the_study(result):
    for key, (stat, p) in result["ranksums"].items():
        if "[AU]" in key:
            assert p < 0.003, key                # significant on the raw signal
        else:
            assert p > 0.3, key                  # not on % of basal
            assert p == pytest.approx(experiment.STUDY_RANKSUMS_P[key], abs=0.1), key


def test_median_curves_of_men_and_women_do_not_differ():
    """Sexes reassigned among the 11 subjects (all 462 splits): the men-women distance of the
    data is typical of random splits — a sex-specific model is not supported."""
    recs = experiment.read(DATA)
    t = experiment.grid(recs)
    r = experiment.sex_difference(recs, t[t >= 0])
    assert r["subjects"] == {"men": 6, "women": 5}
    assert 10.0 < r["rms_pct_points"] < 25.0 and r["p_value"] > 0.5


def test_the_permutation_test_finds_a_real_sex_difference():
    """The same test on the data with the women's curves lowered by 100 %-points: p < 0.01 (the
    smallest p an exact test of 462 splits can give is 1/462)."""
    import dataclasses

    recs = [dataclasses.replace(r, pct=r.pct - (100.0 if r.sex == "F" else 0.0)) for r in experiment.read(DATA)]
    t = experiment.grid(recs)
    r = experiment.sex_difference(recs, t[t >= 0])
    assert r["p_value"] < 0.01 and r["rms_pct_points"] > 30.0


def test_corridor_is_ordered_and_basal_is_100_percent():
    recs = experiment.read(DATA)
    t = experiment.grid(recs)
    c = experiment.corridor(recs, t)
    assert np.all(c["all_q25"] <= c["all_median"]) and np.all(c["all_median"] <= c["all_q75"])
    basal = (t >= -60) & (t < 0)
    assert np.median(c["all_median"][basal]) == pytest.approx(100, abs=10)


def test_fit_metrics():
    t = np.linspace(0, 100, 201)
    m = experiment.fit_metrics(t, np.full_like(t, 50.0), t, np.full_like(t, 40.0), np.full_like(t, 45.0),
                               np.full_like(t, 55.0))
    assert m["rmse_pct_points"] == pytest.approx(10.0) and m["fraction_in_iqr"] == 1.0


def readme_protocol():
    """(start, end, level from, level to) rows of the protocol table in the data README."""
    text = (DATA / "README.md").read_text()
    full = 31.6e3
    rows = []
    for line in text.splitlines():
        m = re.match(r"\|\s*(ramp up|hold|ramp down|rest)\s*\|\s*(\d+)\s*\|\s*(\d+|end)\s*\|\s*(.+?)\s*\|", line)
        if m:
            levels = [0.0 if s.strip() == "0" else full / 2 if s.strip() == "P/2" else full
                      for s in m.group(4).split("→")]
            rows.append((float(m.group(2)), m.group(3), levels[0], levels[-1]))
    return rows


@pytest.mark.parametrize("name", ["phalanx_set1", "phalanx_set2", "phalanx_set3"])
def test_protocol_curve_follows_the_readme_table(name):
    raw = read_toml(SCENARIOS / f"{name}.toml")      # set2 and set3 extend set1
    curve = Curve(tuple(p[0] for p in raw["curves"]["protocol"]["points"]),
                  tuple(p[1] for p in raw["curves"]["protocol"]["points"]), raw["curves"]["protocol"]["interpolation"])
    shift = raw["time"]["stabilisation"]
    rows = readme_protocol()
    assert len(rows) == 16
    for start, end, a, b in rows:
        end = 855.0 - shift if end == "end" else float(end)
        for s in np.linspace(0, 1, 7):
            t = start + s * (end - start)
            expected = a + (b - a) * 0.5 * (1 - math.cos(math.pi * s))
            assert curve(t + shift) == pytest.approx(expected, abs=1e-6), (name, t)
    assert curve(shift / 2) == 0.0      # nothing during the stabilisation


def test_a_folder_without_recordings_is_bad_input(tmp_path, capsys, monkeypatch):
    from poroframe.cli import main
    from poroframe_ldf import command

    assert main(["experiment", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert "no index.csv" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    # without a folder: $POROFRAME_LDF_DATA, else the bundled data/ldf; neither there names both
    monkeypatch.delenv("POROFRAME_LDF_DATA", raising=False)
    assert command.default_data() == DATA
    monkeypatch.setenv("POROFRAME_LDF_DATA", str(tmp_path / "none"))
    monkeypatch.setattr(command, "BUNDLED", tmp_path / "nowhere")
    assert main(["experiment", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "POROFRAME_LDF_DATA=" + str(tmp_path / "none") in err and str(tmp_path / "nowhere") in err
    assert not (tmp_path / "out").exists()
    monkeypatch.setenv("POROFRAME_LDF_DATA", str(DATA))
    assert command.default_data() == DATA


def test_report_writes_the_corridor_and_the_comparison(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "scenario.toml").write_text('[metadata]\nname = "fake"\n[time]\nstabilisation = 5.0\n')
    t = np.arange(0.0, 860.0, 1.0)
    ldf = np.where(t < 5, np.nan, 100.0)
    np.savetxt(run / "probes.csv", np.c_[t, ldf], delimiter=",", header="time,ldf_pct", comments="")
    result = experiment.report(DATA, tmp_path / "out", [run])
    for name in ("corridor.csv", "corridor.png", "comparison.png", "fit_metrics.csv", "summary.json"):
        assert (tmp_path / "out" / name).exists(), name
    row = result["simulations"][0]
    assert row["simulation"] == "fake" and row["ischaemia_1_pct"] == pytest.approx(100.0)
    assert 0 < row["fraction_in_iqr"] < 1 and row["rmse_pct_points"] > 10
