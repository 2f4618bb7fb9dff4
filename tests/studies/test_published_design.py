"""The published sensitivity design (method ``published``, poroframe.studies.sensitivity.published):
the design file of scenarios/studies against MODEL.md's list, both estimators against hand
computations, the written (misprinted) variations, and a run of the method on a one-cell model."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from poroframe.errors import ScenarioError
from poroframe.studies import sensitivity
from poroframe.studies.ranges import ParameterRange
from poroframe.studies.sensitivity import published
from tests.studies.test_sensitivity import A, B, registry, write_study  # noqa: F401 (fixture)

STUDY = Path(__file__).parents[2] / "scenarios" / "studies" / "phalanx_published_design.toml"
REF = {"E": 2e5, "L_l": 1e-14, "L_b": 1e-9, "alpha": 3.0, "K": 1e3}
INLET = {1e-8: 400.0, 5e-9: 800.0, 5e-10: 8000.0, 1e-10: 40000.0}     # Pa; else 4000 Pa


def model_md_runs() -> list[dict]:
    """The 54 perturbed runs as MODEL.md lists them (changes from REF)."""
    single = {"L_l": [1e-15, 1e-13, 5e-14, 5e-15], "L_b": [1e-8, 5e-9, 5e-10], "alpha": [2, 4, 5, 6],
              "K": [5000, 500, 2000, 800], "E": [5e4, 5e5, 3e5, 1e6]}
    runs = [{k: v} for k, vs in single.items() for v in vs]
    with_e = [("L_l", 1e-15), ("L_l", 1e-13), ("L_b", 1e-8), ("alpha", 2), ("alpha", 4), ("K", 5000), ("K", 500)]
    runs += [{"E": e, k: v} for e in (5e4, 5e5) for k, v in with_e]
    runs += [{"L_l": 1e-15, k: v} for k, v in [("L_b", 1e-10), ("L_b", 1e-8), ("alpha", 2), ("alpha", 4),
                                              ("K", 5000), ("K", 500)]]
    runs += [{"L_l": 1e-13, k: v} for k, v in [("L_b", 1e-8), ("alpha", 2), ("alpha", 4), ("alpha", 5),
                                              ("alpha", 6), ("K", 5000), ("K", 500)]]
    runs += [{"L_b": 1e-8, k: v} for k, v in [("alpha", 2), ("alpha", 4), ("K", 5000), ("K", 500)]]
    runs += [{"alpha": a, "K": k} for a in (2, 4) for k in (5000, 500)]
    return runs


@pytest.fixture(scope="module")
def phalanx():
    return sensitivity.load(STUDY)


def test_the_design_file_holds_the_published_55_runs(phalanx):
    d = phalanx.design
    names = list(phalanx.names)
    assert len(d.runs) == 55 and d.runs[0] == "REF" and d.analysed == ("E", "L_l", "L_b", "alpha", "K")
    scale = {"K": math.pi / 2, "p_inlet": 1 / 4000}
    written = [{n: d.values[k, i] / scale.get(n, 1.0) for i, n in enumerate(names)} for k in range(55)]
    assert all(math.isclose(written[0][n], v, rel_tol=1e-12) for n, v in REF.items())
    changes = []
    for row in written[1:]:
        changes.append({n: row[n] for n in REF if not math.isclose(row[n], REF[n], rel_tol=1e-12)})
        assert math.isclose(row["p_inlet"], INLET.get(row["L_b"], 4000.0), rel_tol=1e-12), row
    key = lambda c: tuple(sorted((n, float(f"{v:.12g}")) for n, v in c.items()))      # noqa: E731
    assert sorted(map(key, changes)) == sorted(map(key, model_md_runs()))
    counts = {lab: d.labels.count(lab) for lab in set(d.labels)}
    assert counts == {"base": 1, "oat:L_l": 4, "oat:L_b": 3, "oat:alpha": 4, "oat:K": 4, "oat:E": 4,
                      "pair:E:L_l": 4, "pair:E:L_b": 2, "pair:E:alpha": 4, "pair:E:K": 4, "pair:L_l:L_b": 3,
                      "pair:L_l:alpha": 6, "pair:L_l:K": 4, "pair:L_b:alpha": 2, "pair:L_b:K": 2, "pair:alpha:K": 4}


def test_the_written_variations_change_exactly_the_listed_runs(phalanx):
    d = phalanx.design
    names = list(phalanx.names)
    true, written = published.variations(d, False), published.variations(d, True)
    np.testing.assert_allclose(true, (d.values - d.values[0]) / d.values[0], rtol=0, atol=0)
    differ = {(d.runs[k], names[i]): written[k, i] for k, i in zip(*np.nonzero(true != written))}
    expected = {("L_b=5e-9", "L_b"): 9.0, ("alpha=5", "alpha"): 1.0,
                ("L_l=1e-15 alpha=4", "alpha"): -0.25, ("L_l=1e-13 alpha=4", "alpha"): -0.25,
                ("L_b=1e-8 K=5000", "K"): -0.5, ("L_b=1e-8 K=500", "K"): -0.95,
                ("alpha=2 K=5000", "K"): -0.5, ("alpha=2 K=500", "K"): -0.95,
                ("alpha=4 K=5000", "K"): -0.5, ("alpha=4 K=500", "K"): -0.95}
    assert differ == pytest.approx(expected, abs=1e-15)
    k = d.runs.index("alpha=4 K=5000")
    assert true[k, names.index("K")] == pytest.approx(4.0) and true[k, names.index("alpha")] == pytest.approx(1 / 3)


def test_on_an_exact_model_least_squares_recovers_the_coefficients_the_published_estimator_not(phalanx):
    """Var = 1 + Σc_i x_i + Σc_ij x_i x_j on the published design's true variations: least squares
    gives every c back; the published pair estimator mixes in the first order, and is undefined
    on the pairs whose α = 2, 4 variations cancel (Σ x_i x_j = 0)."""
    d, names = phalanx.design, list(phalanx.names)
    x = published.variations(d, False)
    c1 = {"E": 0.2, "L_l": 0.05, "L_b": -0.01, "alpha": -0.3, "K": 0.06}
    c2 = {("E", "L_l"): 0.1, ("E", "L_b"): 0.02, ("E", "alpha"): -0.4, ("E", "K"): 0.15, ("L_l", "L_b"): -0.01,
          ("L_l", "alpha"): 0.03, ("L_l", "K"): 0.004, ("L_b", "alpha"): -0.05, ("L_b", "K"): -0.009,
          ("alpha", "K"): -0.2}
    col = {n: names.index(n) for n in c1}
    Y = 1 + sum(c * x[:, col[n]] for n, c in c1.items()) + sum(
        c * x[:, col[a]] * x[:, col[b]] for (a, b), c in c2.items())
    rows, second = published.estimate(d, names, Y, written=True)
    for r in rows:
        assert r["theta_ls"] == pytest.approx(c1[r["parameter"]], rel=1e-12)
        assert r["theta_true_x"] == pytest.approx(c1[r["parameter"]], rel=1e-12)   # one parameter: same
    L_b = rows[names.index("L_b")]
    k = [i for i, lab in enumerate(d.labels) if lab == "oat:L_b"]
    assert L_b["theta"] == pytest.approx(-0.01 * x[k, col["L_b"]].sum() / (x[k, col["L_b"]].sum() + 9 - 4), rel=1e-12)
    by = {tuple(s["pair"].split(":")): s for s in second}
    for pair, c in c2.items():
        assert by[pair]["theta_ls"] == pytest.approx(c, rel=1e-10), pair
    for pair in (("E", "alpha"), ("L_b", "alpha"), ("alpha", "K")):
        assert math.isnan(by[pair]["theta_true_x"]) and math.isnan(by[pair]["theta"]), pair
    k = [i for i, lab in enumerate(d.labels) if lab == "pair:E:L_l"]
    xe, xl = x[k, col["E"]], x[k, col["L_l"]]
    assert by[("E", "L_l")]["theta_true_x"] == pytest.approx(np.sum(Y[k] - 1) / np.sum(xe * xl), rel=1e-12)
    assert abs(by[("E", "L_l")]["theta_true_x"] - 0.1) > 0.05


# ----------------------------------------------------------------------------- estimators by hand
RANGES = (ParameterRange("a", "x.a", 0.1, 10.0), ParameterRange("b", "x.b", 0.1, 10.0))
SYNTHETIC = """# a synthetic design: a base 1, b base 2
run,a,b,written_x
REF,1,2,
a1,2,2,
a2,0.5,2,
a3,4,2,{a3}
b1,1,4,
b2,1,1,
ab1,2,4,
ab2,0.5,1,
"""
VAR = np.array([1.0, 1.5, 0.9, 2.0, 0.8, 1.2, 1.0, 1.3])   # Var_k per run


def synthetic(tmp_path, a3_written=""):
    path = tmp_path / "design.csv"
    path.write_text(SYNTHETIC.format(a3=a3_written))
    return published.read_design(path, RANGES, {}, [])


def test_both_estimators_match_a_hand_computation(tmp_path):
    d = synthetic(tmp_path)
    assert d.labels == ("base", "oat:a", "oat:a", "oat:a", "oat:b", "oat:b", "pair:a:b", "pair:a:b")
    rows, second = published.estimate(d, ["a", "b"], VAR, written=False)
    # x_a = 1, -0.5, 3 with r = 0.5, -0.1, 1.0; x_b = 1, -0.5 with r = -0.2, 0.2
    pub_a, pub_b = 1.4 / 3.5, 0.0 / 0.5
    ls_a, ls_b = (0.5 + 0.05 + 3.0) / (1 + 0.25 + 9), (-0.2 - 0.1) / (1 + 0.25)
    # pair runs: x_a x_b = 1, 0.25 with r = 0, 0.3
    pub_ab = 0.3 / 1.25
    res = [0.0 - ls_a - ls_b, 0.3 + 0.5 * ls_a + 0.5 * ls_b]          # what the first order leaves
    ls_ab = (1 * res[0] + 0.25 * res[1]) / (1 + 0.0625)
    a, b = rows
    assert (a["theta"], b["theta"], second[0]["theta"]) == pytest.approx((pub_a, pub_b, pub_ab), rel=1e-14, abs=1e-15)
    assert (a["theta_ls"], b["theta_ls"], second[0]["theta_ls"]) == pytest.approx((ls_a, ls_b, ls_ab), rel=1e-14)
    assert abs(a["theta"] - a["theta_ls"]) > 0.05 and abs(b["theta"] - b["theta_ls"]) > 0.2   # they differ
    assert a["S1"] == pytest.approx(1.0) and b["S1"] == pytest.approx(0.0, abs=1e-30)
    assert a["S1_ls"] == pytest.approx(ls_a ** 2 / (ls_a ** 2 + ls_b ** 2), rel=1e-14)
    total = ls_a ** 2 + ls_b ** 2 + ls_ab ** 2
    assert (a["S1_second_order_ls"], second[0]["S2_ls"]) == pytest.approx((ls_a ** 2 / total, ls_ab ** 2 / total), rel=1e-13)
    assert second[0]["S2"] == pytest.approx(pub_ab ** 2 / (pub_a ** 2 + pub_ab ** 2), rel=1e-13)
    assert "theta_true_x" not in a and a["runs"] == 3 and second[0]["runs"] == 2


def test_the_written_variation_enters_the_published_estimator_only(tmp_path):
    d = synthetic(tmp_path, "a=2.5")
    rows, _ = published.estimate(d, ["a", "b"], VAR, written=True)
    a = rows[0]
    assert a["theta"] == pytest.approx(1.4 / (1 - 0.5 + 2.5), rel=1e-14)           # written x of run a3
    assert a["theta_true_x"] == pytest.approx(1.4 / 3.5, rel=1e-14)
    assert a["theta_ls"] == pytest.approx(3.55 / 10.25, rel=1e-14)                   # true x always
    failed = VAR.copy()
    failed[3] = np.nan                                                                 # a failed run is dropped
    assert published.estimate(d, ["a", "b"], failed, written=True)[0][0]["theta"] == pytest.approx(0.4 / 0.5)


@pytest.mark.parametrize("text,where", [
    ("run,a,written_x\nREF,1,\n", "header"),                                  # a parameter's column missing
    ("run,a,b\nREF,1,2\na1,20,2\n", "a1.a"),                                 # outside the range
    ("run,a,b\nREF,1,2\nab,2,4\nab,1,3\n", "run"),                            # a name twice
    ("run,a,b\nREF,1,2\nnone,1,2\n", "none"),                                 # varies nothing
    ("run,a,b,written_x\nREF,1,2,\na1,2,2,b=3\n", "a1.written_x"),            # b is not varied by a1
    ("run,a,b\nREF,1,2\na1,two,2\n", "a1.a"),
    ("run,a,b\nb1,1,4\n", "REF"),
])
def test_a_bad_design_file_is_refused_naming_the_run_and_column(tmp_path, text, where):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ScenarioError) as e:
        published.read_design(path, RANGES, {}, [])
    assert e.value.source == str(path) and e.value.where == where, str(e.value)


# ----------------------------------------------------------------------------- the method end to end
DESIGN = """run,x1,x2,x3,written_x
REF,0.5,0.5,0.5,
x1a,1.0,0.5,0.5,
x1b,0.25,0.5,0.5,x1=-0.2
x2a,0.5,1.5,0.5,
x3a,0.5,0.5,2.0,
x12,1.0,1.5,0.5,
x13,1.0,0.5,2.0,
"""


def write_published(tmp_path, design=DESIGN, written="true"):
    path = write_study(tmp_path, "published", 1, f"\n[design]\nfile = \"design.csv\"\nwritten_variations = {written}\n")
    path.write_text(path.read_text().replace('reduce = "final"', 'reduce = "mean_ratio"'))
    (tmp_path / "design.csv").write_text(design)
    return path


def test_the_published_method_runs_its_design_and_resumes(tmp_path, registry):  # noqa: F811
    path = write_published(tmp_path)
    s = sensitivity.execute(path, tmp_path / "out", registry=registry, quiet=True)
    assert s["runs"] == 7 and not s["failed_or_missing"] and s["written_variations"]
    rows = list(csv.DictReader(open(tmp_path / "out" / "runs.csv")))
    assert [r["label"] for r in rows] == ["base", "oat:x1", "oat:x1", "oat:x2", "oat:x3", "pair:x1:x2", "pair:x1:x3"]
    x = np.array([[float(r[f"x{i}"]) for i in (1, 2, 3)] for r in rows])
    f = np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])
    var = f / f[0]
    np.testing.assert_allclose([float(r["f"]) for r in rows], var, rtol=1e-12)
    rel = x / 0.5 - 1
    by = {r["parameter"]: r for r in s["indices"]}
    assert by["x1"]["theta"] == pytest.approx((var[1] + var[2] - 2) / (rel[1, 0] - 0.2), rel=1e-12)
    assert by["x1"]["theta_true_x"] == pytest.approx((var[1] + var[2] - 2) / (rel[1, 0] + rel[2, 0]), rel=1e-12)
    ls1 = np.dot(rel[1:3, 0], var[1:3] - 1) / np.dot(rel[1:3, 0], rel[1:3, 0])
    ls2 = (var[3] - 1) / rel[3, 1]
    assert by["x1"]["theta_ls"] == pytest.approx(ls1, rel=1e-12) and by["x2"]["theta_ls"] == pytest.approx(ls2, rel=1e-12)
    pair = {p["pair"]: p for p in s["second_order"]}
    assert set(pair) == {"x1:x2", "x1:x3"}
    left = var[5] - 1 - ls1 * rel[5, 0] - ls2 * rel[5, 1]
    assert pair["x1:x2"]["theta_ls"] == pytest.approx(left / (rel[5, 0] * rel[5, 1]), rel=1e-10)
    runs = tmp_path / "out" / "runs"
    stamp = {p.name: (p / "run.json").stat().st_mtime_ns for p in runs.iterdir()}
    again = sensitivity.execute(path, tmp_path / "out", registry=registry, quiet=True)
    assert {p.name: (p / "run.json").stat().st_mtime_ns for p in runs.iterdir()} == stamp
    assert again["indices"] == s["indices"]


@pytest.mark.parametrize("edit,words", [
    (("REF,0.5,0.5,0.5,", "REF,0.6,0.5,0.5,"), ["design.csv", "[REF]", "x1"]),           # not the base point
    (("x1b,0.25", "x1b,9.0"), ["design.csv", "[x1b.x1]", "outside"]),
    (("x1=-0.2", "x4=-0.2"), ["design.csv", "[x1b.written_x]"]),
])
def test_a_bad_published_study_is_refused_before_anything_runs(tmp_path, registry, edit, words):  # noqa: F811
    path = write_published(tmp_path, DESIGN.replace(*edit))
    with pytest.raises(ScenarioError) as e:
        sensitivity.execute(path, tmp_path / "out", registry=registry, quiet=True)
    assert e.value.exit_code == 2 and all(w in str(e.value) for w in words), str(e.value)
    assert not (tmp_path / "out").exists()


def test_the_design_table_belongs_to_the_published_method_only(tmp_path):
    path = write_published(tmp_path)
    path.write_text(path.read_text().replace('method = "published"', 'method = "study"'))
    with pytest.raises(ScenarioError, match=r"\[design\]"):
        sensitivity.load(path)
    path.write_text(path.read_text().replace('method = "study"', 'method = "published"')
                    .replace("[design]\nfile = \"design.csv\"\n", "[design]\nfile = \"design.csv\"\ncoupled = [\"x9\"]\n"))
    with pytest.raises(ScenarioError, match=r"design\.coupled"):
        sensitivity.load(path)
