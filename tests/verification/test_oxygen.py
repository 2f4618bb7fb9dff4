"""Verification of the oxygen phase against solutions written here.

On a column (height H, the solution depends on y only) with the solid held (u = 0 on every
edge, stiff), the IF at rest or in uniform Darcy flow, the vessels open (p_b = 0: ε_b = ε_b0):

- steady diffusion with zero-order consumption: the quadratic profile, observed L2 order 2;
- steady diffusion with linear exchange with the blood: the hyperbolic (cosh) profile, order 2;
- a well-mixed transient (no gradients): the backward-Euler recurrence of its ODE to rounding,
  and the ODE's exact solution with observed order 1 in Δt;
- the O2 mass balance per step (storage + advection = supply − consumption) to 1e-8 relative;
- ω non-negative under a consumption a thousand times the supply (hypoxic dead zone);
- advection at cell Péclet number 20: SUPG within 1 % of the exact boundary layer's range,
  Galerkin (stabilisation = "none") oscillating by more than 10 %.
"""

import json
import math

import numpy as np
import pytest
import ufl

from poroframe.core import scenario as sc
from poroframe.core.hookspecs import hookimpl
from poroframe.core.phase import Output, Phase, PhaseType
from poroframe.core.plugin import load_registry
from poroframe.run import run
from tests.helpers import read_probes

pytestmark = pytest.mark.verification

H, EPS, D0, DELTA, RHO = 1e-4, 0.3, 3e-9, 2.0, 1000.0
KAPPA = EPS * D0 * EPS ** DELTA          # ε_l·D_eff [m²/s]
OMEGA0 = 1e-5

SCENARIO = """
[metadata]
name = "o2"
[geometry]
kind = "column"
height = {H}
width = {width}
cells_x = 1
cells_y = {n}
[discretisation]
quadrature_degree = 6
[phases.solid]
E = 5e9
nu = 0.2
[phases.interstitial_fluid]
permeability = {k_l}
porosity = {eps}
[phases.vascular]
permeability = 1e-16
initial_porosity = 0.08
[phases.oxygen]
diffusivity = {D0}
tortuosity_exponent = {delta}
supply = {h_v}
consumption = {gamma}
cell_fraction = 0.1
blood_mass_fraction = {omega_b}
critical_mass_fraction = {crit}
initial_mass_fraction = {omega0}
stabilisation = "{stab}"
{boundary}
[time]
dt = {dt}
end = {end}
{time_extra}
[solver]
preset = "direct"
rtol = 1e-12
atol = 1e-30
[probes.err]
quantity = "err"
reduce = "integral"
[probes.o2_mean]
quantity = "omega"
[probes.o2_min]
quantity = "omega"
reduce = "minimum"
[probes.o2_max]
quantity = "omega"
reduce = "maximum"
[probes.storage]
quantity = "o2_storage"
reduce = "integral"
[probes.advection]
quantity = "o2_advection"
reduce = "integral"
[probes.supply]
quantity = "o2_supply"
reduce = "integral"
[probes.consumption]
quantity = "o2_consumption"
reduce = "integral"
[phases.exact]
[output]
fields = []
plot = false
"""
HELD = "\n".join(f'[boundary.{e}]\nu = 0.0' for e in ("left", "right"))


def boundary(omega_bottom=None, omega_top=None, p_bottom=0.0):
    lines = [HELD]
    for edge, omega, p in (("bottom", omega_bottom, p_bottom), ("top", omega_top, 0.0)):
        lines.append(f"[boundary.{edge}]\nu = 0.0\np_l = {p}\np_b = 0.0")
        if omega is not None:
            lines.append(f"omega = {omega}")
    return "\n".join(lines)


def exact_plugin(solution):
    """Test-only phase ``exact``: output ``err`` = (ω − solution(y))²."""
    def err(state):
        e = state.field("omega") - solution(state.measures.x[1])
        return e * e

    phase = Phase("exact", outputs=(Output("err", err, "-", "squared error"),))

    class Plugin:
        @hookimpl
        def poroframe_register_phases(self, register):
            register(PhaseType("exact", "exact solution (test only)", (), lambda p, l: phase))

    return Plugin()


def solve(tmp_path, name, solution=lambda y: 0 * y, **values):
    v = dict(H=H, width=H / 8, n=8, k_l=1e-14, eps=EPS, D0=D0, delta=DELTA, h_v=0.0, gamma=0.0,
             omega_b=0.0, crit=1e-9, omega0=OMEGA0, stab="supg", boundary=boundary(OMEGA0, OMEGA0),
             dt=1e4, end=4e4, time_extra="")
    v.update(values)
    path = tmp_path / f"{name}.toml"
    path.write_text(SCENARIO.format(**v))
    registry = load_registry([exact_plugin(solution)])
    info = run(sc.load(path, registry), registry, tmp_path / name, quiet=True)
    assert info["status"] == "completed"
    return read_probes(tmp_path / name)


def orders(errors):
    return [math.log2(errors[i] / errors[i + 1]) for i in range(len(errors) - 1)]


def convergence(tmp_path, name, solution, cells=(8, 16, 32, 64), **values):
    errors = []
    for n in cells:
        p = solve(tmp_path, f"{name}{n}", solution, n=n, **values)
        errors.append(math.sqrt(p["err"][-1] / (H * H / 8)) / OMEGA0)    # RMS error / ω0
    print(f"\n{name}: cells {list(cells)}, relative L2 errors {np.array(errors)}, orders {np.round(orders(errors), 3)}")
    return errors


def test_steady_diffusion_with_zero_order_consumption_is_quadratic(tmp_path):
    gamma = 3.24e-3
    c = gamma * 0.1 / RHO                              # γ_0·ε_c/ρ_l [1/s], ε_c = 0.1
    drop = c * H * H / (8 * KAPPA)
    assert 0.3 < drop / OMEGA0 < 0.7                   # a real profile, above ω_crit everywhere
    errors = convergence(tmp_path, "quadratic", lambda y: OMEGA0 - c / (2 * KAPPA) * y * (H - y), gamma=gamma)
    assert min(orders(errors)) > 1.9 and errors[-1] < 1e-4


def test_steady_diffusion_with_linear_exchange_is_hyperbolic(tmp_path):
    lam = 5e4                                          # 1/m: λH = 5
    h_v = RHO * KAPPA * lam ** 2 / 0.08
    omega_b = 2 * OMEGA0
    profile = lambda y: omega_b + (OMEGA0 - omega_b) * ufl.cosh(lam * (y - H / 2)) / math.cosh(lam * H / 2)
    errors = convergence(tmp_path, "cosh", profile, h_v=h_v, omega_b=omega_b)
    assert min(orders(errors)) > 1.9 and errors[-1] < 1e-3


def test_well_mixed_transient_follows_its_ode(tmp_path):
    h_v, gamma, omega_b = 500.0, 7.2e-4, 4.2e-6
    k = h_v * 0.08 / (RHO * EPS)                       # 1/s
    omega_inf = omega_b - gamma * 0.1 / (h_v * 0.08)
    assert omega_inf > 1e-8                            # above ω_crit throughout: a linear ODE
    errors = []
    for dt in (1.0, 0.5, 0.25):
        p = solve(tmp_path, f"mixed{dt}", n=2, h_v=h_v, gamma=gamma, omega_b=omega_b, omega0=OMEGA0 / 5,
                  crit=1e-8, boundary=boundary(p_bottom=0.0), dt=dt, end=20.0)
        recurrence = [OMEGA0 / 5]
        for _ in p["time"][1:]:
            recurrence.append((recurrence[-1] + k * dt * omega_inf) / (1 + k * dt))
        np.testing.assert_allclose(p["o2_mean"], recurrence, rtol=1e-10)
        np.testing.assert_allclose(p["o2_min"], p["o2_max"], rtol=1e-10)      # no gradients appear
        exact = omega_inf + (OMEGA0 / 5 - omega_inf) * np.exp(-k * p["time"])
        errors.append(np.max(np.abs(p["o2_mean"] - exact)))
    print(f"\nwell mixed: max errors {errors}, orders {np.round(orders(errors), 3)}")
    assert min(orders(errors)) > 0.9


def test_mass_balance_closes_every_step(tmp_path):
    # IF flowing up (p_l = 2 kPa at the bottom), supply and consumption below and above ω_crit
    p = solve(tmp_path, "balance", n=16, k_l=1e-12, h_v=20.0, gamma=2e-3, omega_b=4.2e-6,
              omega0=4.2e-6, crit=1e-6, boundary=boundary(p_bottom=2000.0), dt=0.5, end=10.0)
    terms = np.array([p["storage"], p["advection"], -p["supply"], p["consumption"]])[:, 1:]
    scale = np.max(np.abs(terms), axis=0)
    assert np.all(np.max(np.abs(terms), axis=1) > 1e-2 * scale.max())   # every term is at work
    assert np.min(p["o2_min"]) < 1e-6 < np.max(p["o2_max"])          # the switch too
    closure = np.abs(terms.sum(axis=0)) / scale
    print(f"\nmass balance: largest relative closure error per step {closure.max():.2e}")
    assert closure.max() < 1e-8


def test_omega_stays_non_negative_when_consumption_exceeds_supply(tmp_path):
    """A dead zone: without the switch the profile would reach −500·ω0. Newton cycles between
    the two branches of the switch when one step's consumption γ_0 ε_c Δt/(ρ_l ε_l) exceeds
    ω_crit many times over (here 36 times at Δt = 10 s): the adaptive stepper's cut-backs find
    the steps it can take."""
    gamma = 3.24e-3 * 1000
    p = solve(tmp_path, "dead", n=32, gamma=gamma, crit=OMEGA0 / 10, dt=10.0, end=200.0,
              time_extra="adaptive = true\ndt_min = 1e-3")
    info = json.loads((tmp_path / "dead" / "run.json").read_text())
    print(f"\ndead zone: smallest ω/ω0 {np.min(p['o2_min']) / OMEGA0:.3e}; "
          f"{info['statistics']['steps']} steps, {info['statistics']['rejected_steps']} rejected")
    assert np.min(p["o2_min"]) >= -1e-12 * OMEGA0
    assert p["o2_min"][-1] < 1e-3 * OMEGA0              # and the dead zone is there


@pytest.mark.parametrize("stab,bound", [("supg", 0.01), ("none", None)])
def test_advection_dominated_boundary_layer(tmp_path, stab, bound):
    n, pe = 16, 20.0                                    # cell Péclet |a| h / (2 D_eff)
    D = D0 * EPS ** DELTA
    a = pe * 2 * D / (H / n)                            # m/s, the O2 velocity q_l/ε_l
    k_l = a * EPS * H / 100.0                           # m²/(Pa s): q_l = k_l·100 Pa / H
    layer = lambda y: OMEGA0 * (1 - ufl.exp(-a * (H - y) / D)) / (1 - math.exp(-a * H / D))
    p = solve(tmp_path, f"layer_{stab}", layer, n=n, k_l=k_l, stab=stab,
              boundary=boundary(OMEGA0, 0.0, p_bottom=100.0))
    over, under = p["o2_max"][-1] / OMEGA0 - 1, -p["o2_min"][-1] / OMEGA0
    print(f"\nPéclet {pe:g}, {stab}: overshoot {over:.3e}, undershoot {under:.3e} (of ω0)")
    if bound is None:
        assert max(over, under) > 0.1                   # Galerkin oscillates: the test can fail
    else:
        assert over < bound and under < bound
