"""Phase ``interstitial_fluid``: the interstitium and the Darcy flow of its interstitial fluid (IF)."""

from __future__ import annotations

from functools import partial

import ufl

from poroframe.core import (Field, Initial, InternalVariable, Output, Parameter, Phase, PhaseType,
                            StateQuantity, Term, hookimpl)

from poroframe_builtins.fixed_stress import DRAINED, coefficient, lumped

PARAMETERS = (
    Parameter("permeability", "m^2", 1e-14, "intrinsic permeability k_l of the interstitium",
              float, 0.0, None, open_minimum=True),
    Parameter("viscosity", "Pa s", 1.0, "dynamic viscosity μ_l of the IF", float, 0.0, None,
              open_minimum=True),
    Parameter("initial_pressure", "Pa", 0.0, "initial IF pressure p_l0", float),
    Parameter("porosity", "-", 0.5, "initial extravascular porosity ε0 (IF + cells)", float,
              0.0, 1.0, open_minimum=True, open_maximum=True),
    Parameter("porosity_min", "-", 0.01, "lower clamp of ε", float, 0.0, 1.0, open_maximum=True),
    Parameter("porosity_max", "-", 0.99, "upper clamp of ε", float, 0.0, 1.0, open_minimum=True),
    Parameter("degree", "-", 1, "Lagrange degree of p_l", int, 1, 3),
    Parameter("stabilisation", "-", 0.0, "β >= 0 of the small-Δt pressure stabilisation "
              "τ = β h_K²/(6 K_dr) (0: off; 1: Taylor–Hood P2/P1; 1.5: equal order P1/P1)", float, 0.0, None),
)
STRAIN = "solid.volumetric_strain"
MOBILITY = "interstitial_fluid.mobility"
POROSITY = "interstitium.porosity"
VASCULAR = "mixture.vascular_porosity"
CELLS = "interstitium.cell_saturation"

OUTPUTS = (
    Output("p_s", lambda s: s.quantity("interstitium.solid_pressure"), "Pa", "solid pressure",
           requires=("interstitium.solid_pressure",)),
    Output("q_l", lambda s: s.quantity("interstitial_fluid.darcy_flux"), "m/s", "IF Darcy flux",
           requires=("interstitial_fluid.darcy_flux",)),
    Output("eps_l", lambda s: (1 - s.quantity(CELLS)) * s.quantity(POROSITY), "-",
           "IF volume fraction ε^l = (1 − S_c)·ε", requires=(CELLS, POROSITY)),
)


def check(p):
    if not p["porosity_min"] < p["porosity"] < p["porosity_max"]:
        return [("porosity", f"must lie between porosity_min ({p['porosity_min']:g}) and "
                             f"porosity_max ({p['porosity_max']:g}), got {p['porosity']:g}")]
    return []


def _quantities(mobility: float) -> tuple[StateQuantity, ...]:
    return (
        StateQuantity("interstitium.solid_pressure", lambda s: s.field("p_l"), "Pa",
                      "pressure acting on the solid: p_s = p_l in a mono-phasic interstitium"),
        StateQuantity("interstitium.solid_pressure_increment",
                      lambda s: s.field("p_l") - s.previous.field("p_l"), "Pa", "Δp_s = Δp_l"),
        StateQuantity(CELLS, lambda s: 0.0, "-", "no cells in the pores (mono-phasic interstitium)"),
        StateQuantity(VASCULAR, lambda s: 0.0, "-", "no vascular compartment"),
        StateQuantity(POROSITY, lambda s: s.field("eps"), "-", "extravascular porosity ε"),
        StateQuantity(MOBILITY, lambda s: mobility, "m^2/(Pa s)", "hydraulic conductivity k_l/μ_l"),
        StateQuantity("interstitial_fluid.darcy_flux",
                      lambda s: -s.quantity(MOBILITY) * ufl.grad(s.field("p_l")), "m/s",
                      "Darcy flux of the IF relative to the solid", requires=(MOBILITY,)),
    )


def _fixed_stress(degree: int, state):
    """(1 − ε_b)²/(K_dr Δt) p_l q_l, lumped: the fixed-stress entry of the IF pressure, whose Biot
    coefficient and rate coefficient are both 1 − ε_b (see :mod:`poroframe_builtins.fixed_stress`)."""
    c = coefficient(state)
    if c is None:
        return None
    a = 1.0 - state.quantity(VASCULAR)
    return c * a * a * state.trial("p_l") * state.test("p_l") * lumped(state.measures, degree)


def _stabilisation(beta: float, state):
    """β h_K²/(6 K_dr) ∫ ∇(p_l − p_l,n)/Δt·∇q_l dΩ: the perturbation of the flow equation by
    τ ∇·∇(∂p_l/∂t) (Aguilar, Gaspar, Lisbona & Rodrigo 2008), h_K the cell diameter (ufl)."""
    p, q, m = state.field("p_l"), state.test("p_l"), state.measures
    tau = beta * ufl.CellDiameter(m.mesh) ** 2 / (6.0 * state.quantity(DRAINED))
    return tau * ufl.dot(ufl.grad(p - state.previous.field("p_l")), ufl.grad(q)) / m.dt * m.dx


def build(parameters, laws) -> Phase:
    """The interstitial fluid phase, incompressible constituents (Biot coefficient 1, no storage).

    Unknown: IF pressure p_l [Pa], Lagrange degree 1. Residual (test function q_l), MODEL.md
    "IF" (the mixture's volume balance), mono-phasic part::

        ∫ (k_l/μ_l) ∇p_l·∇q_l dΩ + ∫ (∇·u − ∇·u_n)/Δt q_l dΩ = 0

    (the cell and vascular phases add their flux terms to this equation). Preconditioner term
    (block solver presets only): the fixed-stress mass (1 − ε_b)²/(K_dr Δt)·M_lumped on p_l.

    Optional small-Δt stabilisation (parameter ``stabilisation`` β [-], β >= 0, default 0 = off:
    the residual above unchanged), added to the residual when β > 0::

        + ∫ τ ∇(p_l − p_l,n)/Δt·∇q_l dΩ,   τ = β h_K²/(6 K_dr)  [m^2/Pa]

    (Aguilar, Gaspar, Lisbona & Rodrigo 2008; h_K the cell diameter, K_dr [Pa] the state
    quantity ``solid.drained_bulk_modulus``, required when β > 0). Without it, Δt well below the
    diffusion time of one cell, h²/c with c = (k_l/μ_l)(λ + 2μ), makes the pressure overshoot
    the load after a step: in 1-D, eliminating u leaves the P1 pressure with the storage
    matrix (1/(λ+2μ))·M/Δt, M the consistent mass for P2/P1 (∇·u spans the discontinuous
    P1 space) and the P0-projected mass for P1/P1, which is an M-matrix only for
    Δt >= h²/(6c) (P2/P1) or h²/(4c) (P1/P1). The term makes it one for every Δt when
    τ >= h²/(6(λ+2μ)) (P2/P1, β = 1) or h²/(4(λ+2μ)) (P1/P1, β = 3/2, Aguilar et al.'s value);
    K_dr <= λ + 2μ and h_K >= the edge length, so these β are on the safe (more diffusive) side
    (on stretched cells by up to (h_K/h_min)²).
    It is the O(h²) perturbation −τ ∇·∇(∂p_l/∂t) of the flow equation, so it vanishes as the
    mesh is refined and at steady state.

    Internal variable ``eps``, the extravascular porosity ε [-], updated after each step from
    the displacement increment Δu and the vascular porosity ε_b (MODEL.md), clamped to
    [porosity_min, porosity_max]::

        ε_{n+1} = (ε_n + ε_b,n − ε_b,n+1 (1 + ∇·Δu) + ∇·Δu) / (1 + ∇·Δu)

    State quantities provided:

    - ``interstitium.solid_pressure`` p_s = p_l [Pa] (the cells override it with p_l − S_c·p_lc);
    - ``interstitium.solid_pressure_increment`` Δp_s = p_l − p_l,n [Pa] (overridden likewise);
    - ``interstitium.cell_saturation`` S_c = 0 (no cells in the pores; overridden by the cells);
    - ``interstitium.porosity`` ε [-]; ``mixture.vascular_porosity`` ε_b = 0 (no vessels;
      overridden by the vascular phase);
    - ``interstitial_fluid.mobility`` k_l/μ_l [m^2/(Pa s)], ``interstitial_fluid.darcy_flux``
      −(k_l/μ_l)∇p_l [m/s].

    Requires ``solid.volumetric_strain``. Boundaries without a condition are impermeable.
    Outputs: ``p_s``, ``q_l``, ``eps``, ``eps_l`` = (1 − S_c)·ε (IF volume fraction).
    """
    mobility = parameters["permeability"] / parameters["viscosity"]
    eps_min, eps_max = parameters["porosity_min"], parameters["porosity_max"]
    beta = parameters["stabilisation"]

    def mass(state):
        p, q, m = state.field("p_l"), state.test("p_l"), state.measures
        rate = (state.quantity(STRAIN) - state.previous.quantity(STRAIN)) / m.dt
        F = state.quantity(MOBILITY) * ufl.dot(ufl.grad(p), ufl.grad(q)) * m.dx + rate * q * m.dx
        return (F + _stabilisation(beta, state)) if beta > 0.0 else F

    def porosity_update(state):
        d = state.quantity(STRAIN) - state.previous.quantity(STRAIN)
        eb1, eb0 = state.quantity(VASCULAR), state.previous.quantity(VASCULAR)
        new = (state.quantity(POROSITY) + eb0 - eb1 * (1 + d) + d) / (1 + d)
        return ufl.min_value(ufl.max_value(new, eps_min), eps_max)

    return Phase(
        name="interstitial_fluid",
        fields=(Field("p_l", "Pa", "interstitial fluid pressure", parameters["degree"]),),
        quantities=_quantities(mobility),
        terms=(Term("p_l", mass, "∫ (k_l/μ_l)∇p_l·∇q + ∫ ∂(∇·u)/∂t q [+ ∫ τ ∇∂p_l/∂t·∇q]",
                    requires=(STRAIN, MOBILITY) + ((DRAINED,) if beta > 0.0 else ())),),
        preconditioner_terms=(Term("p_l", partial(_fixed_stress, parameters["degree"]),
                                   "fixed-stress mass (1 − ε_b)²/(K_dr Δt) p_l q_l", requires=(VASCULAR,),
                                   optional=(DRAINED,)),),
        initial=(Initial("p_l", parameters["initial_pressure"]),),
        internal=(InternalVariable("eps", "-", "extravascular porosity ε", parameters["porosity"],
                                   porosity_update, POROSITY, requires=(STRAIN, VASCULAR, POROSITY)),),
        outputs=OUTPUTS,
        parameters=parameters,
    )


@hookimpl
def poroframe_register_phases(register):
    register(PhaseType("interstitial_fluid", "interstitium and its interstitial fluid, Darcy flow",
                       PARAMETERS, build, check=check))
