"""The law plugin of docs/plugins.md, written out as its own distribution, registered, checked and run."""

import importlib.util
import re
import tomllib

import numpy as np
import pytest

from poroframe.core import scenario as sc
from poroframe.core.model import prepare
from poroframe.core.plugin import load_registry
from poroframe.core.schema import reference
from poroframe.run import run
from tests.helpers import ROOT, SCENARIOS, read_probes

DOCS = ROOT / "docs" / "plugins.md"
BLOCK = re.compile(r"```(?:toml|python)\n(# poroframe-exponential/(\S+)\n.*?)```", re.S)


def distribution(tmp_path):
    """The example's files under tmp_path; returns (pyproject, module) paths."""
    files = {}
    for text, name in BLOCK.findall(DOCS.read_text(encoding="utf-8")):
        path = tmp_path / "poroframe-exponential" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        files[name] = path
    assert set(files) == {"pyproject.toml", "poroframe_exponential.py"}, files
    return files["pyproject.toml"], files["poroframe_exponential.py"]


def load_module(path):
    spec = importlib.util.spec_from_file_location("poroframe_exponential", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def example(tmp_path):
    pyproject, module_path = distribution(tmp_path)
    lines = len(pyproject.read_text().splitlines()) + len(module_path.read_text().splitlines())
    assert lines < 40, f"the example has {lines} lines"
    entry = tomllib.loads(pyproject.read_text())["project"]["entry-points"]["poroframe"]
    assert entry == {"exponential": module_path.stem}
    return load_module(module_path)


def scenario_file(tmp_path, decay=800.0):
    """The column (mono-phasic, vascular) with the example law, to a little after the load ramp."""
    raw = sc.read_toml(SCENARIOS / "column_monophasic.toml")
    vascular = raw["phases"]["vascular"]
    del vascular["compressibility"]                   # the arctan law's parameter
    vascular.update(porosity_law="exponential", decay_pressure=decay)
    raw["time"]["end"] = 17.0
    raw["output"] = {"fields": [], "every": 0, "plot": False}
    path = tmp_path / "column_exponential.toml"
    path.write_text(sc.dumps(raw))
    return path


def test_the_documented_law_plugin_is_checked_and_runs(tmp_path, example):
    registry = load_registry(extra_plugins=[example])
    assert ("vascular.porosity_law", "exponential") in registry.laws
    text = reference(registry)
    assert "- `exponential`: ε_b0·exp(−(p_s − p_b)/K_e)" in text and "| `decay_pressure` | Pa |" in text

    path = scenario_file(tmp_path)
    model = prepare(sc.load(path, registry), registry)               # what `poroframe check` does
    assert [p.name for p in model.phases] == ["solid", "interstitial_fluid", "vascular"]
    info = run(sc.load(path, registry), registry, tmp_path / "out", quiet=True)
    assert info["status"] == "completed"
    probes = read_probes(tmp_path / "out")
    gap = probes["p_s_bottom"] - probes["p_b_bottom"]
    np.testing.assert_allclose(probes["eps_b_bottom"], 0.04 * np.exp(-gap / 800.0), rtol=1e-8)
    assert gap[-1] > 10.0                                             # the load closed the vessels a bit


def test_the_documented_law_is_validated_like_any_other(tmp_path, example):
    from poroframe.errors import ScenarioError

    registry = load_registry(extra_plugins=[example])
    with pytest.raises(ScenarioError, match=r"\[phases.vascular.decay_pressure\].*out of range"):
        sc.load(scenario_file(tmp_path, decay=-1.0), registry)
