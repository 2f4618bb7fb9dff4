"""Manufactured solution of the coupled (u, p_l, p_b) system: solid + interstitial_fluid +
vascular on a square, observed L2 convergence orders of Taylor–Hood P2/P1.

Two regimes, set by the dimensionless mobility k·Δt/h² of the pressure equations:
- k·Δt/h² ≪ 1 (nearly undrained, Stokes-like): L2 order 3 for u and 2 for p, as for
  Taylor–Hood on Stokes;
- the published column's mobilities (k·Δt/h² up to ~1e-1 here): order 2 for p, and for u between
  2 and 3 — the P1 pressure's O(h) gradient error enters the displacement through the coupling
  once the pressure diffusion term matters (duality gives h·(‖e_u‖_H1 + ‖e_p‖_H1) = O(h²)).

The source terms are the phases' own residual terms evaluated on the exact fields (at t_{n+1}
and t_n, with the solver's Δt), added by a test-only plugin phase ``mms``: the discrete
problem's exact solution is then the exact fields at every time level, and what remains is the
spatial error. Every term of every phase is exercised, with its real laws and state quantities
(ε_b(p_s − p_b), C_ep, k_b(ε_b)).
"""

import math

import numpy as np
import pytest
import ufl

from poroframe.core import scenario as sc
from poroframe.core.hookspecs import hookimpl
from poroframe.core.model import prepare
from poroframe.core.phase import Output, Phase, PhaseType, Term
from poroframe.core.plugin import load_registry
from poroframe.run import run
from poroframe.core.state import State
from tests.helpers import read_probes

pytestmark = pytest.mark.verification
L = 1e-4                         # m, side of the square
U0, P0, PB = 1e-6, 100.0, 50.0   # m, Pa, Pa

SCENARIO = """
[metadata]
name = "mms"
[geometry]
kind = "column"
height = 1e-4
width = 1e-4
cells_x = {n}
cells_y = {n}
[discretisation]
quadrature_degree = 8
[phases.solid]
E = 5000.0
nu = 0.2
[phases.interstitial_fluid]
permeability = {k_l}
[phases.vascular]
permeability = {k_b}
viscosity = 4e-3
compressibility = 636.6197723675814
exponent = 3.0
[boundary.bottom]
u = 0.0
p_l = 0.0
p_b = 0.0
[boundary.top]
u = 0.0
p_l = 0.0
p_b = 0.0
[boundary.left]
u = 0.0
p_l = 0.0
p_b = 0.0
[boundary.right]
u = 0.0
p_l = 0.0
p_b = 0.0
[time]
dt = 0.5
end = {end}
[solver]
rtol = 1e-12
[probes.e_u]
quantity = "err_u"
region = "domain"
reduce = "integral"
[probes.e_p_l]
quantity = "err_p_l"
region = "domain"
reduce = "integral"
[probes.e_p_b]
quantity = "err_p_b"
region = "domain"
reduce = "integral"
[probes.n_u]
quantity = "norm_u"
region = "domain"
reduce = "integral"
[phases.mms]
[output]
fields = []
plot = false
"""


def exact(x, t):
    X, Y = x[0] / L, x[1] / L
    bubble = ufl.sin(math.pi * X) * ufl.sin(math.pi * Y)
    return {"u": t * U0 * ufl.as_vector([bubble * ufl.cos(math.pi * Y / 2), bubble * (1 + X)]),
            "p_l": t * P0 * bubble * (1 + X * Y),
            "p_b": t * PB * ufl.sin(2 * math.pi * X) * ufl.sin(math.pi * Y)}


def mms_plugin(base_phases, base_quantities):
    def source(equation):
        def build(state):
            m = state.measures
            exact_state = State(fields=exact(m.x, m.time), previous_fields=exact(m.x, m.time - m.dt),
                                quantities=base_quantities, tests={f: state.test(f) for f in ("u", "p_l", "p_b")},
                                measures=m)
            total = 0
            for phase in base_phases:
                for term in phase.terms:
                    if term.equation == equation:
                        total += term.build(exact_state.restricted(term.requires, "mms"))
            return -total
        return build

    def error(name):
        def build(state):
            e = state.field(name) - exact(state.measures.x, state.measures.time)[name]
            return ufl.inner(e, e)
        return build

    def norm_u(state):
        u = exact(state.measures.x, state.measures.time)["u"]
        return ufl.inner(u, u)

    phase = Phase("mms",
                  terms=tuple(Term(eq, source(eq), f"manufactured source of {eq}") for eq in ("u", "p_l", "p_b")),
                  outputs=tuple(Output(f"err_{n}", error(n), "", "squared error") for n in ("u", "p_l", "p_b"))
                  + (Output("norm_u", norm_u, "", "squared exact u"),))

    class Plugin:
        @hookimpl
        def poroframe_register_phases(self, register):
            register(PhaseType("mms", "manufactured sources (test only)", (), lambda p, l: phase))

    return Plugin()


REGIMES = {  # k_l [m^2], k_b0 [m^2], end [s], least order for u
    "undrained": (1e-18, 4e-20, 0.5, 2.7),
    "column": (1e-14, 4e-16, 1.0, 1.9),
}


@pytest.mark.parametrize("regime", list(REGIMES))
def test_manufactured_solution_orders(tmp_path, regime):
    K_L, K_B, END, U_ORDER = REGIMES[regime]
    base_text = SCENARIO.replace("[phases.mms]\n", "")
    errors = {"u": [], "p_l": [], "p_b": []}
    cells = (4, 8, 16)
    for n in cells:
        path = tmp_path / f"mms{n}.toml"
        path.write_text(SCENARIO.format(n=n, k_l=K_L, k_b=K_B, end=END))
        base_path = tmp_path / f"base{n}.toml"
        base_path.write_text(base_text.format(n=n, k_l=K_L, k_b=K_B, end=END).replace("err_u", "u_x").replace("err_p_l", "p_l")
                             .replace("err_p_b", "p_b").replace("norm_u", "u_y"))
        base = prepare(sc.load(base_path, load_registry()), load_registry())
        registry = load_registry([mms_plugin(base.phases, base.quantities)])
        info = run(sc.load(path, registry), registry, tmp_path / f"out{n}", quiet=True)
        assert info["status"] == "completed"
        p = read_probes(tmp_path / f"out{n}")
        for name in errors:
            errors[name].append(math.sqrt(p[f"e_{name}"][-1]))
        assert p["n_u"][-1] > 0
    print(f"\nregime {regime}: k_l = {K_L:g} m^2, k_b0 = {K_B:g} m^2, {END / 0.5:.0f} steps")
    print("cells   L2 error u     L2 error p_l   L2 error p_b")
    for i, n in enumerate(cells):
        print(f"{n:5d}   {errors['u'][i]:.3e}      {errors['p_l'][i]:.3e}      {errors['p_b'][i]:.3e}")
    orders = {k: [math.log2(v[i] / v[i + 1]) for i in range(len(v) - 1)] for k, v in errors.items()}
    print("observed orders:", {k: np.round(v, 2).tolist() for k, v in orders.items()})
    assert orders["u"][-1] > U_ORDER
    assert orders["p_l"][-1] > 1.8 and orders["p_b"][-1] > 1.8
