"""The example plugin: found through its entry point, selectable from a scenario, and correct."""

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from poroframe.cli import main
from poroframe.core.plugin import load_registry

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = ROOT / "scenarios" / "terzaghi_column.toml"
E, NU, H = 5000.0, 0.2, 100e-6


def run(tmp_path, name, law, load, end=145.0, dt=0.5):
    out = tmp_path / name
    sets = [f'phases.solid.stress_law="{law}"', f"curves.load.points=[[0.0, 0.0], [10.0, 0.0], [15.0, {load}]]",
            f"time.end={end}", f"time.dt={dt}", "output.every=0", "output.plot=false"]
    assert main(["run", str(SCENARIO), "--out", str(out), "--quiet", *[a for s in sets for a in ("--set", s)]]) == 0
    data = np.loadtxt(out / "probes.csv", delimiter=",", skiprows=1)
    return json.loads((out / "run.json").read_text()), data


def test_registered_through_its_entry_point():
    registry = load_registry()
    assert ("solid.stress", "neo_hookean") in registry.laws
    assert registry.provider[("law", "solid.stress.neo_hookean")] == "neohookean"


def test_small_loads_match_linear_elasticity(tmp_path):
    _, lin = run(tmp_path, "lin", "linear_elastic", 0.2)
    info, nh = run(tmp_path, "nh", "neo_hookean", 0.2)
    assert info["plugins"]["neohookean"].startswith("poroframe-neohookean")
    np.testing.assert_allclose(nh[:, 2], lin[:, 2], rtol=1e-3, atol=1e-3 * abs(lin[:, 2]).max())


def test_drained_settlement_matches_the_exact_neo_hookean_stretch(tmp_path):
    """Confined compression, drained: μ(λ − 1/λ) + Λ ln(λ)/λ = −p0 for the stretch λ = 1 + u_top/h."""
    p0 = 1000.0
    _, nh = run(tmp_path, "big", "neo_hookean", p0, end=6000.0, dt=50.0)
    mu, lam = E / (2 * (1 + NU)), E * NU / ((1 + NU) * (1 - 2 * NU))
    stretch = brentq(lambda s: mu * (s - 1 / s) + lam * np.log(s) / s + p0, 0.3, 1.0)
    assert 1 + nh[-1, 2] / H == pytest.approx(stretch, rel=1e-3)
    linear = 1 - p0 / (lam + 2 * mu)
    assert abs(stretch - linear) > 0.01  # the test can tell the laws apart
