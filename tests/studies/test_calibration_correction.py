"""Multi-fidelity calibration (poroframe.studies.calibration.correction) on the test-only wave phase,
its coarse model off by a stand-in discretisation error c (a lag and an offset): the corrected fit
reaches the fine model's optimum where the plain fit does not; it resumes without running again;
bad multi-fidelity keys are refused naming them."""

import math

import numpy as np
import pytest

from poroframe.errors import ScenarioError
from poroframe.studies import calibration
from poroframe.studies.calibration import correction
from tests.studies.models import one_cell_scenario, write_recordings
from tests.studies.wave_plugin import wave_plugin

TRUTH = {"a": 0.7, "b": 0.3}            # the fine model's (c = 0) values that made the data
COARSE_C = 0.3                           # the coarse model's error: a 0.3 rad lag, +6 %-points


def _fine_curve(t):
    return 100 + 40 * np.sin(2 * math.pi * (1 + 4 * TRUTH["a"]) * t / 100) + 30 * TRUTH["b"]


@pytest.fixture(scope="module")
def wave(tmp_path_factory):
    from poroframe.core.plugin import load_registry

    tmp = tmp_path_factory.mktemp("fidelity")
    (tmp / "wave.toml").write_text(one_cell_scenario("wave", 2.5, 100.0, "ldf_pct"))
    t = np.arange(0.0, 100.0 + 1e-9, 2.5)
    write_recordings(tmp / "data", t, _fine_curve(t), noise=0.0, copies=4, seed=1)
    return tmp, load_registry([wave_plugin()])


def _write(tmp, name, extra):
    path = tmp / f"{name}.toml"
    path.write_text(f"""[calibration]\nname = "{name}"\nscenario = "wave.toml"\ndata = "data"\nsubjects = ["900"]
jobs = 0\ntolerance = 1e-10\nmax_iterations = 40\nset = ["phases.wave.c={COARSE_C}"]\n{extra}
[parameters.a]\nkey = "phases.wave.a"\nminimum = 0.5\nmaximum = 0.9\ninitial = 0.68
[parameters.b]\nkey = "phases.wave.b"\nminimum = 0.0\nmaximum = 1.0\ninitial = 0.5
""")
    return path


@pytest.fixture(scope="module")
def corrected(wave):
    tmp, registry = wave
    path = _write(tmp, "corrected", 'fine_set = ["phases.wave.c=0.0"]\ncorrections = 6\ncorrection_tolerance = 1e-5')
    return path, calibration.execute(path, tmp / "corrected", registry=registry, quiet=True)


def test_the_corrected_fit_reaches_the_fine_optimum_the_plain_fit_misses(corrected):
    _, summary = corrected
    records = summary["corrections"]["records"]
    plain, last = records[0], records[-1]
    # the plain (coarse) fit compensates the coarse model's error with the parameters
    assert abs(plain["b"] - TRUTH["b"]) > 0.1 and plain["fine_rmse"] > 3.0
    # each correction: a fine run, then a step; the last record is the fine run at the result
    assert len(records) >= 3 and all("step" in r for r in records[:-1]) and "step" not in records[-1]
    assert records[-2]["step"] < 1e-5
    assert [r["correction"] for r in records] == list(range(len(records)))
    values = {p["parameter"]: p["value"] for p in summary["parameters"]}
    assert values["a"] == pytest.approx(TRUTH["a"], abs=1e-4) and values["b"] == pytest.approx(TRUTH["b"], abs=1e-4)
    assert last["a"] == values["a"] and last["b"] == values["b"]
    assert summary["corrections"]["fine_rmse_at_fit"] == last["fine_rmse"] < 0.01 * plain["fine_rmse"]
    assert last["coarse_rmse"] > plain["coarse_rmse"]       # the coarse model alone is no longer what fits
    assert summary["corrections"]["fine_rmse_at_start"] == plain["fine_rmse"]
    # the fine curve at the result is reported next to the (corrected) fit
    models = {m["model"]: m for m in summary["metrics"]}
    assert models["fine"]["rmse_pct_points"] == pytest.approx(last["fine_rmse"], rel=1e-9)
    assert models["fit"]["rmse_pct_points"] < 0.05


def test_the_discrepancy_is_fine_minus_coarse_at_the_point(corrected, wave):
    tmp, _ = wave
    path, summary = corrected
    first = summary["corrections"]["records"][0]
    t, d = np.loadtxt(tmp / "corrected" / "corrections" / "00.csv", delimiter=",", skiprows=1, unpack=True)
    a, b = first["a"], first["b"]
    phase = 2 * math.pi * (1 + 4 * a) * t / 100
    expected = 40 * (np.sin(phase) - np.sin(phase - COARSE_C)) - 20 * COARSE_C    # at the steps: exact
    assert t[0] == 0.0 and t[-1] == 100.0 and np.allclose(d, expected, atol=1e-9)
    assert first["discrepancy_rms"] == pytest.approx(float(np.sqrt(np.mean(np.interp(
        calibration.target(calibration.load(path, wave[1])).t, t, d) ** 2))), rel=1e-9)


def test_corrections_from_the_initial_values_skip_the_plain_fit_and_reach_the_same_point(corrected, wave):
    tmp, registry = wave
    path = _write(tmp, "from_initial", 'fine_set = ["phases.wave.c=0.0"]\ncorrections = 6\n'
                  'correction_tolerance = 1e-5\ncorrect_from = "initial"')
    summary = calibration.execute(path, tmp / "from_initial", registry=registry, quiet=True)
    first = summary["corrections"]["records"][0]
    assert (first["a"], first["b"]) == pytest.approx((0.68, 0.5), abs=1e-12)   # the initial values
    assert summary["result"]["nfev"] > 1
    values = {p["parameter"]: p["value"] for p in summary["parameters"]}
    reference = {p["parameter"]: p["value"] for p in corrected[1]["parameters"]}
    assert values == pytest.approx(reference, abs=2e-4) and values["a"] == pytest.approx(TRUTH["a"], abs=1e-4)


def test_a_corrected_calibration_resumes_without_running_again(corrected, wave):
    tmp, registry = wave
    path, summary = corrected
    out = tmp / "corrected"
    before = sorted(p.name for p in (out / "evals").iterdir()), sorted(p.name for p in (out / "fine").iterdir())
    again = calibration.execute(path, out, registry=registry, quiet=True)
    assert (sorted(p.name for p in (out / "evals").iterdir()), sorted(p.name for p in (out / "fine").iterdir())) == before
    assert again["corrections"] == summary["corrections"]
    assert [p["value"] for p in again["parameters"]] == [p["value"] for p in summary["parameters"]]


@pytest.mark.parametrize("extra, key, words", [
    ("corrections = 2", "calibration.corrections", "needs fine_set"),
    ('fine_set = ["phases.wave.a=0.5"]\ncorrections = 1', "calibration.fine_set", "phases.wave.a"),
    ('fine_set = "phases.wave.c=0"\ncorrections = 1', "calibration.fine_set", "TABLE.KEY=VALUE"),
    ('fine_set = ["phases.wave.nope=1"]\ncorrections = 1', "nope", "nope"),
    ("corrections = -1", "calibration.corrections", "corrections"),
])
def test_bad_multi_fidelity_keys_are_refused_naming_them(wave, extra, key, words):
    tmp, registry = wave
    with pytest.raises(ScenarioError, match=words) as e:
        calibration.load(_write(tmp, "bad", extra), registry)
    assert key in str(e.value)


def test_between_is_exact_on_both_curves_samples():
    fine = (np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.0, 2.0, 4.0, 6.0]))
    coarse = (np.array([0.0, 1.5, 3.0]), np.array([1.0, 1.0, 1.0]))
    d = correction.between(fine, coarse)
    assert list(d.t) == [0.0, 1.0, 1.5, 2.0, 3.0] and list(d.d) == [-1.0, 1.0, 2.0, 3.0, 5.0]
    assert d.on(np.array([0.5])) == pytest.approx([0.0])
