"""The command line (poroframe.cli) and the results directory (poroframe.run.output, poroframe.run)."""

import json
import signal
import subprocess
import sys
import time


from poroframe.cli import main
from tests.helpers import ROOT, SCENARIOS, read_probes

TERZAGHI = SCENARIOS / "terzaghi_column.toml"


def test_version_names_the_stack(capsys):
    assert main(["--version"]) == 0
    out = capsys.readouterr().out
    for word in ("poroframe", "dolfinx    0.9", "petsc", "petsc4py", "mpi", "OpenBLAS"):
        assert word in out


def test_plugins_lists_what_each_provides(capsys):
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    assert "provides phase solid" in out and "provides law solid.stress.linear_elastic" in out
    assert "provides geometry column" in out
    assert "provides target ldf" in out and "provides command experiment" in out     # poroframe-ldf


def test_schema_documents_every_plugin_parameter(capsys):
    assert main(["schema"]) == 0
    out = capsys.readouterr().out
    for word in ("[phases.solid]", "`E` | Pa", "`permeability` | m^2", "[time]", "kind = \"column\""):
        assert word in out


def test_help_on_every_command():
    for cmd in ([], ["check"], ["run"], ["plugins"], ["schema"], ["sensitivity"], ["calibrate"], ["experiment"]):
        r = subprocess.run([sys.executable, "-m", "poroframe.cli", *cmd, "--help"], capture_output=True, text=True)
        assert r.returncode == 0 and "usage:" in r.stdout


def test_help_documents_the_exit_codes_on_every_command():
    for cmd in ([], ["check"], ["run"], ["plugins"], ["schema"], ["sensitivity"], ["calibrate"], ["experiment"]):
        r = subprocess.run([sys.executable, "-m", "poroframe.cli", *cmd, "--help"], capture_output=True, text=True)
        text = " ".join(r.stdout.split())
        assert "exit status: 0 done; 1 a run failed" in text and "2 bad input" in text and "3 interrupted" in text
    r = subprocess.run([sys.executable, "-m", "poroframe.cli", "run", "--help"], capture_output=True, text=True)
    assert "--overwrite" in r.stdout


def test_check_accepts_the_scenario(capsys):
    assert main(["check", str(TERZAGHI)]) == 0
    assert "ok" in capsys.readouterr().out


def test_run_writes_the_results_directory(tmp_path, capsys):
    out = tmp_path / "res"
    assert main(["run", str(TERZAGHI), "--out", str(out), "--set", "time.end=20"]) == 0
    stdout = capsys.readouterr().out
    assert "step    40/40" in stdout and "ETA" in stdout and "newton" in stdout
    names = {p.name for p in out.iterdir()}
    assert {"scenario.toml", "run.json", "run.log", "probes.csv", "probes.png", "fields"} <= names
    assert {"u.bp", "p_l.bp"} <= {p.name for p in (out / "fields").iterdir()}
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "completed" and info["ranks"] == 1
    assert info["versions"]["dolfinx"].startswith("0.9") and "solid" in info["plugins"]
    assert info["statistics"]["steps"] == 40 and info["statistics"]["newton_iterations"] >= 20  # rest steps are exact equilibria
    probes = read_probes(out)
    assert list(probes) == ["time", "p_bottom", "u_top"] and len(probes["time"]) == 41
    assert "end = 20" in (out / "scenario.toml").read_text()  # the scenario as run


def test_quiet_run_prints_no_progress(tmp_path, capsys):
    assert main(["run", str(TERZAGHI), "--out", str(tmp_path / "q"), "--quiet", "--set", "time.end=2"]) == 0
    assert "step" not in capsys.readouterr().out


def test_failed_solve_says_where_and_keeps_what_was_computed(tmp_path, capsys):
    out = tmp_path / "fail"
    code = main(["run", str(TERZAGHI), "--out", str(out), "--quiet", "--set", "solver.rtol=1e-300", "--set", "solver.stol=0",
                 "--set", "solver.max_iterations=3"])
    assert code == 1
    err = capsys.readouterr().err
    assert "step 21, t = 10.5 s" in err and "did not converge" in err and "field" in err
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "failed" and "step 21" in info["message"]
    assert len(read_probes(out)["time"]) == 21  # the initial state and 20 converged steps


def test_killed_run_never_reads_as_complete(tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "poroframe.cli", "run", str(TERZAGHI), "--out", str(out),
                             "--quiet", "--set", "time.dt=0.01"], cwd=ROOT)
    deadline = time.time() + 120
    while time.time() < deadline and not ((out / "probes.csv").exists()
                                          and len((out / "probes.csv").read_text().splitlines()) > 20):
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "running" and "finished" not in info
