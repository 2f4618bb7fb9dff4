"""Volume and O2 balances computed from the fields alone — stored amounts, boundary fluxes from
the gradients (facet integrals), sources — not from the residual.

A test-only phase ``balance`` outputs what MODEL.md's strong form balances, each written here
from the fields with MODEL.md's laws (not the phases' quantities): its domain integrals and
normal fluxes are probed, and d/dt of the stored amounts is the difference of two probe rows.

Column (solid + IF + vascular, fixed geometry), loaded on the drained top; per step n → n+1::

    mixture  d/dt ∫ ∇·u                        = −∮ (q_l + q_b)·n
    IF       d/dt ∫ ε   + ∫ ε_n ∇·Δu/Δt        = −∮ q_l·n          (ε^l = ε, mono-phasic)
    blood    d/dt ∫ ε_b + ∫ ε_b ∇·Δu/Δt        = −∮ q_b·n

(the IF line is the mixture's minus the blood's with ε + ε_b + ε_s = 1 and ∂_t ε_s = −ε_s ∂_t∇·u).
The fluxes are post-processed from P1 gradients on the boundary cells: O(h) accurate, and the
blood's storage Δε_b differs from the scheme's C_ep·Δ(p_s − p_b) by O(Δt·Δ(p_s − p_b)). So the
imbalance over the run, relative to the boundary flux integrated over the run, is a
discretisation error: it must shrink by a factor ~2 each time h and Δt are halved together
(first order; three levels), and stay under a bound set from the finest level.

O2 (column, solid held, IF at rest, vessels open: ε, ε_b constant), diffusion from the bottom
(ω fixed there), supply and consumption::

    d/dt ∫ ε ω = −∮ (−ε D_eff ∇ω)·n + ∫ (h_v ε_b (ω_b − ω) − γ_0 ε_c f(ω))/ρ_l

(the phase's storage, supply and consumption are mass-lumped, the post-processed ones are not:
an O(h²) difference; the flux is O(h)).
"""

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

K_L, K_B0, MU_B, EPS_B0, K, ALPHA = 1e-14, 4e-16, 4e-3, 0.04, 1000 * 2 / math.pi, 3.0
D0, DELTA, EPS, H_V, OMEGA_B, GAMMA, EPS_C, RHO, CRIT = 3e-9, 2.0, 0.3, 341.0, 4.2e-6, 7.2e-3, 0.1, 1000.0, 4.45e-7


# finest-level imbalance bounds: measured 3.5e-2, 1.18e-1, 2.9e-2, 1.77e-1 (~1.4x margin); the
# constants are large because the drained top (a pressure boundary layer) and the O2 front at the
# fixed bottom are where the P1 boundary gradients are least accurate; the orders are what matters
LIMIT = {"mixture": 0.05, "IF": 0.16, "blood": 0.04, "O2": 0.25}
LEAST_RATIO = {"mixture": 1.6, "IF": 1.6, "blood": 1.25}   # blood pre-asymptotic: 1.34, 1.64


def eps_b(s):
    return EPS_B0 * (1 - 2 / math.pi * ufl.atan((s.field("p_l") - s.field("p_b")) / K))


def q_b(s):
    return -K_B0 / MU_B * (eps_b(s) / EPS_B0) ** ALPHA * ufl.grad(s.field("p_b"))


def strain_rate(s):
    return (ufl.div(s.field("u")) - ufl.div(s.previous.field("u"))) / s.measures.dt


def o2_source(s):
    w = s.field("omega")
    switch = ufl.conditional(ufl.ge(w, CRIT), 1.0, 0.5 * (1 - ufl.cos(math.pi * w / CRIT)))
    return (H_V * EPS_B0 * (OMEGA_B - w) - GAMMA * EPS_C * switch) / RHO


OUTPUTS = {
    "volume": (lambda s: ufl.div(s.field("u")), False),
    "eps_b_own": (eps_b, False),
    "blood_conv": (lambda s: eps_b(s) * strain_rate(s), True),
    "if_conv": (lambda s: s.field("eps") * strain_rate(s), True),      # ε_n (updated after the step)
    "q_b_own": (q_b, False),
    "q_l_own": (lambda s: -K_L * ufl.grad(s.field("p_l")), False),
    "o2_stored": (lambda s: EPS * s.field("omega"), False),
    "o2_flux": (lambda s: -EPS * D0 * EPS ** DELTA * ufl.grad(s.field("omega")), False),
    "o2_source": (o2_source, False),
}


def balance_plugin(names):
    outputs = tuple(Output(n, OUTPUTS[n][0], "", "balance term (test only)", rate=OUTPUTS[n][1]) for n in names)
    phase = Phase("balance", outputs=outputs)

    class Plugin:
        @hookimpl
        def poroframe_register_phases(self, register):
            register(PhaseType("balance", "balance terms from the fields (test only)", (), lambda p, l: phase))

    return Plugin()


def probes(items):
    return "".join(f'[probes.{n}]\nquantity = "{q}"\nregion = "{r}"\nreduce = "{red}"\n' for n, q, r, red in items)


COLUMN = """[metadata]
name = "balance"
[geometry]
kind = "column"
height = 100e-6
width = 20e-6
cells_y = {n}
cells_x = {nx}
[phases.solid]
E = 5000.0
nu = 0.2
[phases.interstitial_fluid]
permeability = {k_l}
porosity = 0.5
[phases.vascular]
permeability = {k_b}
viscosity = {mu_b}
initial_porosity = {eps_b0}
compressibility = {K}
exponent = {alpha}
[phases.balance]
[curves.load]
interpolation = "half_cosine"
points = [[0.0, 0.0], [4.0, 200.0]]
[boundary.bottom]
u_y = 0.0
[boundary.left]
u_x = 0.0
[boundary.right]
u_x = 0.0
[boundary.top]
pressure = "load"
p_l = 0.0
p_b = 0.0
[time]
dt = {dt}
end = 4.0
[solver]
preset = "direct"
rtol = 1e-12
atol = 1e-30
{probes}[output]
fields = []
plot = false
"""
COLUMN_PROBES = [("V", "volume", "domain", "integral"), ("E", "eps", "domain", "integral"),
                 ("B", "eps_b_own", "domain", "integral"), ("CB", "blood_conv", "domain", "integral"),
                 ("CL", "if_conv", "domain", "integral"), ("FB", "q_b_own", "top", "normal_flux"),
                 ("FL", "q_l_own", "top", "normal_flux")]


def column_imbalances(tmp_path, n, dt):
    path = tmp_path / f"col{n}.toml"
    path.write_text(COLUMN.format(n=n, nx=max(1, n // 5), dt=dt, k_l=K_L, k_b=K_B0, mu_b=MU_B, eps_b0=EPS_B0, K=K,
                                  alpha=ALPHA, probes=probes(COLUMN_PROBES)))
    registry = load_registry([balance_plugin(["volume", "eps_b_own", "blood_conv", "if_conv", "q_b_own", "q_l_own"])])
    info = run(sc.load(path, registry), registry, tmp_path / f"col{n}", quiet=True)
    assert info["status"] == "completed"
    p = read_probes(tmp_path / f"col{n}")
    change = lambda k: p[k][-1] - p[k][0]       # noqa: E731
    total = lambda k: dt * np.sum(p[k][1:])       # noqa: E731
    return {"mixture": abs(change("V") + total("FL") + total("FB")) / abs(total("FL") + total("FB")),
            "IF": abs(change("E") + total("CL") + total("FL")) / abs(total("FL")),
            "blood": abs(change("B") + total("CB") + total("FB")) / abs(total("FB"))}


def test_column_volume_balances_close_at_first_order(tmp_path):
    levels = [column_imbalances(tmp_path, n, dt) for n, dt in ((10, 0.5), (20, 0.25), (40, 0.125))]
    print("\nrelative imbalance over the run (|Δ stored + ∫ out-flux − ∫ sources| / |∫ flux|):")
    for (n, dt), level in zip(((10, 0.5), (20, 0.25), (40, 0.125)), levels):
        print(f"  {n:3d} cells, dt {dt:5.3f} s: " + ", ".join(f"{k} {v:.3e}" for k, v in level.items()))
    for k in levels[0]:
        ratios = [levels[i][k] / levels[i + 1][k] for i in range(2)]
        assert all(LEAST_RATIO[k] < r < 3.0 for r in ratios), (k, ratios)   # first order in (h, Δt)
        assert levels[-1][k] < LIMIT[k], (k, levels[-1][k])


O2 = """[metadata]
name = "o2balance"
[geometry]
kind = "column"
height = 1e-4
width = 1.25e-5
cells_x = 1
cells_y = {n}
[phases.solid]
E = 5e9
nu = 0.2
[phases.interstitial_fluid]
permeability = 1e-14
porosity = {eps}
[phases.vascular]
permeability = 1e-16
initial_porosity = {eps_b0}
[phases.oxygen]
diffusivity = {D0}
tortuosity_exponent = {delta}
supply = {h_v}
consumption = {gamma}
cell_fraction = {eps_c}
blood_mass_fraction = {omega_b}
critical_mass_fraction = {crit}
initial_mass_fraction = 1e-7
[phases.balance]
[boundary.bottom]
u = 0.0
p_l = 0.0
p_b = 0.0
omega = {omega_b}
[boundary.top]
u = 0.0
p_l = 0.0
p_b = 0.0
[boundary.left]
u = 0.0
[boundary.right]
u = 0.0
[time]
dt = 0.05
end = 0.5
[solver]
preset = "direct"
rtol = 1e-12
atol = 1e-30
{probes}[output]
fields = []
plot = false
"""


def o2_imbalance(tmp_path, n):
    path = tmp_path / f"o2_{n}.toml"
    path.write_text(O2.format(n=n, eps=EPS, eps_b0=EPS_B0, D0=D0, delta=DELTA, h_v=H_V, gamma=GAMMA, eps_c=EPS_C,
                              omega_b=OMEGA_B, crit=CRIT,
                              probes=probes([("S", "o2_stored", "domain", "integral"),
                                             ("F", "o2_flux", "bottom", "normal_flux"),
                                             ("M", "o2_source", "domain", "integral")])))
    registry = load_registry([balance_plugin(["o2_stored", "o2_flux", "o2_source"])])
    info = run(sc.load(path, registry), registry, tmp_path / f"o2_{n}", quiet=True)
    assert info["status"] == "completed"
    p = read_probes(tmp_path / f"o2_{n}")
    change = p["S"][-1] - p["S"][0]
    return abs(change + 0.05 * np.sum(p["F"][1:] - p["M"][1:])) / abs(change)


def test_o2_balance_closes_at_first_order(tmp_path):
    """Transient uptake from the bottom; the imbalance relative to the storage rate."""
    levels = [o2_imbalance(tmp_path, n) for n in (10, 20, 40)]
    print("\nO2 relative imbalance over the run, 10/20/40 cells:", [f"{v:.3e}" for v in levels])
    ratios = [levels[i] / levels[i + 1] for i in range(2)]
    assert all(1.6 < r < 3.0 for r in ratios), ratios   # measured 1.97, 2.04: first order in h
    assert levels[-1] < LIMIT["O2"]
