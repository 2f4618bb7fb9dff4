"""Manufactured solutions whose sources come from the strong form of MODEL.md (sympy,
:mod:`tests.verification.strong_form`), not from the phases' residuals: a wrong sign or
coefficient of any term — coupling terms included — leaves a residual the source does not
cancel, and the error stops converging.

Exact fields on the square [0, L]² (L = 1e-4 m), zero on the boundary (ω = ω0 there), zero
(ω0) at t = 0 (the initial state), nonlinear in time (sin, exp), of amplitudes that make every
term of every equation matter (∇·u ≈ 0.06, |p_s − p_b| up to ~1.5 K: ε_b on the steep part of
its arctan, k_b varying by a factor ~3, ε_b0 = 0.3 so that ε_b·∂_t∇·u weighs in the blood
balance; ω in the cosine part of the consumption switch).

- Scenario ``vascular``: solid + interstitial_fluid + vascular (u, p_l, p_b).
- Scenario ``oxygen``: the same + oxygen (ω), Galerkin (no SUPG: its residual would not contain
  the added source), lumped storage/supply/consumption (a consistent O(h²) quadrature change).

Spatial orders: sources from MODEL.md's backward-Euler form (``discrete``), so that the exact
fields solve the time-discrete problem at every level and only the spatial error remains; meshes
4, 8, 16, 32; L2 order 2 for the P1 fields (p_l, p_b, ω: standard estimates for P1 with smooth
coefficients; the DG0 porosity is a cell-mean-zero O(h) coefficient perturbation, which leaves
the L2 order 2 of ω by duality) and 2 for the P2 displacement: the mobilities make the problem
drained (k·E·Δt/h² ≈ 2–250 ≫ 1), where the P1 pressures' O(h²) L2 error enters the momentum
balance through ∫ p ∇·w and bounds the displacement's L2 error (the L2 order 3 of Taylor–Hood
holds only in the undrained, Stokes-like limit: tests/verification/test_mms.py, regime
"undrained"). Two-sided bounds on the last order (1.8–2.3), every order above 1.3 (p_b is
pre-asymptotic on 4 × 4: 1.36).

Temporal order: sources of the PDE itself (``continuous``, ∂/∂t), Δt = 1/4 … 1/32 s on one
mesh, the error measured against the discrete-source solution on the same mesh (see
:func:`test_temporal_order`); backward Euler is first order.
"""

import numpy as np
import pytest
import sympy as sp

from tests.verification import strong_form as sf
from tests.verification.mms_phase import orders, relative_errors

pytestmark = pytest.mark.verification

L = 1e-4
X, Y, t = sf.x / L, sf.y / L, sf.t
BUBBLE = sp.sin(sp.pi * X) * sp.sin(sp.pi * Y)
U0, P0, PB, OMEGA0, OMEGA1 = 2e-6, 400.0, 600.0, 1e-6, 0.5e-6

EXACT = {
    "u": [U0 * BUBBLE * sp.cos(sp.pi * Y / 2) * sp.sin(1.5 * t), U0 * BUBBLE * (1 + X) * (1 - sp.exp(-2 * t))],
    "p_l": P0 * BUBBLE * (1 + X * Y) * sp.sin(2 * t),
    "p_b": PB * sp.sin(2 * sp.pi * X) * sp.sin(sp.pi * Y) * (1 - sp.exp(-3 * t)),
    "omega": OMEGA0 + OMEGA1 * BUBBLE * (1 + X) * sp.sin(2.5 * t),
}

PHASES = {
    "vascular": """[phases.solid]
E = 5000.0
nu = 0.2
[phases.interstitial_fluid]
permeability = 1e-12
porosity = 0.5
[phases.vascular]
permeability = 4e-15
viscosity = 4e-3
initial_porosity = 0.3
compressibility = 636.6197723675814
exponent = 3.0
""",
}
PHASES["oxygen"] = PHASES["vascular"] + """[phases.oxygen]
diffusivity = 1e-8
tortuosity_exponent = 2.0
supply = 25000.0
blood_mass_fraction = 4e-6
consumption = 1e-2
cell_fraction = 0.1
density = 1000.0
critical_mass_fraction = 2e-6
initial_mass_fraction = 1e-6
stabilisation = "none"
"""
PARAMETERS = {"vascular": sf.Parameters(k_b0=4e-15, eps_b0=0.3),
              "oxygen": sf.Parameters(k_b0=4e-15, eps_b0=0.3, D0=1e-8)}
FIELDS = {"vascular": ("u", "p_l", "p_b"), "oxygen": ("u", "p_l", "p_b", "omega")}
BOUNDARY = {"vascular": {"u": 0.0, "p_l": 0.0, "p_b": 0.0},
            "oxygen": {"u": 0.0, "p_l": 0.0, "p_b": 0.0, "omega": OMEGA0}}
EXPECTED = {"u": (1.8, 2.3), "p_l": (1.8, 2.3), "p_b": (1.8, 2.3), "omega": (1.8, 2.3)}   # last order


def form(case):
    exact = {k: v for k, v in EXACT.items() if k in FIELDS[case] or k == "u"}
    return sf.StrongForm(exact, PARAMETERS[case])


def table(title, steps, errors, rates):
    print(f"\n{title}")
    for s, e in zip(steps, errors):
        print(f"{s:>8g}  " + "  ".join(f"{k} {v:.3e}" for k, v in e.items()))
    print("observed orders:", {k: np.round(v, 2).tolist() for k, v in rates.items()})


@pytest.mark.parametrize("case", list(PHASES))
def test_spatial_orders(tmp_path, case):
    f = form(case)
    cells = (4, 8, 16, 32)
    errors = [relative_errors(tmp_path, f, "discrete", n, 0.5, 1.0, PHASES[case], BOUNDARY[case], FIELDS[case])
              for n in cells]
    rates = orders(errors)
    table(f"{case}: relative L2 errors at t = 1 s (2 steps of 0.5 s), cells per side", cells, errors, rates)
    for name, (low, high) in EXPECTED.items():
        if name in rates:
            assert low < rates[name][-1] < high and min(rates[name]) > 1.3, (name, rates[name])


@pytest.mark.parametrize("case", list(PHASES))
def test_temporal_order(tmp_path, case):
    """Temporal error e_Δt = U_cont − U_disc on one mesh: U_cont solves the problem with the
    PDE's sources, U_disc (= the exact fields + the spatial error) the one with backward Euler's
    own sources; their difference is backward Euler's error of the PDE, the spatial error of the
    mesh cancelling to leading order (it would otherwise dominate: ~1e-2 for p_b on 16 × 16)."""
    f = form(case)
    steps = (0.25, 0.125, 0.0625, 0.03125)
    errors = []
    for dt in steps:
        runs = {}
        for time in ("continuous", "discrete"):
            capture = {}
            relative_errors(tmp_path, f, time, 8, dt, 1.0, PHASES[case], BOUNDARY[case], FIELDS[case],
                            tag=time, capture=capture)
            runs[time] = capture["values"]
        c, d = runs["continuous"], runs["discrete"]
        ref = {k: d[k] - d[k].mean() if k == "omega" else d[k] for k in d}
        errors.append({k: float(np.linalg.norm(c[k] - d[k]) / np.linalg.norm(ref[k])) for k in d})
    rates = orders(errors)
    table(f"{case}: relative temporal errors |U_cont − U_disc| at t = 1 s on 8 × 8 cells, Δt", steps, errors,
          rates)
    for name, r in rates.items():
        assert all(0.85 < v < 1.15 for v in r[-2:]), (name, r)
