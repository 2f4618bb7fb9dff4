"""Bad study and calibration input (poroframe.studies): refused before the first sample runs and
before the output folder exists — keys, bounds, probes, --only, --analyse-only, fix_from — and a
study none of whose runs completed exits non-zero without indices."""

import json

import pytest

from poroframe.core import scenario as sc
from poroframe.core.plugin import load_registry
from poroframe.errors import ScenarioError, SolveError
from poroframe.studies import calibration, sensitivity
from poroframe.studies.ranges import numeric_keys
from tests.helpers import SCENARIOS, run_cli
from tests.studies.models import write_recordings

STUDY = """[study]
name = "s"
scenario = "{scenario}"
method = "study"
samples = 1
jobs = 0
set = ["time.end=20.0", "output.fields=[]", "output.plot=false"]

[parameters.E]
key = "{key}"
minimum = {minimum}
maximum = {maximum}

[quantities.p]
probe = "{probe}"
"""
GOOD = dict(scenario=SCENARIOS / "terzaghi_column.toml", key="phases.solid.E", minimum=1e3, maximum=1e4,
            probe="p_bottom")


@pytest.fixture(scope="module")
def registry():
    return load_registry()


def study(tmp_path, **change):
    path = tmp_path / "study.toml"
    path.write_text(STUDY.format(**dict(GOOD, **change)))
    return path


@pytest.mark.parametrize("change, where, named", [
    ({"key": "phases.solid.EE"}, "parameters.E.key", "did you mean 'phases.solid.E'"),
    ({"key": "metadata.name"}, "parameters.E.key", "numeric value"),
    ({"key": "phases.solid.nu", "minimum": 0.1, "maximum": 0.7}, "parameters.E.maximum", "phases.solid.nu"),
    ({"key": "phases.solid.E", "minimum": -5.0}, "parameters.E.minimum", "phases.solid.E"),
    ({"key": "time.dt", "minimum": 0.0, "maximum": 1.0}, "parameters.E.minimum", "time.dt"),
    ({"key": "geometry.cells_y", "minimum": 1, "maximum": 10}, "parameters.E", "expected an integer"),
    ({"probe": "p_botom"}, "quantities.p.probe", "did you mean 'p_bottom'"),
])
def test_study_input_refused_before_anything_is_written(tmp_path, registry, change, where, named):
    with pytest.raises(ScenarioError) as e:
        sensitivity.execute(study(tmp_path, **change), tmp_path / "out", registry=registry, quiet=True)
    assert e.value.where == where and named in e.value.message, str(e.value)
    assert not (tmp_path / "out").exists()


def test_keys_left_at_their_defaults_have_a_value(registry):
    keys = numeric_keys(sc.load(GOOD["scenario"], registry))
    assert keys["phases.solid.E"] == 5000.0 and "checkpoint.keep" in keys and "time.dt" in keys


@pytest.mark.parametrize("args, named", [(["--only", "7"], "--only"), (["--analyse-only"], "--analyse-only")])
def test_only_and_analyse_only_are_checked_before_writing(tmp_path, args, named):
    r = run_cli(["sensitivity", study(tmp_path), "--out", tmp_path / "out", *args])
    assert r.returncode == 2 and named in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert not (tmp_path / "out").exists()


def test_a_study_whose_every_run_failed_exits_1_without_indices(tmp_path, registry, monkeypatch):
    def failing(scenario, sets, run_dir, **kw):
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "run.json").write_text(json.dumps({"status": "failed", "message": "Newton diverged"}))
        return "failed"

    monkeypatch.setattr(sensitivity, "run_point", failing)
    with pytest.raises(SolveError, match="none of the 2 runs completed.*Newton diverged"):
        sensitivity.execute(study(tmp_path), tmp_path / "out", registry=registry, quiet=True)
    assert (tmp_path / "out" / "runs.csv").exists()
    assert not (tmp_path / "out" / "indices.csv").exists() and not (tmp_path / "out" / "summary.json").exists()


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    import numpy as np

    folder = tmp_path_factory.mktemp("recordings") / "data"
    t = np.arange(0.0, 300.0 + 1e-9, 0.5)
    write_recordings(folder, t, np.full_like(t, 50.0), noise=1.0, copies=4, seed=2)
    return folder


def calibration_file(tmp_path, data, extra="", key="phases.solid.E", minimum=5e4):
    path = tmp_path / "cal.toml"
    path.write_text(f"""[calibration]\nname = "x"\nscenario = "{SCENARIOS / 'phalanx_set1_draft.toml'}"\ndata = "{data}"
{extra}
[parameters.E]\nkey = "{key}"\nminimum = {minimum!r}\nmaximum = 1e6\ninitial = 2e5
""")
    return path


@pytest.mark.parametrize("extra, key, minimum, where, named", [
    ('probe = "ldf_pc"', "phases.solid.E", 5e4, "calibration.probe", "did you mean 'ldf_pct'"),
    ("", "phases.solid.EE", 5e4, "parameters.E.key", "phases.solid.EE"),
    ("", "phases.solid.E", -1.0, "parameters.E.minimum", "phases.solid.E"),
    ('fix_from = "empty.csv"', "phases.solid.E", 5e4, "calibration.fix_from", "the file is empty"),
    ('fix_from = "nocolumn.csv"', "phases.solid.E", 5e4, "calibration.fix_from", "no column parameter"),
    ('fix_from = "text.csv"', "phases.solid.E", 5e4, "calibration.fix_from", "line 3: column ST: 'big'"),
    ('fix_from = "absent.csv"', "phases.solid.E", 5e4, "calibration.fix_from", "absent.csv"),
])
def test_calibration_input_refused_naming_the_key(tmp_path, data, registry, extra, key, minimum, where, named):
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "nocolumn.csv").write_text("name,ST\nE,0.5\n")
    (tmp_path / "text.csv").write_text("parameter,ST\nE,0.5\nL,big\n")
    with pytest.raises(ScenarioError) as e:
        calibration.load(calibration_file(tmp_path, data, extra, key, minimum), registry)
    assert e.value.where == where and named in e.value.message, str(e.value)
