"""Observed temporal order of the time schemes (poroframe.run.schemes): BDF2 ≈ 2, backward
Euler ≈ 1, on Terzaghi's column (linear, known solution) and on the nonlinear two-compartment
column (arctan vascular porosity, power-law permeability: the check that BDF2 combines the
quantities of two time levels, not the fields), on a fixed and on an updated mesh.

The temporal error is isolated from the spatial one by comparing runs on the same mesh: with
Δt_k = Δt_0/2^k, d_k = ‖X_{Δt_k} − X_{Δt_{k+1}}‖ ≈ C·Δt_k^p·(1 − 2^−p), so
log2(d_k/d_{k+1}) → p (five step sizes, four differences, three orders). X is a probe at
the times 20, 22.5, ..., 40 s, after the load ramp of 10-15 s (the half-cosine ramp's second
derivative jumps at 10 and 15 s, which delays the asymptotic regime at the coarsest Δt).
"""

import numpy as np
import pytest

from tests.helpers import SCENARIOS, run_inprocess
from tests.verification import terzaghi

pytestmark = pytest.mark.verification

DTS = [2.5, 1.25, 0.625, 0.3125, 0.15625]     # s; every one lands on 10 and 15 s
SAMPLES = np.arange(20.0, 40.01, 2.5)          # s
COMMON = ["time.end=40", "geometry.cells_y=10", "output.every=0", "output.plot=false", "output.fields=[]"]


def runs(tmp_path, scenario, scheme, extra=()):
    out = []
    for dt in DTS:
        _, probes = run_inprocess(SCENARIOS / scenario, tmp_path / f"{scheme}-{dt}",
                                  [*COMMON, f"time.dt={dt}", f'time.scheme="{scheme}"', *extra])
        idx = [int(np.argmin(np.abs(probes["time"] - t))) for t in SAMPLES]
        np.testing.assert_allclose(probes["time"][idx], SAMPLES, atol=1e-9)
        out.append({name: values[idx] for name, values in probes.items()})
    return out


def orders(series, name):
    d = [np.linalg.norm(a[name] - b[name]) for a, b in zip(series, series[1:])]
    o = [np.log2(d[i] / d[i + 1]) for i in range(len(d) - 1)]
    print(f"\n{name}: differences {np.array(d)}, observed orders {np.round(o, 3)}")
    return o


@pytest.fixture(scope="module")
def terzaghi_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("terzaghi_order")
    return {scheme: runs(tmp, "terzaghi_column.toml", scheme) for scheme in ("bdf2", "backward_euler")}


@pytest.mark.parametrize("name", ["p_bottom", "u_top"])
def test_bdf2_is_second_order_on_terzaghi(terzaghi_runs, name):
    o = orders(terzaghi_runs["bdf2"], name)
    assert all(1.6 < x < 2.4 for x in o) and 1.8 < o[-1] < 2.2


@pytest.mark.parametrize("name", ["p_bottom", "u_top"])
def test_backward_euler_is_first_order_on_terzaghi(terzaghi_runs, name):
    o = orders(terzaghi_runs["backward_euler"], name)
    assert all(0.85 < x < 1.15 for x in o)


def test_bdf2_converges_to_terzaghis_solution(terzaghi_runs):
    """The finest BDF2 run against the exact series: only the spatial error of 10 cells is left;
    and BDF2 at Δt = 0.625 s (64 steps) is closer to it in time than backward Euler at
    0.156 s (256 steps)."""
    column = dict(h=100e-6, E=5000.0, nu=0.2, mobility=1e-14)
    exact, _ = terzaghi.half_cosine_ramp_exact(SAMPLES, p0=200.0, t0=10.0, t1=15.0, **column)
    bdf2, be = terzaghi_runs["bdf2"], terzaghi_runs["backward_euler"]
    assert terzaghi.relative_l2(bdf2[-1]["p_bottom"], exact) < 0.01
    in_time = lambda run: terzaghi.relative_l2(run["p_bottom"], bdf2[-1]["p_bottom"])
    print(f"\ntemporal error: BDF2 dt = 0.625 s {in_time(bdf2[2]):.2e}, BE dt = 0.156 s {in_time(be[-1]):.2e}")
    assert in_time(bdf2[2]) < in_time(be[-1])


@pytest.mark.parametrize("motion", ["fixed", "updated"])
def test_bdf2_is_second_order_with_nonlinear_quantities(tmp_path, motion):
    """Vascular porosity and permeability nonlinear in the pressures; on a fixed mesh and on the
    updated one (solved on the mesh extrapolated to t_{n+1}; with the mesh of t_n, BDF2 is first
    order in the geometry)."""
    series = runs(tmp_path, "column_monophasic.toml", "bdf2", [f'geometry.motion="{motion}"'])
    for name in ("p_b_bottom", "eps_b_bottom", "p_l_bottom", "u_top"):
        o = orders(series, name)
        assert all(1.3 < x < 2.4 for x in o) and 1.75 < o[-1] < 2.3, name
