"""Sensitivity studies (poroframe.studies.sensitivity) on a cheap analytic model: a test-only phase whose
output is the Ishigami function of its three parameters, run through the whole machinery
(scenario overrides, results directories, probes, resumption, SALib)."""

import csv
import json
import math

import numpy as np
import pytest

from poroframe.studies import sensitivity
from poroframe.core.parameter import Parameter
from poroframe.core.phase import Output
from poroframe.core.plugin import load_registry
from tests.helpers import output_phase_plugin
from tests.studies.models import one_cell_scenario

A, B = 7.0, 0.1
# the known indices of f = sin x1 + a sin² x2 + b x3⁴ sin x1 on [−π, π]³
V1 = 0.5 * (1 + B * math.pi ** 4 / 5) ** 2
V2 = A ** 2 / 8
V13 = B ** 2 * math.pi ** 8 * (1 / 18 - 1 / 50)
V = V1 + V2 + V13
EXACT_S1 = [V1 / V, V2 / V, 0.0]
EXACT_ST = [(V1 + V13) / V, V2 / V, V13 / V]


def ishigami_plugin():
    params = tuple(Parameter(f"x{i}", "-", 0.0, f"input x{i}", float, -math.pi, math.pi) for i in (1, 2, 3))

    def outputs(p):
        from dolfinx import fem

        value = math.sin(p["x1"]) + A * math.sin(p["x2"]) ** 2 + B * p["x3"] ** 4 * math.sin(p["x1"])
        return (Output("ishigami", lambda s: fem.Constant(s.measures.mesh, value), "-", "f(x1, x2, x3)"),)

    return output_phase_plugin("ishigami", "the Ishigami function (test only)", params, outputs)


SCENARIO = one_cell_scenario("ishigami", 1.0, 1.0, "f")


def write_study(tmp_path, method, samples, extra=""):
    (tmp_path / "ishigami.toml").write_text(SCENARIO)
    params = "".join(f"[parameters.x{i}]\nkey = \"phases.ishigami.x{i}\"\nminimum = {-math.pi!r}\n"
                     f"maximum = {math.pi!r}\nbase = 0.5\n" for i in (1, 2, 3))
    path = tmp_path / f"{method}.toml"
    path.write_text(f"[study]\nname = \"{method}\"\nscenario = \"ishigami.toml\"\nmethod = \"{method}\"\n"
                    f"samples = {samples}\njobs = 0\nseed = 3\n{extra}\n{params}"
                    "[quantities.f]\nprobe = \"f\"\nreduce = \"final\"\n")
    return path


@pytest.fixture(scope="module")
def registry():
    return load_registry([ishigami_plugin()])


def test_saltelli_indices_of_ishigami_within_their_confidence_intervals(tmp_path, registry):
    path = write_study(tmp_path, "saltelli", 256, "second_order = false\nsurrogate_degree = 8")
    s = sensitivity.execute(path, tmp_path / "out", registry=registry, quiet=True)
    assert s["runs"] == 1 + 256 * 5 and not s["failed_or_missing"]
    for i, row in enumerate(s["indices"]):
        print(f"x{i + 1}: S1 {row['S1']:.3f} ± {row['S1_conf']:.3f} (exact {EXACT_S1[i]:.3f}), "
              f"ST {row['ST']:.3f} ± {row['ST_conf']:.3f} (exact {EXACT_ST[i]:.3f})")
        assert abs(row["S1"] - EXACT_S1[i]) <= max(row["S1_conf"], 0.02)
        assert abs(row["ST"] - EXACT_ST[i]) <= max(row["ST_conf"], 0.02)
        assert row["S1_conf"] < 0.3 and row["ST_conf"] < 0.3
    S1 = [r["S1"] for r in s["indices"]]
    ST = [r["ST"] for r in s["indices"]]
    assert S1[1] > S1[0] > S1[2] and ST[2] > S1[2] + 0.1     # x2 first; x3 acts only with x1
    # the polynomial-chaos surrogate of the same runs: far closer than the Saltelli estimator
    assert s["surrogate"]["degree"] >= 6 and s["surrogate"]["loo_r2"] > 0.99
    for i, row in enumerate(s["indices"]):
        assert abs(row["S1_pce"] - EXACT_S1[i]) < 0.03 and abs(row["ST_pce"] - EXACT_ST[i]) < 0.03, row
    # resumable: nothing is run again, the same indices come out
    runs = tmp_path / "out" / "runs"
    stamp = {p.name: (p / "run.json").stat().st_mtime_ns for p in runs.iterdir()}
    again = sensitivity.execute(path, tmp_path / "out", registry=registry, quiet=True)
    assert {p.name: (p / "run.json").stat().st_mtime_ns for p in runs.iterdir()} == stamp
    assert again["indices"] == s["indices"]
    assert (tmp_path / "out" / "indices.png").exists()


def test_failed_samples_are_reported_and_their_blocks_excluded(tmp_path, registry):
    path = write_study(tmp_path, "saltelli", 16, "second_order = false")
    out = tmp_path / "out"
    sensitivity.execute(path, out, registry=registry, quiet=True)
    # sample 7 "failed" (as a diverged solve leaves it): its block of D + 2 = 5 rows is dropped
    info = json.loads((out / "runs" / "00007" / "run.json").read_text())
    (out / "runs" / "00007" / "run.json").write_text(json.dumps(dict(info, status="failed")))
    s = sensitivity.execute(path, out, registry=registry, quiet=True, analyse_only=True)
    assert s["failed_or_missing"] == [7] and s["excluded_blocks"] == 1
    rows = list(csv.DictReader(open(out / "runs.csv")))
    assert rows[7]["status"] == "failed" and rows[7]["f"] == "nan"


def test_the_studys_method_reproduces_a_hand_computation(tmp_path, registry):
    path = write_study(tmp_path, "study", 3, "pair_samples = 2")
    path.write_text(path.read_text().replace('reduce = "final"', 'reduce = "mean_ratio"'))
    s = sensitivity.execute(path, tmp_path / "out", registry=registry, quiet=True)
    assert s["runs"] == 1 + 3 * 3 + 3 * 2
    rows = list(csv.DictReader(open(tmp_path / "out" / "runs.csv")))
    x = np.array([[float(r[f"x{i}"]) for i in (1, 2, 3)] for r in rows])
    f = np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])
    var = f / f[0]                                       # Var = R/R_0 (one output time)
    np.testing.assert_allclose([float(r["f"]) for r in rows], var, rtol=1e-12)
    rel = x / 0.5 - 1                                    # relative variations (base 0.5)
    assert np.all(rel >= -0.95 - 1e-12) and np.all(x <= math.pi)
    theta = []
    for i in range(3):                                   # slope through (0, 1) of each one-at-a-time set
        sel = [k for k, r in enumerate(rows) if r["label"] == f"oat:x{i + 1}"]
        theta.append(np.dot(rel[sel, i], var[sel] - 1) / np.dot(rel[sel, i], rel[sel, i]))
    theta = np.array(theta)
    np.testing.assert_allclose([r["theta"] for r in s["indices"]], theta, rtol=1e-10)
    np.testing.assert_allclose([r["S1"] for r in s["indices"]], theta ** 2 / np.sum(theta ** 2), rtol=1e-10)
    # second order: Var = 1 + Σθ_i x_i + Σθ_ij x_i x_j over all one-at-a-time and pair runs
    A2 = np.column_stack([rel[1:], rel[1:, 0] * rel[1:, 1], rel[1:, 0] * rel[1:, 2], rel[1:, 1] * rel[1:, 2]])
    coef = np.linalg.lstsq(A2, var[1:] - 1, rcond=None)[0]
    total = np.sum(coef ** 2)
    np.testing.assert_allclose([r["S2"] for r in s["second_order"]], coef[3:] ** 2 / total, rtol=1e-8)
    np.testing.assert_allclose([r["S1_second_order_fit"] for r in s["indices"]], coef[:3] ** 2 / total, rtol=1e-8)


def test_morris_ranks_ishigami_inputs(tmp_path, registry):
    s = sensitivity.execute(write_study(tmp_path, "morris", 20), tmp_path / "out", registry=registry, quiet=True)
    mu = {r["parameter"]: r["mu_star"] for r in s["indices"]}
    print("Morris mu*:", mu)
    assert mu["x2"] > mu["x3"] > 0 and mu["x1"] > mu["x3"]


@pytest.mark.parametrize("edit,words", [
    (("method = \"saltelli\"", "method = \"sobol\""), ["[study.method]", "sobol"]),
    (("maximum = 3.141592653589793\nbase = 0.5\n[parameters.x3]", "maximum = -4.0\nbase = 0.5\n[parameters.x3]"),
     ["[parameters.x2]", "minimum < maximum"]),
    (("reduce = \"final\"", "reduce = \"median\""), ["[quantities.f.reduce]", "median"]),
])
def test_a_bad_study_file_is_refused_naming_the_key(tmp_path, capsys, edit, words):
    from poroframe.cli import main

    path = write_study(tmp_path, "saltelli", 8)
    text = path.read_text()
    assert edit[0] in text
    path.write_text(text.replace(edit[0], edit[1], 1))
    assert main(["sensitivity", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert all(w in err for w in words), err
    assert not (tmp_path / "out").exists()


def test_pce_indices_of_a_polynomial_are_exact():
    """f = x1 + x2² + x1·x3/2 on [−1, 1]³: Var x1 = 1/3, Var x2² = 4/45, Var x1x3/2 = 1/36."""
    from poroframe.studies import surrogate

    rng = np.random.default_rng(5)
    xi = rng.uniform(-1, 1, (60, 3))
    y = xi[:, 0] + xi[:, 1] ** 2 + 0.5 * xi[:, 0] * xi[:, 2]
    V = 1 / 3 + 4 / 45 + 1 / 36
    r = surrogate.sobol(xi, y, ["a", "b", "c"], max_degree=3, bootstrap=50)
    assert r["degree"] >= 2 and r["loo_rms"] < 1e-10 and r["variance"] == pytest.approx(V, rel=1e-10)
    for name, s1, st in (("a", 1 / 3 / V, (1 / 3 + 1 / 36) / V), ("b", 4 / 45 / V, 4 / 45 / V), ("c", 0.0, 1 / 36 / V)):
        assert r["S1"][name] == pytest.approx(s1, abs=1e-10) and r["ST"][name] == pytest.approx(st, abs=1e-10)
    assert r["S2"][("a", "c")] == pytest.approx(1 / 36 / V, abs=1e-10) and r["S2"][("a", "b")] == pytest.approx(0, abs=1e-10)
    assert r["S1_conf"]["a"] < 1e-8                    # an exact fit: every bootstrap agrees



def test_sigterm_stops_the_running_samples_and_the_study(tmp_path):
    """SIGTERM to ``poroframe sensitivity`` with ``jobs = 2`` (samples run from pool threads) goes on
    to both running samples: each checkpoints and stops (``interrupted``), no other sample starts,
    none is left running, and the study exits 3 without analysing."""
    from pathlib import Path

    from tests.helpers import stop_study_once_checkpointed

    scenario = Path(__file__).resolve().parents[2] / "scenarios" / "phalanx_set1_draft.toml"
    sets = ["geometry.size_probe=2e-3", "geometry.size_inlet=4e-3", "geometry.size_far=6e-3", "time.end=115.0",
            "time.dt=0.25", "checkpoint.every_steps=2", "output.every=0", "output.plot=false", "output.fields=[]"]
    path = tmp_path / "study.toml"
    path.write_text(f'[study]\nname = "stop"\nscenario = "{scenario}"\nmethod = "study"\nsamples = 3\njobs = 2\n'
                    f'set = {json.dumps(sets)}\n[parameters.E]\nkey = "phases.solid.E"\nminimum = 5e4\n'
                    'maximum = 1e6\n[quantities.ldf]\nprobe = "ldf_pct"\nreduce = "final"\n')
    out = tmp_path / "out"
    base = out / "runs" / "00000"
    base.mkdir(parents=True)
    (base / "run.json").write_text(json.dumps({"status": "completed"}))   # the base run first: taken as done
    running = [out / "runs" / f"{i:05d}" for i in (1, 2)]
    code, err, left = stop_study_once_checkpointed(["sensitivity", path, "--out", out], out, running)
    assert code == 3 and "stopped" in err, err
    assert left == [], f"runs left behind: {left}"
    assert [json.loads((d / "run.json").read_text())["status"] for d in running] == ["interrupted"] * 2
    assert sorted(p.name for p in (out / "runs").iterdir() if p.is_dir()) == ["00000", "00001", "00002"]
    assert not (out / "summary.json").exists()
