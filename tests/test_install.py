"""`pip install .` into an environment that already has DOLFINx 0.9 (here: a fresh venv over the
FEniCSx root's system packages), outside the repository: the installed copy runs."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.helpers import ROOT, SCENARIOS


@pytest.mark.timeout(600)
def test_pip_install_into_an_environment_with_dolfinx(tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    python = venv / "bin" / "python"
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}
    env["PATH"] = f"{venv / 'bin'}:{env.get('PATH', '')}"
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                    "--no-index", "--disable-pip-version-check", str(ROOT),
                    str(ROOT / "plugins" / "poroframe-builtins")],
                   check=True, env=env, cwd=tmp_path, capture_output=True)
    where = subprocess.run([str(python), "-c", "import poroframe, poroframe_builtins; "
                            "print(poroframe.__file__); print(poroframe_builtins.__file__)"],
                           check=True, env=env, cwd=tmp_path, capture_output=True, text=True).stdout.split()
    assert all(str(venv) in w and str(ROOT) not in w for w in where), where
    check = subprocess.run([str(venv / "bin" / "poroframe"), "check", str(SCENARIOS / "terzaghi_column.toml")],
                           env=env, cwd=tmp_path, capture_output=True, text=True)
    assert check.returncode == 0, check.stderr
    assert "ok — phases solid, interstitial_fluid" in check.stdout
