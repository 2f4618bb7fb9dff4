"""Every literate example in examples/ runs, in its shortened form (POROFRAME_EXAMPLE_QUICK=1)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.helpers import ROOT

EXAMPLES = sorted((ROOT / "examples").glob("*.py"))


def test_there_are_examples():
    assert len(EXAMPLES) >= 1


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.stem)
def test_example_runs(script, tmp_path):
    text = script.read_text()
    assert text.startswith("# ---\n# jupyter:") and "format_name: percent" in text, \
        f"{script.name} is not in jupytext percent format"
    env = dict(os.environ, POROFRAME_EXAMPLE_QUICK="1", POROFRAME_EXAMPLE_OUT=str(tmp_path), MPLBACKEND="Agg")
    p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, f"{script.name} failed:\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
