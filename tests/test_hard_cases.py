"""Hard cases (issue 6): short runs that must finish, or stop with a message naming the step,
the time and the field — never with NaN in the results.

The physical-bounds check of the Δt = 1e-3 s case is Terzaghi's maximum principle: after a
step load p0 on a drained column, 0 <= p_l <= p0 everywhere (the undrained response is p0 for
an incompressible mixture). Equal-order or Taylor–Hood poroelastic discretisations are known to
overshoot at tiny Δt (a boundary layer thinner than the mesh); the test records the overshoot
and bounds it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.helpers import SCENARIOS, read_probes

TERZAGHI = SCENARIOS / "terzaghi_column.toml"
BIPHASIC = SCENARIOS / "column_biphasic.toml"
PHALANX = SCENARIOS / "phalanx_set1_draft.toml"
ADAPTIVE = ["time.adaptive=true", 'time.predictor="linear"', "time.error_tolerance=1e-2"]
SHORT_PHALANX = ["geometry.size_probe=1.0e-3", "geometry.size_inlet=1.5e-3", "geometry.size_far=2.5e-3",
                 "output.every=0", "output.plot=false", "time.end=30.0", 'solver.preset="chord"',
                 "solver.max_iterations=40", *ADAPTIVE]


def run(path, out, sets=()):
    """Run a scenario file (its [sweep], if any, dropped) with ``--set`` overrides; return
    (run.json, probes) whether it completed or failed."""
    from poroframe.core import scenario as sc
    from poroframe.errors import SolveError
    from poroframe.core.plugin import load_registry
    from poroframe.run import run as run_scenario

    registry = load_registry()
    raw = sc.read_toml(path)
    raw.pop("sweep", None)
    raw, overridden = sc.apply_overrides(raw, list(sets))
    scenario = sc.parse(raw, str(path), registry, overridden)
    try:
        run_scenario(scenario, registry, out, quiet=True)
    except SolveError:
        pass
    info = json.loads((out / "run.json").read_text())
    return info, read_probes(out)


def finished_or_explained(info, probes):
    """Completed, or failed with a message that names the step, the time and a field; no NaN
    in any probe row written."""
    for name, values in probes.items():
        assert np.all(np.isfinite(values[~np.isnan(values)])), name
        assert not np.any(np.isnan(values[1:])) or name.endswith("_pct"), f"NaN in probe {name}"
    if info["status"] == "completed":
        return True
    assert info["status"] == "failed"
    message = info["message"]
    assert "step" in message and "t =" in message and "field" in message, message
    return False


def test_biphasic_column_with_viscous_cells(tmp_path):
    """μ_c = 50 Pa s: the cell phase barely moves; the ramp must still converge."""
    info, probes = run(BIPHASIC, tmp_path / "r", ["phases.cells.viscosity=50.0", "time.end=40.0",
                                                  "output.every=0", "output.plot=false"])
    assert finished_or_explained(info, probes)
    assert probes["p_l_bottom"][-1] > probes["p_l_bottom"][0] + 50.0   # the load is carried


def test_nearly_incompressible_solid(tmp_path):
    """ν = 0.49 in Terzaghi's column: no locking of the P2 displacement, the exact series holds."""
    from tests.verification import terzaghi

    info, probes = run(TERZAGHI, tmp_path / "r", ["phases.solid.nu=0.49", "output.every=0",
                                                  "output.plot=false"])
    assert finished_or_explained(info, probes)
    t = probes["time"]
    ramp = np.clip((t - 10.0) / 5.0, 0.0, 1.0)
    load = 200.0 * 0.5 * (1 - np.cos(np.pi * ramp))
    # exact in space, backward Euler in time: what is left is the spatial error (and locking)
    p, s = terzaghi.backward_euler(t, load, h=100e-6, E=5000.0, nu=0.49, mobility=1e-14)
    assert terzaghi.relative_l2(probes["p_bottom"], p) < 0.01
    assert terzaghi.relative_l2(-probes["u_top"], s) < 0.01


def step_load_sets(dt, end):
    return ['curves.load.interpolation="linear"', "curves.load.points=[[0.0, 0.0], [0.0, 200.0]]",
            f"time.dt={dt}", f"time.end={end}", "time.stabilisation=0.0", "output.every=0",
            "output.plot=false", 'probes.p_max.quantity="p_l"', 'probes.p_max.reduce="maximum"',
            'probes.p_min.quantity="p_l"', 'probes.p_min.reduce="minimum"']


def test_tiny_time_step_after_loading_pressure_bounds(tmp_path):
    """Δt = 1e-3 s right after a step load of 200 Pa. Taylor–Hood (P2/P1) overshoots the bound
    p_l <= 200 Pa when Δt is far below the diffusion time of one cell, h²/c ≈ 0.45 s here (the
    known non-physical oscillation of poroelastic discretisations); the overshoot stays bounded
    (no blow-up, no NaN) and vanishes as Δt reaches that time scale."""
    overshoots = []
    for dt in (1e-3, 1e-2, 1e-1):
        info, probes = run(TERZAGHI, tmp_path / f"dt{dt}", step_load_sets(dt, 20 * dt))
        assert finished_or_explained(info, probes)
        assert probes["p_max"][1] > 150.0        # the undrained response is there
        high, low = probes["p_max"][1:].max(), probes["p_min"][1:].min()
        overshoots.append(max(high - 200.0, -low, 0.0) / 200.0)
        print(f"dt = {dt:g} s after a step load: p_l in [{low:.3f}, {high:.3f}] Pa, "
              f"overshoot {100 * overshoots[-1]:.1f} % of the load")
    assert overshoots[0] < 1.0                   # bounded at Δt = 1e-3 s
    assert overshoots[0] > overshoots[1] > overshoots[2]
    assert overshoots[2] < 0.05


def test_tiny_time_step_with_pressure_stabilisation(tmp_path):
    """The same step load with ``phases.interstitial_fluid.stabilisation = 1`` (τ = h_K²/(6 K_dr),
    the Taylor–Hood value): 0 <= p_l <= 200 Pa to 1 % at every Δt, and the term is an O(h²)
    perturbation: at Δt = 1 s on the ramp of the scenario it stays within the 2 % of Terzaghi's
    series and its change of p_bottom falls ≈ 4× per mesh halving (cells of fixed aspect)."""
    from tests.verification import terzaghi

    stabilised = "phases.interstitial_fluid.stabilisation=1.0"
    for dt in (1e-3, 1e-2, 1e-1):
        info, probes = run(TERZAGHI, tmp_path / f"dt{dt}", step_load_sets(dt, 20 * dt) + [stabilised])
        assert finished_or_explained(info, probes)
        assert probes["p_max"][1] > 150.0        # the undrained response is still there
        high, low = probes["p_max"][1:].max(), probes["p_min"][1:].min()
        print(f"dt = {dt:g} s, stabilised: p_l in [{low:.3f}, {high:.3f}] Pa")
        assert high < 1.01 * 200.0 and low > -0.01 * 200.0
    changes = []
    for ny, nx in ((20, 2), (40, 4)):
        mesh = ["time.dt=1.0", f"geometry.cells_y={ny}", f"geometry.cells_x={nx}", "output.every=0",
                "output.plot=false"]
        _, plain = run(TERZAGHI, tmp_path / f"plain{ny}", mesh)
        info, probes = run(TERZAGHI, tmp_path / f"stab{ny}", mesh + [stabilised])
        assert info["status"] == "completed"
        t = probes["time"]
        p, s = terzaghi.half_cosine_ramp_exact(t, h=100e-6, E=5000.0, nu=0.2, mobility=1e-14, p0=200.0,
                                               t0=10.0, t1=15.0)
        assert terzaghi.relative_l2(probes["p_bottom"], p) < 0.02
        assert terzaghi.relative_l2(-probes["u_top"], s) < 0.02
        changes.append(terzaghi.relative_l2(probes["p_bottom"], plain["p_bottom"]))
    print("change of p_bottom by the stabilisation, 20x2 and 40x4 cells:", changes)
    assert 0.0 < changes[1] < changes[0] / 3.0


def test_long_time_step(tmp_path):
    """Δt = 20 s, a quarter of the consolidation time 4h²/(π²c) ≈ 73 s: coarse but stable, no
    undershoot, and equal to backward Euler on the exact spatial modes."""
    from tests.verification import terzaghi

    info, probes = run(TERZAGHI, tmp_path / "r", step_load_sets(20.0, 300.0))
    assert finished_or_explained(info, probes)
    t = probes["time"]
    p, _ = terzaghi.backward_euler(t, np.where(t > 0, 200.0, 0.0), h=100e-6, E=5000.0, nu=0.2,
                                   mobility=1e-14)
    assert terzaghi.relative_l2(probes["p_max"], p) < 0.02
    assert np.all(probes["p_min"][1:] > -1e-6 * 200.0)


@pytest.mark.parametrize("case, sets", [
    ("soft-phalanx-31.6kPa", ["phases.solid.E=5e4",
                              "curves.protocol.points=[[0.0, 0.0], [5.0, 0.0], [27.0, 31600.0]]"]),
    ("vessel-collapse", ["phases.vascular.exponent=6.0", "phases.vascular.compressibility=500.0"]),
])
def test_hard_phalanx(tmp_path, case, sets):
    """The indented phalanx under a hard load or with collapsing vessels, adaptive Δt: it must
    reach the end of the ramp (27 s), or stop with a clear message."""
    info, probes = run(PHALANX, tmp_path / case, SHORT_PHALANX + sets)
    completed = finished_or_explained(info, probes)
    print(case, info["status"], info["statistics"], info.get("message", ""))
    assert completed, info["message"]
    assert probes["ldf_pct"][-1] < 100.0          # loading squeezes the vessels
