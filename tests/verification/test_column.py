"""Verification of the two-compartment column (issue 4): initial state, mixture volume balance,
the mono-phasic limit of the biphasic interstitium, two time scales, vessel collapse."""

from pathlib import Path

import numpy as np
import pytest

from poroframe.cli import main
from tests.helpers import SCENARIOS, read_probes, run_inprocess

pytestmark = pytest.mark.verification
MONO = SCENARIOS / "column_monophasic.toml"
QUIET = ["output.every=0", "output.plot=false"]


@pytest.fixture(scope="module")
def biphasic(tmp_path_factory) -> Path:
    """column_biphasic.toml without its [sweep] (μ_c = 20 Pa s)."""
    text = (SCENARIOS / "column_biphasic.toml").read_text()
    path = tmp_path_factory.mktemp("bi") / "column_biphasic_single.toml"
    path.write_text(text[: text.index("\n[sweep]")])
    return path


def test_initial_state_is_exact(biphasic, tmp_path):
    _, p = run_inprocess(biphasic, tmp_path / "r", QUIET + ["time.end=2.0"])
    a, s0 = 600.0, 1.0 / 6.0
    plc0 = a * np.tan(np.pi / 2 * (1 - s0))
    assert plc0 == pytest.approx(2239.0, abs=0.5)
    assert p["p_l_bottom"][0] == pytest.approx(s0 * plc0, rel=1e-12)           # ≈ 373 Pa
    assert p["p_c_bottom"][0] == pytest.approx(s0 * plc0 - plc0, rel=1e-12)
    assert abs(p["p_s_bottom"][0]) < 1e-10 * p["p_l_bottom"][0]                # p_s0 = 0
    assert p["eps_b_bottom"][0] == pytest.approx(0.04, rel=1e-12)
    assert p["eps_l_bottom"][0] == pytest.approx(0.5, rel=1e-12)
    # at rest the initial state is an equilibrium: nothing moves before the load
    for name in ("p_l_bottom", "p_c_bottom", "p_b_bottom", "u_top"):
        assert np.allclose(p[name], p[name][0], rtol=1e-9, atol=1e-9 * max(1.0, abs(p[name][0]))), name


FLUX_PROBES = """
[probes.out_l]
quantity = "q_l"
region = "top"
reduce = "normal_flux"
[probes.out_b]
quantity = "q_b"
region = "top"
reduce = "normal_flux"
"""


@pytest.mark.parametrize("case", ["mono", "bi"])
def test_mixture_volume_balance(case, biphasic, tmp_path):
    """Incompressible constituents: the column's volume change, width·u_top, equals minus the
    time integral of the fluids' outflow through the drained top, ∫ (q_l + q_c + q_b)·n.
    The outflow is the Darcy flux of the P1 pressures at the boundary, first-order accurate: the
    balance closes to 3 % on the default mesh and the gap halves with the mesh size."""
    text = (MONO if case == "mono" else biphasic).read_text() + FLUX_PROBES
    if case == "bi":
        text += '[probes.out_c]\nquantity = "q_c"\nregion = "top"\nreduce = "normal_flux"\n'
    rows = []
    for cells in (20, 40):
        path = tmp_path / f"{case}.toml"
        path.write_text(text)
        _, p = run_inprocess(path, tmp_path / f"{case}{cells}", QUIET + ['geometry.motion="fixed"',
                                                                          f"geometry.cells_y={cells}"])
        outflow = p["out_l"] + p["out_b"] + p.get("out_c", 0.0)
        dt = np.diff(p["time"])
        lost = np.concatenate([[0.0], np.cumsum(dt * outflow[1:])])     # backward Euler: end of step
        volume = 20e-6 * (p["u_top"] - p["u_top"][0])
        error = np.abs(volume + lost).max() / np.abs(volume).max()
        rows.append(error)
        print(f"\n{case}: cells_y {cells}: max |Δvolume + outflow| / max|Δvolume| = {error:.2e}")
    assert rows[0] < 0.03 and rows[0] / rows[1] > 1.8


def test_biphasic_tends_to_monophasic_as_the_cell_fraction_vanishes(biphasic, tmp_path):
    """Limit S_c0 → 0 (cells vanish from the pores), same ε0 = 0.6: p_s, u, p_b and ε_b of the
    biphasic model tend to the mono-phasic ones, linearly in S_c0."""
    _, mono = run_inprocess(MONO, tmp_path / "mono", QUIET + ["phases.interstitial_fluid.porosity=0.6"])
    diffs = []
    for s0 in (1e-2, 1e-3, 1e-4):
        _, bi = run_inprocess(biphasic, tmp_path / f"bi{s0}", QUIET + [f"phases.cells.initial_saturation={s0}"])
        d = max(np.linalg.norm(bi[k] - mono[k]) / np.linalg.norm(mono[k])
                for k in ("p_s_bottom", "u_top", "p_b_bottom", "eps_b_bottom"))
        diffs.append(d)
        print(f"\nS_c0 = {s0:g}: max relative difference to mono-phasic = {d:.2e}")
    assert diffs[-1] < 1e-4
    assert all(0.8 < np.log10(a / b) < 1.2 for a, b in zip(diffs, diffs[1:]))   # first order in S_c0


def test_two_time_scales(biphasic, tmp_path):
    """The cell pressure relaxes on a time scale set by μ_c: much slower for μ_c = 20 than 1."""
    def relaxed_fraction(mu):
        _, p = run_inprocess(biphasic, tmp_path / f"mu{mu}", QUIET + [f"phases.cells.viscosity={mu}"])
        pc = p["p_c_bottom"]
        i15 = int(np.argmin(np.abs(p["time"] - 15.0)))
        return (pc[i15] - pc[-1]) / (pc[i15] - pc[0])       # share of the jump undone by t = 145 s
    fast, slow = relaxed_fraction(1.0), relaxed_fraction(20.0)
    print(f"\np_c relaxed by 145 s: μ_c = 1: {fast:.2f}, μ_c = 20: {slow:.2f}")
    assert fast > 0.9 and slow < 0.5


@pytest.mark.parametrize("law", ["arctan", "linear"])
def test_vessel_collapse_never_gives_nan(law, tmp_path, capsys):
    """High load, small K, α = 6: the run finishes with ε_b > 0 everywhere, or stops with a clear
    message; never NaN."""
    text = MONO.read_text() + '\n[probes.eps_b_min]\nquantity = "eps_b"\nregion = "domain"\nreduce = "minimum"\n'
    path = tmp_path / "collapse.toml"
    path.write_text(text)
    sets = [f'phases.vascular.porosity_law="{law}"', "phases.vascular.compressibility=100.0",
            "phases.vascular.exponent=6.0", "curves.load.points=[[0.0, 0.0], [10.0, 0.0], [15.0, 5000.0]]",
            "time.end=60.0", "solver.max_iterations=30", 'solver.line_search="bt"'] + QUIET
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--quiet", *[a for s in sets for a in ("--set", s)]])
    probes = read_probes(out)
    assert all(np.all(np.isfinite(v)) for v in probes.values())
    if law == "arctan":  # smooth: must get through (the linear law's floor is a kink)
        assert code == 0
    if code == 0:
        print(f"\n{law}: completed; min ε_b = {probes['eps_b_min'].min():.3e}")
        assert probes["eps_b_min"].min() > 0
        assert probes["eps_b_min"].min() < 0.2 * 0.04    # the vessels did collapse
    else:
        err = capsys.readouterr().err
        assert code == 1 and "step" in err and "t = " in err
