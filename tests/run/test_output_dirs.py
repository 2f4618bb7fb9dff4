"""``--out`` never deletes what poroframe did not write (poroframe.run.output.check_out_dir):
a user's folder, a results directory with other files in it or a live run are refused; a
finished results directory is replaced only with ``--overwrite``; sweeps likewise."""

import json
import socket
import subprocess
import sys

import pytest

from poroframe.cli import main
from tests.helpers import SCENARIOS

TERZAGHI = SCENARIOS / "terzaghi_column.toml"
SHORT = ["--set", "time.end=2", "--set", "output.fields=[]", "--set", "output.plot=false", "--quiet"]


def tree(path):
    return sorted((str(p.relative_to(path)), p.read_bytes() if p.is_file() else b"") for p in path.rglob("*"))


@pytest.fixture
def finished(tmp_path):
    out = tmp_path / "finished"
    assert main(["run", str(TERZAGHI), "--out", str(out), *SHORT]) == 0
    return out


def test_a_finished_run_is_replaced_only_with_overwrite(finished, capsys):
    before = tree(finished)
    assert main(["run", str(TERZAGHI), "--out", str(finished), *SHORT]) == 2
    err = capsys.readouterr().err
    assert "--overwrite" in err and str(finished) in err
    assert tree(finished) == before
    assert main(["run", str(TERZAGHI), "--out", str(finished), *SHORT, "--set", "time.end=3",
                 "--overwrite"]) == 0
    assert json.loads((finished / "run.json").read_text())["status"] == "completed"
    assert 'end = 3' in (finished / "scenario.toml").read_text()


def test_other_files_in_a_results_directory_are_never_deleted(finished, capsys):
    (finished / "notes.txt").write_text("mine")
    before = tree(finished)
    assert main(["run", str(TERZAGHI), "--out", str(finished), *SHORT, "--overwrite"]) == 2
    err = capsys.readouterr().err
    assert "notes.txt" in err and "not poroframe's" in err
    assert tree(finished) == before


def test_a_live_run_is_never_replaced(finished, capsys):
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)", "poroframe"])
    try:
        info = json.loads((finished / "run.json").read_text())
        info.update(status="running", pid=live.pid, host=socket.gethostname())
        (finished / "run.json").write_text(json.dumps(info))
        before = tree(finished)
        assert main(["run", str(TERZAGHI), "--out", str(finished), *SHORT, "--overwrite"]) == 2
        assert f"pid {live.pid}" in capsys.readouterr().err
        assert tree(finished) == before
    finally:
        live.kill()
        live.wait()


@pytest.mark.parametrize("out", ["", "  "])
def test_an_empty_out_is_an_error(tmp_path, monkeypatch, capsys, out):
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(TERZAGHI), "--out", out, *SHORT]) == 2
    assert "--out" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_file_is_not_a_results_directory(tmp_path, capsys):
    out = tmp_path / "file"
    out.write_text("x")
    assert main(["run", str(TERZAGHI), "--out", str(out), *SHORT, "--overwrite"]) == 2
    assert "is a file" in capsys.readouterr().err
    assert out.read_text() == "x"


def test_an_empty_folder_is_used(tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    assert main(["run", str(TERZAGHI), "--out", str(out), *SHORT]) == 0
    assert (out / "run.json").exists()


def test_a_sweep_is_replaced_only_with_overwrite(tmp_path, capsys):
    scenario = tmp_path / "sweep.toml"
    scenario.write_text(TERZAGHI.read_text() + '\n[sweep]\n"phases.solid.E" = [5000.0, 6000.0]\n')
    out = tmp_path / "sweep"
    assert main(["run", str(scenario), "--out", str(out), *SHORT]) == 0
    before = tree(out)
    assert main(["run", str(scenario), "--out", str(out), *SHORT]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert tree(out) == before
    (out / "solid.E=5000.0" if (out / "solid.E=5000.0").is_dir() else next(p for p in out.iterdir() if p.is_dir())
     ).joinpath("mine.txt").write_text("mine")
    assert main(["run", str(scenario), "--out", str(out), *SHORT, "--overwrite"]) == 2
    assert "mine.txt" in capsys.readouterr().err
    next(out.rglob("mine.txt")).unlink()
    assert main(["run", str(scenario), "--out", str(out), *SHORT, "--overwrite"]) == 0
    assert json.loads((out / "sweep.json").read_text())["status"] == "completed"
