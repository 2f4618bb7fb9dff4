"""benchmarks/oxygen_cycles.py on a synthetic run whose cycle values are known by construction: a
basal pO2, a dip of known depth and time under each load, a linear recovery after each
release, a hypoxic volume in cycle 3 only, and an O2 balance with a known defect."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import oxygen_cycles as oc
from poroframe_builtins.oxygen import MASS_FRACTION_PER_MMHG as BETA
from poroframe_ldf.protocol import HOLDS, RELEASES

SHIFT = 5.0
BASAL = 36.0
DIPS = (25.0, 28.0, 14.0, 20.0)            # mmHg, the lowest mean pO2 of each cycle
RECOVERY_S = 20.0                          # s from the release start back to basal (linear)


def _run(tmp_path, balance_defect=1e-6):
    t = np.arange(0.0, 860.0, 1.0)
    pO2 = np.full_like(t, BASAL)
    load = np.zeros_like(t)
    hyp = np.zeros_like(t)
    ldf = np.full_like(t, 100.0)
    for c, (hold, rel) in enumerate(zip(HOLDS, RELEASES)):
        a, b = hold[0] + SHIFT, rel[0] + SHIFT
        mid = 0.5 * (a + b)
        inside = (t >= a) & (t <= b)
        pO2[inside] = np.where(t[inside] < mid, BASAL - (BASAL - DIPS[c]) * (t[inside] - a) / (mid - a), DIPS[c])
        load[inside] = 15800.0 if c < 2 else 31600.0
        ldf[inside] = 30.0 - 5 * c
        after = (t > b) & (t <= b + RECOVERY_S)
        pO2[after] = DIPS[c] + (BASAL - DIPS[c]) * (t[after] - b) / RECOVERY_S      # linear back to basal
        if c == 2:
            hyp[(t >= mid - 5) & (t <= mid + 5)] = 2e-10       # m^3: 0.2 mm^3 from mid-5 to mid+5
    pO2[t > RELEASES[3][0] + SHIFT + RECOVERY_S + 5] = BASAL + 10      # a late peak above basal
    storage = 1e-11 * np.sin(t / 50.0)
    supply = np.full_like(t, 3e-11)
    consumption = np.full_like(t, 2.5e-11)
    advection = supply - consumption - storage + balance_defect * 3e-11
    advection[0] = 0.0                     # the initial state: not a step, no balance (ignored)
    dose = np.cumsum(hyp)
    columns = {"time": t, "load": load, "ldf_pct": ldf, "o2_min_ldf": 0.8 * pO2 * BETA, "pO2_mean_ldf": pO2,
               "hypoxic_fraction": hyp / 1e-7, "hypoxic_volume": hyp, "hypoxia_dose": dose,
               "o2_storage": storage, "o2_advection": advection, "o2_supply": supply, "o2_consumption": consumption}
    d = tmp_path / "run"
    d.mkdir()
    names = list(columns)
    rows = np.stack([columns[n] for n in names], axis=1)
    np.savetxt(d / "probes.csv", rows, delimiter=",", header=",".join(names), comments="")
    (d / "scenario.toml").write_text(f"[time]\nstabilisation = {SHIFT}\n")
    (d / "run.json").write_text('{"status": "completed"}')
    return d


def test_cycle_values_are_those_built_in(tmp_path):
    rows, totals = oc.cycle_rows(*oc.read_run(_run(tmp_path)))
    assert totals["basal_pO2"] == pytest.approx(BASAL)
    assert [r["load_kPa"] for r in rows] == pytest.approx([15.8, 15.8, 31.6, 31.6])
    for c, r in enumerate(rows):
        mid = 0.5 * (HOLDS[c][0] + RELEASES[c][0]) + SHIFT
        assert r["pO2_mean_lowest"] == pytest.approx(DIPS[c], abs=0.5)
        assert r["pO2_mean_lowest_share"] == pytest.approx(DIPS[c] / BASAL, abs=0.02)
        assert abs(r["pO2_mean_lowest_t"] - mid) <= 1.0
        assert r["pO2_lowest"] == pytest.approx(0.8 * r["pO2_mean_lowest"], rel=1e-6)
        recovered = RECOVERY_S * (oc.RECOVERED * BASAL - DIPS[c]) / (BASAL - DIPS[c])
        assert r["recovered_after_s"] == pytest.approx(recovered, abs=1.0)
        assert r["ldf_lowest"] == pytest.approx(30.0 - 5 * c)
        assert (r["hypoxic_from_to"] is None) == (c != 2)
    assert rows[2]["hypoxic_mm3"] == pytest.approx(0.2)
    a, b = rows[2]["hypoxic_from_to"]
    mid = 0.5 * (HOLDS[2][0] + RELEASES[2][0]) + SHIFT
    assert (a, b) == pytest.approx((mid - 5, mid + 5), abs=1.0)
    assert rows[3]["pO2_peak"] == pytest.approx(BASAL + 10)
    assert totals["dose_mm3_s"] == pytest.approx(0.2 * 10)     # 10 samples (1 s) of 0.2 mm³ around mid = 425.5 s


@pytest.mark.parametrize("defect", [1e-9, 1e-4])
def test_balance_is_the_largest_relative_defect(tmp_path, defect):
    _, totals = oc.cycle_rows(*oc.read_run(_run(tmp_path, defect)))
    assert totals["balance"] == pytest.approx(defect, rel=1e-3)


def test_markdown_and_cli_write_the_table(tmp_path):
    d = _run(tmp_path)
    out = tmp_path / "table.md"
    assert oc.main([str(d), "--out", str(out)]) == 0
    text = out.read_text()
    assert text.count("\n| ") == 5 and "none" in text and "mm³ (" in text and "Basal pO2" in text


def test_bad_inputs_are_refused_naming_the_file(tmp_path, capsys):
    assert oc.main([str(tmp_path)]) == 2
    assert str(tmp_path) in capsys.readouterr().err
    d = tmp_path / "plain"
    d.mkdir()
    (d / "probes.csv").write_text("time,ldf_pct\n0,1\n1,2\n")
    (d / "scenario.toml").write_text("")
    with pytest.raises(SystemExit, match="o2_min_ldf"):
        oc.read_run(d)
    (tmp_path / "running").mkdir()
    running = _run(tmp_path / "running")
    (running / "run.json").write_text('{"status": "running"}')
    assert oc.main([str(running)]) == 2
    assert "the run is running" in capsys.readouterr().err
