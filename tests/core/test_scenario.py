"""Malformed scenarios: exit status 2, a message naming the file, the key and what is allowed,
and nothing written (tests of poroframe.core.scenario and poroframe.core.model through the CLI)."""


import pytest

from poroframe.core import scenario as sc
from poroframe.errors import ScenarioError
from poroframe.cli import main
from poroframe.core.plugin import load_registry
from tests.helpers import SCENARIOS

BASE = (SCENARIOS / "terzaghi_column.toml").read_text()


def edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def drop(text: str, *starts: str) -> str:
    """Remove the lines that start with any of ``starts``."""
    kept = [line for line in text.splitlines() if not line.startswith(starts)]
    assert len(kept) < len(text.splitlines()), starts
    return "\n".join(kept) + "\n"


# (id, scenario text or None for BASE, --set overrides, words the message must contain)
CASES = [
    ("unknown-top-level", BASE + "\n[solverr]\nx = 1\n", [], ["unknown key 'solverr'", "did you mean 'solver'"]),
    ("unknown-phase-key", edit(BASE, "viscosity = 1.0", "viscosity = 1.0\npermeabilty = 1e-14"), [],
     ["[phases.interstitial_fluid]", "unknown key 'permeabilty'", "did you mean 'permeability'"]),
    ("negative-permeability", edit(BASE, "permeability = 1e-14", "permeability = -1e-14"), [],
     ["[phases.interstitial_fluid.permeability]", "out of range", "(0, inf)"]),
    ("zero-permeability", None, ["phases.interstitial_fluid.permeability=0.0"],
     ["--set phases.interstitial_fluid.permeability", "out of range"]),
    ("nu-one-half", edit(BASE, "nu = 0.2", "nu = 0.5"), [], ["[phases.solid.nu]", "out of range", "(-1, 0.5)"]),
    ("wrong-type", edit(BASE, "E = 5000.0", 'E = "soft"'), [], ["[phases.solid.E]", "expected a number"]),
    ("zero-dt", edit(BASE, "dt = 0.5", "dt = 0.0"), [], ["[time.dt]", "out of range"]),
    ("end-before-start", None, ["time.start=200.0"], ["[time.end]", "must be after start"]),
    ("unknown-phase", BASE + "\n[phases.vascularr]\n", [], ["unknown phase 'vascularr'", "registered phases"]),
    ("checkpoint-key", BASE + "\n[checkpoint]\nevery_step = 10\n", [],
     ["[checkpoint]", "unknown key 'every_step'", "did you mean 'every_steps'"]),
    ("checkpoint-keep-zero", None, ["checkpoint.keep=0"], ["--set checkpoint.keep", "out of range"]),
    ("unknown-region", edit(BASE, "[boundary.left]", "[boundary.lefft]"), [],
     ["[boundary.lefft]", "unknown boundary region", "did you mean 'left'"]),
    ("unknown-condition", edit(BASE, "u_x = 0.0\n[boundary.right]", "u_q = 0.0\n[boundary.right]"), [],
     ["[boundary.left.u_q]", "unknown condition", "u_x", "pressure"]),
    ("unknown-curve", edit(BASE, 'pressure = "load"', 'pressure = "lod"'), [],
     ["[boundary.top.pressure]", "unknown curve 'lod'", "load"]),
    ("unknown-law", edit(BASE, 'stress_law = "linear_elastic"', 'stress_law = "hookean"'), [],
     ["[phases.solid.stress_law]", "unknown solid.stress law 'hookean'", "linear_elastic"]),
    ("missing-law-parameter", drop(BASE, "E = 5000.0"), [], ["[phases.solid.E]", "missing required key"]),
    ("missing-mesh-file", edit(drop(BASE, "height", "width", "cells_"), 'kind = "column"',
                               'kind = "file"\npath = "no_such.msh"'), [],
     ["[geometry.path]", "no such file"]),
    ("unknown-geometry-kind", edit(BASE, 'kind = "column"', 'kind = "cube"'), [],
     ["[geometry.kind]", "unknown geometry kind 'cube'", "column"]),
    ("unknown-probe-quantity", edit(BASE, 'quantity = "p_l"', 'quantity = "p_b"'), [],
     ["[probes.p_bottom.quantity]", "unknown quantity 'p_b'", "p_l"]),
    ("vector-probe", edit(BASE, 'quantity = "u_y"', 'quantity = "u"'), [],
     ["[probes.u_top.quantity]", "is a vector", "u_x, u_y"]),
    ("bad-toml", BASE + "\n[time\n", [], ["not valid TOML"]),
    ("decreasing-curve", edit(BASE, "[15.0, 200.0]", "[5.0, 200.0]"), [], ["[curves.load.points]", "must not decrease"]),
    ("bad-interpolation", edit(BASE, 'interpolation = "half_cosine"', 'interpolation = "cosine"'), [],
     ["[curves.load.interpolation]", "one of 'linear', 'half_cosine', 'step'"]),
    ("incompatible-phases", drop(BASE, "[phases.solid]", "stress_law", "E =", "nu ="), [],
     ["requires state quantity 'solid.volumetric_strain'", "provided by phase solid"]),
    ("bad-set-syntax", None, ["time.dt"], ["expected TABLE.KEY=VALUE"]),
    ("unknown-output-field", None, ['output.fields=["u", "p"]'], ["[output.fields]", "unknown field 'p'"]),
    ("sweep-not-a-list", BASE + '\n[sweep]\n"phases.solid.E" = 5000.0\n', [], ["[sweep.phases.solid.E]", "non-empty list"]),
    ("sweep-bad-value", BASE + '\n[sweep]\n"phases.solid.nu" = [0.2, 0.5]\n', [],
     ["[sweep] variant solid.nu=0.5", "[phases.solid.nu]", "out of range"]),
    ("two-dirichlet-values", edit(BASE, "u_y = 0.0", "u_y = 0.0\nu = 0.0"), [], ["two Dirichlet values"]),
    # numbers anywhere must be finite (issue 19)
    ("nan-boundary-value", edit(BASE, "u_y = 0.0", "u_y = nan"), [], ["[boundary.bottom.u_y]", "not finite"]),
    ("inf-boundary-set", None, ["boundary.top.p_l=-inf"], ["--set boundary.top.p_l", "not finite"]),
    ("inf-scale", edit(BASE, 'pressure = "load"', 'pressure = { curve = "load", scale = inf }'), [],
     ["[boundary.top.pressure.scale]", "not finite"]),
    ("nan-curve-value", edit(BASE, "[10.0, 0.0]", "[10.0, nan]"), [], ["[curves.load.points]", "not finite"]),
    ("inf-curve-time", edit(BASE, "[10.0, 0.0]", "[inf, 0.0]"), [], ["[curves.load.points]", "not finite"]),
    ("nan-probe-option", None, ["probes.p_bottom.relative_to_time=nan"],
     ["[probes.p_bottom.relative_to_time]", "not finite"]),
    ("inf-petsc-value", None, ["solver.petsc.ksp_rtol=inf"], ["[solver.petsc.ksp_rtol]", "not finite"]),
    ("inf-snapshot", None, ["output.snapshots=[inf]"], ["[output.snapshots]"]),
    # raw PETSc options (issue 19)
    ("unknown-petsc-option", None, ["solver.petsc.ksp_typo_rtol=1e-3"],
     ["[solver.petsc.ksp_typo_rtol]", "not an option"]),
    ("unknown-ksp-type", None, ['solver.petsc.ksp_type="no_such_krylov"'],
     ["[solver.petsc.ksp_type]", "unknown type name", "gmres"]),
    ("unknown-pc-type", None, ['solver.petsc.pc_type="nope"'],
     ["[solver.petsc.pc_type]", "unknown type name", "jacobi"]),
    ("text-for-a-number", None, ['solver.preset="lagged"', 'solver.petsc.ksp_rtol="abc"'],
     ["[solver.petsc.ksp_rtol]", "'abc' refused"]),
    # the default results directory results/NAME stays inside results/ (issue 19)
    ("name-escapes-results", None, ['metadata.name="../../escaped"'], ["[metadata.name]", "plain folder name"]),
    ("name-dot-dot", edit(BASE, 'name = "terzaghi_column"', 'name = ".."'), [], ["[metadata.name]"]),
]


@pytest.mark.parametrize("name,text,sets,words", CASES, ids=[c[0] for c in CASES])
@pytest.mark.parametrize("command", ["check", "run"])
def test_malformed_scenario(tmp_path, capsys, monkeypatch, name, text, sets, words, command):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "bad.toml"
    path.write_text(BASE if text is None else text)
    args = [command, str(path)] + [a for s in sets for a in ("--set", s)]
    if command == "run":
        args += ["--out", str(tmp_path / "out")]
    assert main(args) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err, f"{w!r} not in {err!r}"
    if "--set" not in err and "not valid TOML" not in err and "requires state quantity" not in err \
            and "two Dirichlet" not in err:
        assert str(path) in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"], "something was written"


def test_missing_file_is_exit_2(capsys, tmp_path):
    assert main(["check", str(tmp_path / "nope.toml")]) == 2
    assert "no such scenario file" in capsys.readouterr().err


def test_results_dir_that_is_not_ours_is_refused(tmp_path, capsys):
    out = tmp_path / "precious"
    out.mkdir()
    (out / "thesis.tex").write_text("do not delete")
    assert main(["run", str(SCENARIOS / "terzaghi_column.toml"), "--out", str(out)]) == 2
    assert "not a poroframe results directory" in capsys.readouterr().err
    assert (out / "thesis.tex").read_text() == "do not delete"


def test_override_is_validated_and_applied():
    registry = load_registry()
    s = sc.load(SCENARIOS / "terzaghi_column.toml", registry, ["phases.solid.E=6000", "time.dt=0.25"])
    assert dict(s.phases[0].parameters)["E"] == 6000.0
    assert s.time["dt"] == 0.25
    assert s.blame("phases.solid.E") == "--set phases.solid.E"
    assert s.blame("phases.solid.nu").endswith("terzaghi_column.toml")


def test_override_of_a_phase_the_scenario_does_not_select_is_refused(capsys):
    with pytest.raises(ScenarioError, match=r"no phase 'oxygen' \(its phases: solid, interstitial_fluid\).*"
                                            r"add \[phases.oxygen\] to the scenario file") as e:
        sc.load(SCENARIOS / "terzaghi_column.toml", load_registry(), ["phases.oxygen.supply=1.0"])
    assert e.value.where == "phases.oxygen.supply"
    r = main(["check", str(SCENARIOS / "terzaghi_column.toml"), "--set", "phases.oxygen.supply=1.0"])
    assert r == 2 and "--set phases.oxygen.supply" in capsys.readouterr().err


def test_scenario_objects_are_frozen():
    s = sc.load(SCENARIOS / "terzaghi_column.toml", load_registry())
    with pytest.raises(Exception):
        s.time = {}
    with pytest.raises(TypeError):
        s.time["dt"] = 1.0


def test_dumps_round_trips():
    import tomllib

    raw = sc.read_toml(SCENARIOS / "terzaghi_column.toml")
    assert tomllib.loads(sc.dumps(raw)) == raw


def test_extends_merges_tables_over_the_base(tmp_path):
    (tmp_path / "child.toml").write_text('extends = "%s"\n[metadata]\nname = "child"\n[phases.solid]\nE = 7000.0\n'
                                          % (SCENARIOS / "terzaghi_column.toml"))
    s = sc.load(tmp_path / "child.toml", load_registry())
    params = dict(s.phases[0].parameters)
    assert s.metadata["name"] == "child" and params["E"] == 7000.0 and params["nu"] == 0.2
    assert "load" in s.curves


def test_circular_extends_is_an_error(tmp_path, capsys):
    (tmp_path / "a.toml").write_text('extends = "b.toml"\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    assert main(["check", str(tmp_path / "a.toml")]) == 2
    assert "circular extends" in capsys.readouterr().err


def test_extends_a_list_merges_in_order_then_this_file(tmp_path):
    (tmp_path / "model.toml").write_text('extends = "%s"\n[phases.solid]\nE = 7000.0\nnu = 0.3\n'
                                         % (SCENARIOS / "terzaghi_column.toml"))
    (tmp_path / "numerics.toml").write_text("[time]\ndt = 0.5\n[phases.solid]\nnu = 0.25\n")
    (tmp_path / "child.toml").write_text('extends = ["model.toml", "numerics.toml"]\n'
                                         '[metadata]\nname = "child"\n[time]\nend = 2.0\n')
    s = sc.load(tmp_path / "child.toml", load_registry())
    params = dict(s.phases[0].parameters)
    assert (params["E"], params["nu"]) == (7000.0, 0.25)          # the later base wins
    assert (s.time["dt"], s.time["end"], s.metadata["name"]) == (0.5, 2.0, "child")
    (tmp_path / "other.toml").write_text('extends = ["numerics.toml", "model.toml"]\n[metadata]\nname = "o"\n')
    assert dict(sc.load(tmp_path / "other.toml", load_registry()).phases[0].parameters)["nu"] == 0.3


@pytest.mark.parametrize("value", ["[]", "[1]", '[""]', "3", "{a = 1}"])
def test_extends_of_the_wrong_type_is_an_error(tmp_path, capsys, value):
    (tmp_path / "a.toml").write_text(f"extends = {value}\n")
    assert main(["check", str(tmp_path / "a.toml")]) == 2
    err = capsys.readouterr().err
    assert "a.toml" in err and "extends" in err and "non-empty list" in err


def test_circular_extends_through_a_list_is_an_error(tmp_path, capsys):
    (tmp_path / "n.toml").write_text("[time]\ndt = 1.0\n")
    (tmp_path / "a.toml").write_text('extends = ["n.toml", "b.toml"]\n')
    (tmp_path / "b.toml").write_text('extends = "a.toml"\n')
    assert main(["check", str(tmp_path / "a.toml")]) == 2
    assert "circular extends" in capsys.readouterr().err
