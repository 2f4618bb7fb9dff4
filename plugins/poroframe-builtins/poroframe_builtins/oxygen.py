"""Phase ``oxygen``: dissolved O2 in the interstitial fluid, carried by its flow, spread by diffusion,
supplied by the blood and consumed by the cells."""

from __future__ import annotations

import math
from functools import partial

import ufl

from poroframe.core import (Field, Initial, InternalVariable, Output, Parameter, Phase, PhaseType,
                            StateQuantity, Term, hookimpl)

# Units and conversions. ω is a mass fraction: ω = c/ρ_l with c the mass concentration of
# dissolved O2. By Henry's law the dissolved O2 at partial pressure P is α·P with the solubility of
# O2 in plasma at 37 °C, α = 1.39e-6 mol/(L·mmHg) (0.0031 mL O2 per dL per mmHg); with 32 g/mol
# and ρ_l = 1000 kg/m³: ω = 4.45e-8 per mmHg (``MASS_FRACTION_PER_MMHG``). So arterial blood
# (P ≈ 95 mmHg) carries ω_b ≈ 4.2e-6 dissolved, the hypoxia threshold P = 10 mmHg is
# ω_crit ≈ 4.45e-7, dermal tissue (P ≈ 35 mmHg) ω ≈ 1.56e-6. Haemoglobin-bound O2 is not modelled
# (ω_b is the dissolved fraction that drives the exchange).
#
# Default values. D_0 = 3.0e-9 m²/s is the O2 diffusivity in water at 37 °C; δ = 2 and the
# mass-fraction formulation follow Sciumè et al. (2021) and Urcun et al. (2021), the study's
# sources (their numbers are not reproduced here: MODEL.md gives none and the papers are not at
# hand; the values below are physiological and their derivation is stated). The consumption
# γ_0·ε_c = 7.2e-5 kg/(m³ s) is a resting-skin O2 uptake of 0.3 mL O2 per 100 g per minute;
# with ε_c = 0.1, γ_0 = 7.2e-4 kg/(m³ s). h_v = 341 kg/(m³ s) makes the well-mixed steady state
# with ε_b = 0.08 the dermal 35 mmHg: ω = ω_b − γ_0 ε_c/(h_v ε_b).
MASS_FRACTION_PER_MMHG = 1.39e-6 * 32e-3 / 1.0e-3 / 1000.0   # (mol/L/mmHg)(kg/mol)/(m³/L)/(kg/m³)

PARAMETERS = (
    Parameter("diffusivity", "m^2/s", 3.0e-9, "O2 diffusivity D_0 in the bulk IF (water, 37 °C)",
              float, 0.0, None),
    Parameter("tortuosity_exponent", "-", 2.0, "δ in D_eff = D_0·ε_l^δ (Sciumè et al. 2021)",
              float, 0.0, 10.0),
    Parameter("blood_mass_fraction", "-", 95 * MASS_FRACTION_PER_MMHG,
              "ω_b, dissolved O2 in blood (Henry's law at 95 mmHg: 4.2e-6)", float, 0.0, 1.0),
    Parameter("critical_mass_fraction", "-", 10 * MASS_FRACTION_PER_MMHG,
              "hypoxia threshold ω_crit (10 mmHg: 4.45e-7)", float, 0.0, 1.0, open_minimum=True),
    Parameter("supply", "kg/(m^3 s)", 341.0, "vessel-wall exchange coefficient h_v", float, 0.0, None),
    Parameter("consumption", "kg/(m^3 s)", 7.2e-4, "cell O2 consumption γ_0 per unit cell volume "
              "(resting skin: γ_0·ε_c = 0.3 mL O2/(100 g min) = 7.2e-5 kg/(m³ s))", float, 0.0, None),
    Parameter("cell_fraction", "-", 0.1, "cell volume fraction ε_c in a mono-phasic interstitium "
              "(with the cell phase ε_c = S_c·ε)", float, 0.0, 1.0, open_maximum=True),
    Parameter("density", "kg/m^3", 1000.0, "IF density ρ_l", float, 0.0, None, open_minimum=True),
    Parameter("initial_mass_fraction", "-", 35 * MASS_FRACTION_PER_MMHG,
              "ω at the start (dermis, 35 mmHg: 1.56e-6)", float, 0.0, 1.0),
    Parameter("lumping", "-", True, "vertex quadrature (mass lumping) for storage, supply and "
              "consumption: keeps ω non-negative", bool),
    Parameter("stabilisation", "-", "supg", "advection stabilisation", str, choices=("supg", "none")),
    Parameter("degree", "-", 1, "Lagrange degree of ω (lumping needs 1)", int, 1, 2),
)
VERTEX = {"quadrature_rule": "vertex", "quadrature_degree": 1}   # mass lumping for P1
POROSITY, CELLS = "interstitium.porosity", "interstitium.cell_saturation"
VASCULAR, FLUX = "vascular.porosity", "interstitial_fluid.darcy_flux"
CELL_SATURATION = "cells.saturation"
OMEGA, IF_FRACTION, CELL_FRACTION = "oxygen.mass_fraction", "oxygen.if_fraction", "oxygen.cell_fraction"
SUPPLY, CONSUMPTION, HYPOXIA = "oxygen.supply", "oxygen.consumption", "oxygen.hypoxia_time"


def check(p):
    if p["lumping"] and p["degree"] != 1:
        return [("lumping", "mass lumping (vertex quadrature) needs degree = 1")]
    return []


def hypoxic_switch(omega, critical):
    """f(ω): 1 above ω_crit, ½(1 − cos(π ω/ω_crit)) below, 0 for ω ≤ 0 (C¹ at both ends)."""
    smooth = 0.5 * (1 - ufl.cos(math.pi * omega / critical))
    return ufl.conditional(ufl.ge(omega, critical), 1.0, ufl.conditional(ufl.le(omega, 0.0), 0.0, smooth))


def _lumped(p, s):
    return s.measures.dx(metadata=VERTEX) if p["lumping"] else s.measures.dx


def _cell_fraction(p, s):
    if s.has_quantity(CELL_SATURATION):
        return s.quantity(CELLS) * s.quantity(POROSITY)
    return p["cell_fraction"]


def _diffusivity(p, s):
    return p["diffusivity"] * s.quantity(IF_FRACTION) ** p["tortuosity_exponent"]   # D_eff = D_0·ε_l^δ


def _parts(p, s):
    """(ε_l, D_eff, q_l, storage rate, source) of the current step, per unit volume / ρ_l."""
    omega, m = s.field("omega"), s.measures
    eps_l = s.quantity(IF_FRACTION)
    rate = eps_l * (omega - s.previous.field("omega")) / m.dt
    source = (s.quantity(SUPPLY) - s.quantity(CONSUMPTION)) / p["density"]
    return eps_l, _diffusivity(p, s), s.quantity(FLUX), rate, source


def _transport(p, s):
    """The residual of ω, with SUPG terms when ``stabilisation = "supg"``."""
    omega, v, m = s.field("omega"), s.test("omega"), s.measures
    eps_l, D, q, rate, source = _parts(p, s)
    F = (rate - source) * v * _lumped(p, s) + ufl.dot(q, ufl.grad(omega)) * v * m.dx \
        + eps_l * D * ufl.dot(ufl.grad(omega), ufl.grad(v)) * m.dx
    if p["stabilisation"] == "supg":
        a = q / eps_l                                       # the O2 velocity relative to the solid
        h = ufl.CellDiameter(m.mesh)
        speed = ufl.sqrt(ufl.dot(a, a) + 1e-40)
        tau = ((2 / m.dt) ** 2 + (2 * speed / h) ** 2 + 9 * (4 * D / h ** 2) ** 2) ** -0.5
        residual = (rate + ufl.dot(q, ufl.grad(omega)) - source) / eps_l
        F += tau * ufl.dot(a, ufl.grad(v)) * residual * m.dx
    return F


def _quantities(p) -> tuple[StateQuantity, ...]:
    crit, omega_b, h_v, gamma0 = (p["critical_mass_fraction"], p["blood_mass_fraction"], p["supply"],
                                  p["consumption"])
    return (
        StateQuantity(OMEGA, lambda s: s.field("omega"), "-", "O2 mass fraction ω in the IF"),
        StateQuantity(IF_FRACTION, lambda s: (1 - s.quantity(CELLS)) * s.quantity(POROSITY), "-",
                      "IF volume fraction ε_l = (1 − S_c)·ε", requires=(CELLS, POROSITY)),
        StateQuantity(CELL_FRACTION, partial(_cell_fraction, p), "-", "cell volume fraction ε_c",
                      requires=(CELLS, POROSITY)),
        StateQuantity(SUPPLY, lambda s: h_v * s.quantity(VASCULAR) * (omega_b - s.field("omega")), "kg/(m^3 s)",
                      "M_b→l = h_v·ε_b·(ω_b − ω)", requires=(VASCULAR,)),
        StateQuantity(CONSUMPTION,
                      lambda s: gamma0 * s.quantity(CELL_FRACTION) * hypoxic_switch(s.field("omega"), crit),
                      "kg/(m^3 s)", "M_l→c = γ_0·ε_c·f(ω)", requires=(CELL_FRACTION,)),
        StateQuantity(HYPOXIA, lambda s: s.field("hypoxia_time"), "s", "time spent below ω_crit"),
    )


def _outputs(p) -> tuple[Output, ...]:
    crit, rho = p["critical_mass_fraction"], p["density"]
    lumped_probes = VERTEX if p["lumping"] else None
    return (
        Output("pO2", lambda s: s.field("omega") / MASS_FRACTION_PER_MMHG, "mmHg",
               "O2 partial pressure (Henry's law)"),
        Output("hypoxic", lambda s: ufl.conditional(ufl.lt(s.field("omega"), crit), 1.0, 0.0), "-",
               "1 where ω < ω_crit (its average is the hypoxic fraction)"),
        Output("o2_storage", lambda s: rho * _parts(p, s)[3], "kg/(m^3 s)", "ρ_l ε_l (ω − ω_n)/Δt",
               requires=(IF_FRACTION, SUPPLY, CONSUMPTION, FLUX), rate=True, quadrature=lumped_probes),
        Output("o2_advection", lambda s: rho * ufl.dot(s.quantity(FLUX), ufl.grad(s.field("omega"))),
               "kg/(m^3 s)", "ρ_l q_l·∇ω", requires=(FLUX,), rate=True),
        Output("o2_supply", lambda s: s.quantity(SUPPLY), "kg/(m^3 s)", "M_b→l", requires=(SUPPLY,), rate=True,
               quadrature=lumped_probes),
        Output("o2_consumption", lambda s: s.quantity(CONSUMPTION), "kg/(m^3 s)", "M_l→c",
               requires=(CONSUMPTION,), rate=True, quadrature=lumped_probes),
        Output("o2_diffusive_flux",
               lambda s: -rho * s.quantity(IF_FRACTION) * _diffusivity(p, s) * ufl.grad(s.field("omega")),
               "kg/(m^2 s)", "−ρ_l ε_l D_eff ∇ω", requires=(IF_FRACTION,)),
    )


def build(parameters, laws) -> Phase:
    """The oxygen phase (MODEL.md "Oxygen"; the study's appendix B, after Sciumè et al. 2021).

    Unknown: ω [-], the O2 mass fraction in the IF, Lagrange degree 1. Test function v.
    Residual (backward Euler, coefficients at t_{n+1}), divided by the IF density ρ_l::

        ∫ ε_l (ω − ω_n)/Δt v  +  ∫ (q_l·∇ω) v  +  ∫ ε_l D_eff ∇ω·∇v  −  ∫ (M_b→l − M_l→c)/ρ_l v  = 0

        ε_l   = (1 − S_c)·ε            IF volume fraction (= ε in a mono-phasic interstitium)
        q_l   = −(k_l/μ_l)∇p_l         IF Darcy flux (the advection: −∫ (k_l/μ_l)(∇p_l·∇ω) v)
        D_eff = D_0·ε_l^δ              effective diffusivity, δ the tortuosity exponent
        M_b→l = h_v·ε_b·(ω_b − ω)      supply from the blood, ε_b the vascular porosity [kg/(m³ s)]
        M_l→c = γ_0·ε_c·f(ω)           consumption by the cells, ε_c their volume fraction:
                                       S_c·ε with the cell phase, the parameter ``cell_fraction``
                                       in a mono-phasic interstitium (cells sit in the scaffold)
        f(ω)  = 1 for ω ≥ ω_crit, ½(1 − cos(π ω/ω_crit)) for 0 < ω < ω_crit, 0 for ω ≤ 0

    Boundaries without a condition are impermeable to O2; a Dirichlet value fixes ω. Storage,
    supply and consumption use the vertex quadrature rule (mass lumping, ``lumping = true``),
    which keeps ω non-negative with P1 on non-obtuse meshes. ``stabilisation = "supg"`` adds
    τ (q_l/ε_l)·∇v times the residual, τ = ((2/Δt)² + (2|q_l/ε_l|/h)² + 9(4 D_eff/h²)²)^(−½).
    Requires ``interstitium.porosity``, ``interstitium.cell_saturation``, ``vascular.porosity``
    and ``interstitial_fluid.darcy_flux``; provides ``oxygen.*`` (ω, ε_l, ε_c, M_b→l, M_l→c,
    ``hypoxia_time``). Internal variable ``hypoxia_time`` [s], created only when asked for.
    Outputs: ``pO2`` [mmHg], ``hypoxic``, the balance terms ``o2_storage``, ``o2_advection``,
    ``o2_supply``, ``o2_consumption`` [kg/(m³ s)] and ``o2_diffusive_flux`` [kg/(m² s)].
    """
    p = parameters
    crit = p["critical_mass_fraction"]
    common = (POROSITY, CELLS, VASCULAR, FLUX)
    return Phase(
        name="oxygen",
        fields=(Field("omega", "-", "O2 mass fraction in the IF", p["degree"]),),
        quantities=_quantities(p),
        terms=(Term("omega", partial(_transport, p), "O2 storage, advection, diffusion, supply, consumption",
                    requires=(IF_FRACTION, SUPPLY, CONSUMPTION, FLUX) + common, optional=(CELL_SATURATION,)),),
        initial=(Initial("omega", p["initial_mass_fraction"]),),
        internal=(InternalVariable(
            "hypoxia_time", "s", "time spent with ω < ω_crit", 0.0,
            lambda s: s.field("hypoxia_time") + s.measures.dt * ufl.conditional(ufl.lt(s.field("omega"), crit), 1.0, 0.0),
            HYPOXIA, degree=0),),
        outputs=_outputs(p),
        parameters=parameters,
    )


@hookimpl
def poroframe_register_phases(register):
    register(PhaseType("oxygen", "O2 dissolved in the interstitial fluid: advection, Fick diffusion, "
                       "blood supply, hypoxic consumption", PARAMETERS, build, check=check))
