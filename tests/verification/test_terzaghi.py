"""Verification of solid + interstitial_fluid against Terzaghi's consolidation (issue 3).

Uses scenarios/terzaghi_column.toml (half-cosine ramp to 200 Pa over 10-15 s) and variants set
with ``--set``. The reference solutions are in terzaghi.py, written independently of the solver.
"""

import numpy as np
import pytest

from tests.helpers import SCENARIOS, run_inprocess
from tests.verification import terzaghi

pytestmark = pytest.mark.verification

SCENARIO = SCENARIOS / "terzaghi_column.toml"
COLUMN = dict(h=100e-6, E=5000.0, nu=0.2, mobility=1e-14)
P0 = 200.0


def exact(t):
    return terzaghi.half_cosine_ramp_exact(t, p0=P0, t0=10.0, t1=15.0, **COLUMN)


def load(t):
    return P0 * 0.5 * (1 - np.cos(np.pi * np.clip((np.asarray(t) - 10.0) / 5.0, 0.0, 1.0)))


def errors(probes, reference):
    p_ref, s_ref = reference
    return (terzaghi.relative_l2(probes["p_bottom"], p_ref),
            terzaghi.relative_l2(-probes["u_top"], s_ref))


def orders(hs, errs):
    return [np.log(errs[i] / errs[i + 1]) / np.log(hs[i] / hs[i + 1]) for i in range(len(errs) - 1)]


def test_default_mesh_and_step_within_two_percent(tmp_path):
    info, probes = run_inprocess(SCENARIO, tmp_path / "run")
    assert info["status"] == "completed"
    e_p, e_u = errors(probes, exact(probes["time"]))
    print(f"\nTerzaghi, default mesh and Δt: relative L2-in-time error p_bottom {e_p:.3e}, u_top {e_u:.3e}")
    assert e_p < 0.02 and e_u < 0.02


def test_time_refinement_first_order(tmp_path):
    """Fine mesh, Δt halved: error against the exact solution falls at order ≈ 1 (backward Euler)."""
    dts, ep, eu = [2.0, 1.0, 0.5, 0.25], [], []
    for dt in dts:
        _, probes = run_inprocess(SCENARIO, tmp_path / f"dt{dt}", [f"time.dt={dt}", "geometry.cells_y=40",
                                                                   "output.every=0", "output.plot=false"])
        e_p, e_u = errors(probes, exact(probes["time"]))
        ep.append(e_p)
        eu.append(e_u)
    op, ou = orders(dts, ep), orders(dts, eu)
    print("\nΔt [s]   err p_bottom   err u_top")
    for dt, a, b in zip(dts, ep, eu):
        print(f"{dt:5.2f}   {a:.3e}      {b:.3e}")
    print("observed orders in time: p", np.round(op, 2), " u", np.round(ou, 2))
    assert all(0.8 < o < 1.3 for o in op + ou)


def test_space_refinement(tmp_path):
    """Δt fixed, mesh refined: error against the time-discrete exact solution (same Δt, exact in
    space) falls at order ≈ 2 or better (P2 displacement, P1 pressure)."""
    cells, ep, eu = [4, 8, 16, 32], [], []
    for n in cells:
        _, probes = run_inprocess(SCENARIO, tmp_path / f"n{n}", [f"geometry.cells_y={n}", "geometry.cells_x=1",
                                                                 "output.every=0", "output.plot=false"])
        t = probes["time"]
        e_p, e_u = errors(probes, terzaghi.backward_euler(t, load(t), **COLUMN))
        ep.append(e_p)
        eu.append(e_u)
    hs = [1.0 / n for n in cells]
    op, ou = orders(hs, ep), orders(hs, eu)
    print("\ncells_y   err p_bottom   err u_top")
    for n, a, b in zip(cells, ep, eu):
        print(f"{n:7d}   {a:.3e}      {b:.3e}")
    print("observed orders in space: p", np.round(op, 2), " u", np.round(ou, 2))
    assert all(b < a for a, b in zip(ep, ep[1:])) and all(b < a for a, b in zip(eu, eu[1:]))
    assert min(op[-2:]) > 1.7 and min(ou[-2:]) > 1.7


def test_undrained_response_to_a_step_load(tmp_path):
    """Right after a step load the fluid carries it: p ≈ load at the bottom, hardly any settlement."""
    sets = ['curves.load.interpolation="step"', "curves.load.points=[[0.0, 0.0], [10.0, 200.0]]",
            "time.end=12.0", "time.dt=0.05", "output.every=0", "output.plot=false"]
    _, probes = run_inprocess(SCENARIO, tmp_path / "step", sets)
    i = int(np.argmin(np.abs(probes["time"] - 10.0)))
    assert probes["p_bottom"][i - 1] == 0.0
    assert probes["p_bottom"][i] == pytest.approx(P0, rel=1e-3)
    drained = P0 * COLUMN["h"] / terzaghi.oedometric_modulus(COLUMN["E"], COLUMN["nu"])
    assert abs(probes["u_top"][i]) < 0.05 * drained


def test_drained_final_settlement(tmp_path):
    """Long after the load the pressure has drained and the settlement is load·h/M."""
    sets = ["time.end=4000.0", "time.dt=20.0", "output.every=0", "output.plot=false"]
    _, probes = run_inprocess(SCENARIO, tmp_path / "long", sets)
    M = terzaghi.oedometric_modulus(COLUMN["E"], COLUMN["nu"])
    assert probes["u_top"][-1] == pytest.approx(-P0 * COLUMN["h"] / M, rel=2e-3)
    assert abs(probes["p_bottom"][-1]) < 1e-3 * P0
