"""Calibration (poroframe.studies.calibration): a synthetic-data round trip on the coarse phalanx, the
uncertainty algebra on a linear model, resumption, bad calibration files (exit 2) and the global
optimisers; the LDF target itself is tested in plugins/poroframe-ldf/tests/test_target.py."""

import math
import json
from pathlib import Path

import numpy as np
import pytest

from poroframe.studies import calibration
from poroframe.errors import ScenarioError
from poroframe.studies.ranges import ParameterRange
from tests.studies.models import one_cell_scenario, write_recordings
from tests.studies.wave_plugin import wave_plugin

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "phalanx_set1_draft.toml"
# the coarse phalanx (2/4/6 mm elements, Δt = 2 s: ~4 s a run), first load cycle up to 110 s.
# E and L_l are separately identifiable there (their Jacobian columns at 50° apart); E and alpha
# are not (cos = −0.9996: the ischaemia level depends on both, in one combination).
COARSE = ["geometry.size_probe=2e-3", "geometry.size_inlet=4e-3", "geometry.size_far=6e-3",
          "time.end=115.0", "time.dt=2.0", "output.every=0", "output.plot=false", "output.fields=[]",
          "checkpoint.every_steps=0"]
TRUTH = {"E": 2.0e5, "L_l": 1.0e-14}


def write_calibration(path: Path, data: Path, extra: str = "", optimiser: str = "least_squares") -> Path:
    sets = ", ".join(f'"{s}"' for s in COARSE)
    path.write_text(f"""
[calibration]
name = "roundtrip"
scenario = "{SCENARIO}"
data = "{data}"
subjects = ["900"]
set = [{sets}]
optimiser = "{optimiser}"
tolerance = 1e-3
jobs = 0
{extra}
[parameters.E]
key = "phases.solid.E"
minimum = 5e4
maximum = 1e6
initial = 2.3e5
[parameters.L_l]
key = "phases.interstitial_fluid.permeability"
minimum = 1e-15
maximum = 1e-13
initial = 1.6e-14
log = true
[parameters.alpha]
key = "phases.vascular.exponent"
minimum = 2.0
maximum = 6.0
fixed = true
""")
    return path


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """A folder of four flat synthetic recordings of subject 900 (a valid target for any file)."""
    folder = tmp_path_factory.mktemp("recordings") / "data"
    t = np.arange(0.0, 300.0 + 1e-9, 0.5)
    write_recordings(folder, t, np.full_like(t, 50.0), noise=1.0, copies=4, seed=2)
    return folder


@pytest.fixture(scope="module")
def roundtrip(tmp_path_factory):
    """Data from known E and L_l (+ noise); calibrate from elsewhere."""
    from poroframe.studies.batch import run_point

    tmp = tmp_path_factory.mktemp("calibration")
    sets = COARSE + [f"phases.solid.E={TRUTH['E']!r}", f"phases.interstitial_fluid.permeability={TRUTH['L_l']!r}"]
    assert run_point(SCENARIO, sets, tmp / "truth", in_process=True) == "completed"
    t, y = calibration.simulated(tmp / "truth", "ldf_pct")
    write_recordings(tmp / "data", t, y, noise=3.0, copies=4, seed=7)
    path = write_calibration(tmp / "cal.toml", tmp / "data")
    summary = calibration.execute(path, tmp / "out", quiet=True)
    return tmp, summary


def test_roundtrip_recovers_the_parameters_within_their_uncertainty(roundtrip):
    tmp, summary = roundtrip
    rows = {p["parameter"]: p for p in summary["parameters"]}
    for name, truth in TRUTH.items():
        p = rows[name]
        assert p["fitted"] and p["determined"], p
        assert p["ci95_low"] <= truth <= p["ci95_high"], (name, truth, p)
        assert abs(p["value"] - truth) / truth < 0.25, p         # and close, not just within a wide band
        assert p["ci95_high"] / p["ci95_low"] < 2.0, p           # a band that says something
    # the fitted curve sits in the noise: the median of 4 copies of σ = 3 noise has σ ≈ 2.3
    fit = next(m for m in summary["metrics"] if m["model"] == "fit")
    initial = next(m for m in summary["metrics"] if m["model"] == "initial")
    assert fit["rmse_pct_points"] < 3.0 < initial["rmse_pct_points"]
    # alpha is fixed; the identifiability report still covers it, and finds it collinear with E
    assert not rows["alpha"]["fitted"] and rows["alpha"]["curve_rms_change_over_range_pct_points"] > 10.0
    corr = summary["identifiability"]["correlation_all"]
    assert abs(corr["E"]["alpha"]) > 0.98 and abs(corr["E"]["L_l"]) < 0.9
    assert rows["E"]["se_if_fitted_with_all"] > 5 * rows["E"]["se"]      # freeing alpha would blur E


def test_roundtrip_outputs(roundtrip):
    tmp, summary = roundtrip
    out = tmp / "out"
    for name in ("parameters.csv", "fit_metrics.csv", "evaluations.csv", "fit.json", "fit.png", "fitted.toml"):
        assert (out / name).is_file(), name
    from poroframe.core import scenario as sc
    from poroframe.core.plugin import load_registry

    fitted = sc.load(out / "fitted.toml", load_registry())
    rows = {p["parameter"]: p for p in summary["parameters"]}
    assert fitted.raw["phases"]["solid"]["E"] == pytest.approx(rows["E"]["value"], rel=1e-12)
    assert fitted.raw["phases"]["interstitial_fluid"]["permeability"] == pytest.approx(rows["L_l"]["value"], rel=1e-12)
    assert summary["failed_evaluations"] == 0
    assert summary["residuals"]["n"] == len(np.arange(0.0, 110.0 + 1e-9, 0.5))


def test_roundtrip_resumes_without_running_again(roundtrip):
    """A second call replays every evaluation from disk: no new run, the same answer."""
    tmp, summary = roundtrip
    before = sorted(p.name for p in (tmp / "out" / "evals").iterdir())
    again = calibration.execute(tmp / "cal.toml", tmp / "out", quiet=True)
    assert sorted(p.name for p in (tmp / "out" / "evals").iterdir()) == before
    assert again["objective_rms_pct_points"] == summary["objective_rms_pct_points"]
    assert [p["value"] for p in again["parameters"]] == [p["value"] for p in summary["parameters"]]


def test_killed_evaluation_is_run_again(roundtrip, tmp_path):
    """An evaluation without a final status (killed) is run again; finished ones are not."""
    import shutil

    tmp, summary = roundtrip
    out = tmp_path / "out"
    shutil.copytree(tmp / "out", out)
    victim = out / "evals" / "00001"
    info = json.loads((victim / "run.json").read_text())
    (victim / "run.json").unlink()                     # as if killed before it ended
    again = calibration.execute(tmp / "cal.toml", out, quiet=True)
    assert json.loads((victim / "run.json").read_text())["status"] == info["status"] == "completed"
    assert again["objective_rms_pct_points"] == pytest.approx(summary["objective_rms_pct_points"], rel=1e-9)


def test_a_point_never_run_is_counted_apart_from_the_failed(roundtrip, tmp_path):
    """A point submitted and withdrawn (or stopped) leaves its evals/NNNNN.json and no finished run:
    the report counts it as never run, not as failed."""
    import shutil

    tmp, summary = roundtrip
    out = tmp_path / "out"
    shutil.copytree(tmp / "out", out)
    n = len(list((out / "evals").glob("*.json")))
    (out / "evals" / f"{n:05d}.json").write_text(json.dumps({"z": [0.9] * 3, "values": {}}) + "\n")
    again = calibration.execute(tmp / "cal.toml", out, quiet=True)
    assert (again["failed_evaluations"], again["unrun_evaluations"]) == (0, 1)
    assert (summary["failed_evaluations"], summary["unrun_evaluations"]) == (0, 0)


def test_sigterm_stops_the_running_evaluations_and_the_calibration(data, tmp_path):
    """SIGTERM to ``poroframe calibrate`` with ``jobs = 2`` (its runs started from pool threads) goes
    on to both running evaluations: each checkpoints and stops (``interrupted``, never scored), no
    new one starts, no run is left behind, and the calibration exits 3 with no report."""
    from tests.helpers import stop_study_once_checkpointed

    long = [s for s in COARSE if not s.startswith(("time.dt", "checkpoint"))] + ["time.dt=0.25",
                                                                              "checkpoint.every_steps=2"]
    path = write_calibration(tmp_path / "cal.toml", data, "population = 2\ngenerations = 1",
                             optimiser="differential_evolution")
    path.write_text(path.read_text().replace("jobs = 0", "jobs = 2").replace(
        ", ".join(f'"{s}"' for s in COARSE), ", ".join(f'"{s}"' for s in long)))
    out = tmp_path / "out"
    evals = [out / "evals" / f"{i:05d}" for i in (0, 1)]
    code, err, left = stop_study_once_checkpointed(["calibrate", path, "--out", out], out, evals)
    assert code == 3 and "stopped" in err and "run the calibration again" in err, err
    assert left == [], f"runs left behind: {left}"
    assert [json.loads((d / "run.json").read_text())["status"] for d in evals] == ["interrupted"] * 2
    assert sorted(p.name for p in (out / "evals").iterdir() if p.is_dir()) == ["00000", "00001"]
    assert not (out / "summary.json").exists() and not list(out.glob("*.md"))


def test_another_calibration_in_the_same_directory_is_refused(roundtrip, tmp_path):
    tmp, _ = roundtrip
    path = write_calibration(tmp_path / "other.toml", tmp / "data")
    path.write_text(path.read_text().replace("maximum = 6.0", "maximum = 7.0"))
    with pytest.raises(ScenarioError, match="another calibration"):
        calibration.execute(path, tmp / "out", quiet=True)


def test_the_stamp_ignores_metadata_and_the_keys_every_evaluation_sets():
    """A base scenario whose fitted keys' defaults or name change holds the same evaluations, and so
    does one that comes to hold what the set imposes (the runs run the same scenario); any other
    change does not."""
    from poroframe.studies.calibration import _essential

    def stamp(scenario, set_=("output.every=0", "time.dt=0.5")):
        return {"scenario": scenario, "set": list(set_), "probe": "ldf_pct",
                "parameters": [{"name": "E", "key": "phases.solid.E", "minimum": 1.0, "maximum": 2.0, "log": False}]}

    base = '[metadata]\nname = "a"\n[phases.solid]\nE = 1.5\nnu = 0.3\n[time]\ndt = 1.0\n[output]\nplot = true\n'
    assert _essential(stamp(base)) == _essential(stamp(base.replace('"a"', '"b"').replace("1.5", "1.9")
                                                       .replace("true", "false")))
    assert _essential(stamp(base)) != _essential(stamp(base.replace("0.3", "0.4")))
    assert _essential(stamp(base)) != _essential(stamp(base, ["output.every=0"]))
    assert _essential(stamp(base)) == _essential(stamp(base.replace("dt = 1.0", "dt = 0.5"), ["output.every=0"]))
    assert _essential(stamp(base)) != _essential(stamp(base.replace("dt = 1.0", "dt = 0.25"), ["output.every=0"]))


def test_uncertainty_of_a_linear_model_is_the_textbook_one():
    """For r = J θ + e with white e, the covariance is s² (JᵀJ)⁻¹ (no correlation inflation)."""
    rng = np.random.default_rng(3)
    n = 400
    J = np.column_stack([np.linspace(0, 1, n), np.sin(np.linspace(0, 7, n))])
    e = rng.normal(0, 1.0, n)
    cal = _cal_two_params()
    u = calibration.uncertainty(cal, e, J, [0, 1])           # spans are 1: z = θ
    s2 = e @ e / (n - 2)
    inflation = (1 + u["rho_lag1"]) / (1 - u["rho_lag1"])
    assert u["rho_lag1"] < 0.15
    np.testing.assert_allclose(u["cov"], s2 * inflation * np.linalg.inv(J.T @ J), rtol=1e-10)
    # strongly correlated residuals inflate it by (1 + ρ)/(1 − ρ)
    ar = np.zeros(n)
    for k in range(1, n):
        ar[k] = 0.9 * ar[k - 1] + e[k]
    v = calibration.uncertainty(cal, ar, J, [0, 1])
    assert v["rho_lag1"] > 0.8 and v["n_effective"] < 0.15 * n


def test_flat_direction_is_reported():
    """Two parameters that move the curve the same way: one flat direction, correlation ≈ −1."""
    n = 200
    col = np.linspace(0, 1, n) ** 2
    J = np.column_stack([col, col * (1 + 1e-9)])
    u = calibration.uncertainty(_cal_two_params(), np.random.default_rng(1).normal(0, 1, n), J, [0, 1])
    sv = u["singular_values_pct_per_range"]
    assert sv[1] < 1e-6 * sv[0]
    assert not np.all(np.isfinite(u["se"])) or np.all(u["se"] > 1e3)


def _cal_two_params():
    params = tuple(ParameterRange(n, f"k.{n}", 0.0, 1.0, False, 0.5) for n in ("a", "b"))
    return calibration.Calibration(Path("x.toml"), {}, SCENARIO, (), (), params)


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("text, key", [
    ("[calibration]\nname='x'\nscenario='{s}'\ndata='{d}'\n", "parameters"),
    ("[calibration]\nname='x'\nscenario='{s}'\ndata='/nowhere'\n[parameters.E]\nkey='phases.solid.E'\nminimum=1.0\nmaximum=2.0\n",
     "calibration.data"),
    ("[calibration]\nname='x'\nscenario='{s}'\ndata='{d}'\noptimiser='newton'\n[parameters.E]\nkey='phases.solid.E'\nminimum=1.0\nmaximum=2.0\n",
     "calibration.optimiser"),
    ("[calibration]\nname='x'\nscenario='{s}'\ndata='{d}'\n[parameters.E]\nkey='phases.solid.E'\nminimum=1e6\nmaximum=2e6\n",
     "parameters.E"),
    ("[calibration]\nname='x'\nscenario='{s}'\ndata='{d}'\n[parameters.L]\nkey='phases.vascular.permeability'\nminimum=0.0\nmaximum=1.0\nlog=true\n",
     "parameters.L"),
    ("[calibration]\nname='x'\nscenario='{s}'\ndata='{d}'\nsubjects=['999']\n[parameters.E]\nkey='phases.solid.E'\nminimum=1e4\nmaximum=1e6\n",
     "calibration.subjects"),
    ("[calibration]\nname='x'\nscenario='{s}'\ndata='{d}'\n[parameters.E]\nkey='phases.solid.E'\nminimum=1e4\nmaximum=1e6\nfixed=true\n",
     "parameters"),
    ("[calibration]\nname='x'\nscenario='{s}'\ndata='{d}'\nbogus=1\n[parameters.E]\nkey='phases.solid.E'\nminimum=1e4\nmaximum=1e6\n",
     "calibration"),                        # the message names the key and the allowed ones
])
def test_bad_calibration_files_are_refused_naming_file_and_key(tmp_path, data, text, key):
    path = tmp_path / "bad.toml"
    path.write_text(text.format(s=SCENARIO, d=data))
    with pytest.raises(ScenarioError) as e:
        calibration.load(path)
    assert e.value.where.startswith(key) and str(path) in e.value.source


def test_bad_calibration_file_exits_2_with_nothing_written(tmp_path, data):
    import subprocess
    import sys

    path = tmp_path / "bad.toml"
    path.write_text(f"[calibration]\nname='x'\nscenario='{SCENARIO}'\ndata='{data}'\noptimiser='newton'\n"
                    "[parameters.E]\nkey='phases.solid.E'\nminimum=1.0\nmaximum=2.0\n")
    r = subprocess.run([sys.executable, "-m", "poroframe.cli", "calibrate", str(path), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "calibration.optimiser" in r.stderr and str(path) in r.stderr
    assert "least_squares" in r.stderr                    # what is allowed
    assert not (tmp_path / "o").exists()                  # nothing half-written


def test_coordinates_round_trip_with_log_parameters():
    params = (ParameterRange("E", "a.E", 5e4, 1e6, False, 2e5),
              ParameterRange("L", "a.L", 1e-15, 1e-13, True, 1e-14))
    cal = calibration.Calibration(Path("x.toml"), {}, SCENARIO, (), (), params)
    z = calibration.to_z(cal.parameters, [2e5, 1e-14])
    np.testing.assert_allclose(z, [(2e5 - 5e4) / 9.5e5, 0.5], rtol=1e-12)
    np.testing.assert_allclose(calibration.to_values(cal.parameters, z), [2e5, 1e-14], rtol=1e-12)


def test_fix_from_a_sensitivity_table(tmp_path, data):
    (tmp_path / "indices.csv").write_text("parameter,S1,ST\nE,0.5,0.6\nL_b,0.001,0.003\n")
    path = tmp_path / "cal.toml"
    path.write_text(f"""[calibration]\nname = "x"\nscenario = "{SCENARIO}"\ndata = "{data}"
fix_from = "indices.csv"\nfix_index = "ST"\nfix_below = 0.01
[parameters.E]\nkey = "phases.solid.E"\nminimum = 5e4\nmaximum = 1e6
[parameters.L_b]\nkey = "phases.vascular.permeability"\nminimum = 1e-10\nmaximum = 1e-8\nlog = true
""")
    cal = calibration.load(path)
    assert [p.fixed for p in cal.parameters] == [False, True]
    assert "ST = 0.003" in cal.parameters[1].fixed_by and cal.free == (0,)
    assert cal.parameters[1].nominal == 1e-9                         # the scenario's value


def test_fix_from_picks_one_method_of_the_benchmark_table(tmp_path, data):
    (tmp_path / "s.csv").write_text("method,parameter,S1,ST_pce\nstudy,E,0.1,\nstudy,L_l,0.011,\n"
                                    "saltelli,E,0.6,0.7\nsaltelli,L_l,0.14,0.16\n")
    path = tmp_path / "cal.toml"
    body = f"""[calibration]\nname = "x"\nscenario = "{SCENARIO}"\ndata = "{data}"\nfix_from = "s.csv"
fix_index = "INDEX"\nfix_below = 0.02
[parameters.E]\nkey = "phases.solid.E"\nminimum = 5e4\nmaximum = 1e6
[parameters.L_l]\nkey = "phases.interstitial_fluid.permeability"\nminimum = 1e-15\nmaximum = 1e-13\nlog = true
"""
    path.write_text(body.replace("INDEX", "study:S1"))
    assert [p.fixed for p in calibration.load(path).parameters] == [False, True]
    path.write_text(body.replace("INDEX", "saltelli:ST_pce"))
    assert [p.fixed for p in calibration.load(path).parameters] == [False, False]
    path.write_text(body.replace("INDEX", "morris:mu_star"))
    with pytest.raises(ScenarioError, match="mu_star"):
        calibration.load(path)


# ----------------------------------------------------------------------------- global optimisers
WAVE = one_cell_scenario("wave", 5.0, 100.0, "ldf_pct")


@pytest.fixture(scope="module")
def wave(tmp_path_factory):
    from poroframe.core.plugin import load_registry

    tmp = tmp_path_factory.mktemp("wave")
    (tmp / "wave.toml").write_text(WAVE)
    t = np.arange(0.0, 100.0 + 1e-9, 5.0)         # at the model's steps: both interpolate alike
    write_recordings(tmp / "data", t, 100 + 40 * np.sin(2 * math.pi * (1 + 4 * 0.7) * t / 100) + 30 * 0.3,
                     noise=0.0, copies=4, seed=1)
    return tmp, load_registry([wave_plugin()])


def _wave_calibration(tmp, optimiser, extra=""):
    path = tmp / f"{optimiser}.toml"
    path.write_text(f"""[calibration]\nname = "w"\nscenario = "wave.toml"\ndata = "data"\nsubjects = ["900"]
optimiser = "{optimiser}"\njobs = 0\ntolerance = 1e-6\nmax_iterations = 10\nseed = 2\n{extra}
[parameters.a]\nkey = "phases.wave.a"\nminimum = 0.0\nmaximum = 1.0\ninitial = 0.1
[parameters.b]\nkey = "phases.wave.b"\nminimum = 0.0\nmaximum = 1.0\ninitial = 0.5
""")
    return path


@pytest.mark.parametrize("optimiser, extra", [("multistart", "starts = 2"),
                                              ("differential_evolution", "population = 3\ngenerations = 6")])
def test_global_optimisers_find_the_global_minimum_that_least_squares_misses(wave, optimiser, extra):
    tmp, registry = wave
    local = calibration.execute(_wave_calibration(tmp, "least_squares"), tmp / "ls", registry=registry, quiet=True)
    assert local["evaluations"] < 40
    best = calibration.execute(_wave_calibration(tmp, optimiser, extra), tmp / optimiser, registry=registry, quiet=True)
    a_local = next(p["value"] for p in local["parameters"] if p["parameter"] == "a")
    a = {p["parameter"]: p["value"] for p in best["parameters"]}
    assert local["objective_rms_pct_points"] > 5.0 and abs(a_local - 0.7) > 0.05     # a local minimum
    assert best["objective_rms_pct_points"] < 0.05
    assert a["a"] == pytest.approx(0.7, abs=1e-3) and a["b"] == pytest.approx(0.3, abs=1e-3)


def test_information_criteria_by_hand():
    """AIC, AICc, BIC on the AR(1) effective sample size, against a hand computation: n = 100
    residuals of mean square 4 with ρ = 0.6 are n_eff = 100·0.4/1.6 = 25 samples; 3 parameters and
    σ² make k = 4; ln L = −12.5 (ln 8π + 1) = −12.5·4.2241714 = −52.802143."""
    ic = calibration.analysis.information_criteria(100, 4.0, 3, 0.6)
    assert ic["n_effective"] == pytest.approx(25.0, rel=1e-14) and ic["k"] == 4
    log_l = -12.5 * (math.log(8 * math.pi) + 1)
    assert log_l == pytest.approx(-52.802143, abs=1e-6)
    assert ic["log_likelihood"] == pytest.approx(log_l, rel=1e-14)
    assert ic["aic"] == pytest.approx(105.604286 + 8, abs=1e-6)
    assert ic["aicc"] == pytest.approx(105.604286 + 8 + 40 / 20, abs=1e-6)
    assert ic["bic"] == pytest.approx(105.604286 + 4 * math.log(25), abs=1e-6)
    # uncorrelated residuals: n_eff = n; a worse fit with the same parameters scores higher
    white = calibration.analysis.information_criteria(100, 4.0, 3, 0.0)
    assert white["n_effective"] == 100 and white["aic"] == pytest.approx(50 * (math.log(8 * math.pi) + 1) * 2 + 8)
    assert calibration.analysis.information_criteria(100, 9.0, 3, 0.6)["aic"] > ic["aic"]
    # an extra parameter must pay for itself: 2 more in AIC, ln(25) more in BIC at the same fit
    more = calibration.analysis.information_criteria(100, 4.0, 4, 0.6)
    assert more["aic"] - ic["aic"] == pytest.approx(2.0) and more["bic"] - ic["bic"] == pytest.approx(math.log(25))


def test_roundtrip_reports_the_information_criteria(roundtrip):
    _, summary = roundtrip
    ic, res = summary["information_criteria"], summary["residuals"]
    assert ic["n"] == res["n"] and ic["n_effective"] == pytest.approx(res["n_effective"], rel=1e-12)
    assert ic["fitted_parameters"] == sum(p["fitted"] for p in summary["parameters"])
    assert ic["sigma2"] == pytest.approx(summary["objective_rms_pct_points"] ** 2, rel=1e-9)
    assert ic["bic"] - ic["aic"] == pytest.approx(ic["k"] * (math.log(ic["n_effective"]) - 2.0), rel=1e-9)


def test_a_point_equal_up_to_round_off_is_the_one_on_disk(wave):
    """Values written to a file and read back (``initial`` from an evaluation's values) give a
    point a few ulps from the one on disk: it is that point, not a new run; one farther away is."""
    from poroframe.studies.calibration import Evaluations

    tmp, registry = wave
    cal = calibration.load(_wave_calibration(tmp, "least_squares"), registry)
    out = tmp / "round_off"
    ev = Evaluations(cal, out, calibration.target(cal), registry)
    z = np.array([0.123456789, 0.5])
    first = ev.run_dir(z)
    assert ev.run_dir(z + 4e-13) == first and len(ev.index) == 1
    assert ev.run_dir(z + 1e-9) != first and len(ev.index) == 2
    again = Evaluations(cal, out, calibration.target(cal), registry)      # read back from disk
    assert again.run_dir(z - 4e-13) == first and len(again.index) == 2
    ev.pool.shutdown()
    again.pool.shutdown()


def _counting_evaluations(done: bool):
    """A stand-in for Evaluations on a linear residual, recording what least squares submits;
    ``done``: every point's result is already there (on disk)."""
    from types import SimpleNamespace

    log = SimpleNamespace(submitted=[], ahead=[], withdrawn=[])
    A = np.array([[1.0, 0.3], [0.2, 1.0], [0.5, -0.4]])

    def submit(z, speculative=False):
        log.submitted.append(z)
        if speculative:
            log.ahead.append(tuple(z))
        return SimpleNamespace(done=lambda: done)

    ev = SimpleNamespace(cal=SimpleNamespace(free=(0, 1), table={"fd_step": 0.02, "tolerance": 1e-12,
                                                                 "max_iterations": 30}),
                         tg=SimpleNamespace(t=np.zeros(3)), parallel=True, submit=submit,
                         withdraw=lambda z: log.withdrawn.append(tuple(z)) or False,
                         residuals=lambda z: A @ (np.asarray(z) - [0.6, 0.4]))
    return ev, log


def test_no_speculative_jacobian_points_after_the_last_allowed_evaluation():
    """Least squares runs each point's forward-difference points alongside it (they are needed if
    the step is taken); after the last residual evaluation it may make, none follow, so none run."""
    from poroframe.studies.calibration.optimisers import least_squares_from

    ev, log = _counting_evaluations(done=False)
    r = least_squares_from(ev, np.array([0.1, 0.1]), max_nfev=3)
    assert r["nfev"] == 3                       # stopped by the cap: a Jacobian would follow otherwise
    # each evaluation submits its point, each Jacobian its 2 points; the speculative 2 of each
    # evaluation are the next Jacobian's, and the last evaluation has none
    assert len(log.submitted) == r["nfev"] + 2 * (r["nfev"] - 1) + 2 * r["njev"]
    assert log.withdrawn == log.ahead and len(log.ahead) == 2 * (r["nfev"] - 1)   # each offered back at the next point


def test_no_speculative_jacobian_points_beside_a_point_already_on_disk():
    """A resumed fit replays its points from disk: each step's verdict is then immediate, and the
    points run ahead of a step that is rejected would start on the idle workers before they could be
    withdrawn. So none are run ahead; the Jacobians ask for theirs."""
    from poroframe.studies.calibration.optimisers import least_squares_from

    ev, log = _counting_evaluations(done=True)
    r = least_squares_from(ev, np.array([0.1, 0.1]), max_nfev=3)
    assert log.ahead == [] and len(log.submitted) == r["nfev"] + 2 * r["njev"]


def test_a_speculative_point_is_withdrawn_only_while_it_waits_and_nobody_asked_for_it(wave):
    import dataclasses
    import threading

    from poroframe.studies.calibration import Evaluations

    tmp, registry = wave
    cal = calibration.load(_wave_calibration(tmp, "least_squares"), registry)
    cal = dataclasses.replace(cal, table={**cal.table, "jobs": 1})
    ev = Evaluations(cal, tmp / "withdraw", calibration.target(cal), registry)
    release = threading.Event()
    ev._run = lambda key, run_dir: release.wait(30) and run_dir      # the one worker, held
    busy = ev.submit(np.array([0.1, 0.1]))
    a, b, c = (np.array([0.2 + 0.1 * i, 0.1]) for i in range(3))
    ev.submit(a, speculative=True)
    ev.submit(b, speculative=True)
    ev.submit(b)                                   # asked for since: needed
    ev.submit(c)
    assert ev.withdraw(a) and not ev.withdraw(b) and not ev.withdraw(c)
    assert not ev.withdraw(np.array([0.1, 0.1]))  # running (and never speculative)
    release.set()
    assert busy.result(timeout=30).name == "00000" and ev.submit(b).result(timeout=30).name == "00002"
    assert ev.submit(a).result(timeout=30).name == "00001"        # asked for later: it runs
    ev.pool.shutdown()
