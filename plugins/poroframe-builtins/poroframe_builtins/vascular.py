"""Phase ``vascular``: blood in collapsible micro-vessels, a second porous compartment."""

from __future__ import annotations

from functools import partial

import ufl

from poroframe.core import (Field, Initial, LawSlot, Output, Parameter, Phase, PhaseType, RowCombination,
                            StateQuantity, Term, hookimpl)

from poroframe_builtins.fixed_stress import DRAINED, coefficient, lumped
from poroframe_builtins.laws import arctan_porosity, linear_porosity, power_permeability
from poroframe_builtins.laws.contracts import (PERMEABILITY, POROSITY_LAW, PermeabilityLaw,
                                              PorosityLaw)

PARAMETERS = (
    Parameter("permeability", "m^2", 4e-16, "initial vascular permeability k_b0", float, 0.0, None,
              open_minimum=True),
    Parameter("viscosity", "Pa s", 4e-3, "blood viscosity μ_b", float, 0.0, None, open_minimum=True),
    Parameter("initial_porosity", "-", 0.04, "initial vascular porosity ε_b0", float, 0.0, 1.0,
              open_minimum=True, open_maximum=True),
    Parameter("initial_pressure", "Pa", 0.0, "initial blood pressure p_b0", float),
    Parameter("anisotropy_x", "-", 1.0, "permeability factor along x", float, 0.0, None, open_minimum=True),
    Parameter("anisotropy_y", "-", 1.0, "permeability factor along y", float, 0.0, None, open_minimum=True),
    Parameter("anisotropy_z", "-", 1.0, "permeability factor along z", float, 0.0, None, open_minimum=True),
    Parameter("degree", "-", 1, "Lagrange degree of p_b", int, 1, 3),
)
SLOTS = (LawSlot("porosity_law", POROSITY_LAW, "arctan", "vascular porosity law", PorosityLaw),
         LawSlot("permeability_law", PERMEABILITY, "power", "vascular permeability law", PermeabilityLaw))
COMPRESSIBILITY = arctan_porosity.COMPRESSIBILITY   # the former place of the shared parameter

SOLID_PRESSURE = "interstitium.solid_pressure"
INCREMENT = "interstitium.solid_pressure_increment"
STRAIN = "solid.volumetric_strain"
POROSITY, DERIVATIVE = "vascular.porosity", "vascular.porosity_derivative"
MOBILITY, FLUX = "vascular.mobility", "vascular.darcy_flux"
FACTOR = "vascular.permeability_factor"   # optional: provided by another phase (e.g. a vascular tone)

OUTPUTS = (
    Output("eps_b", lambda s: s.quantity(POROSITY), "-", "vascular porosity", requires=(POROSITY,)),
    Output("q_b", lambda s: s.quantity(FLUX), "m/s", "blood Darcy flux", requires=(FLUX,)),
    Output("q_b_norm", lambda s: ufl.sqrt(ufl.dot(s.quantity(FLUX), s.quantity(FLUX))), "m/s",
           "|ε_b(v_b − v_s)|, whose integral over the LDF volume is the LDF signal",
           requires=(FLUX,)),
    Output("q_b_z_abs", lambda s: abs(s.quantity(FLUX)[s.measures.gdim - 1]), "m/s",
           "|blood flux along the last axis| (z in 3D; the published LDF used √2 times it)",
           requires=(FLUX,)),
)


def gap(s):
    """p_s − p_b [Pa], the pressure difference that closes the vessels."""
    return s.quantity(SOLID_PRESSURE) - s.field("p_b")


def _quantities(parameters, porosity_law: PorosityLaw, permeability_law: PermeabilityLaw
                ) -> tuple[StateQuantity, ...]:
    eps0, k0, mu = parameters["initial_porosity"], parameters["permeability"], parameters["viscosity"]
    factors = [parameters[f"anisotropy_{c}"] for c in "xyz"]

    def mobility(s):
        k = permeability_law(s.quantity(POROSITY), eps0, k0) / mu
        if s.has_quantity(FACTOR):       # only when a selected phase provides it: else the same form
            k = k * s.quantity(FACTOR)
        if all(f == 1.0 for f in factors):
            return k
        gdim = s.measures.gdim
        return k * ufl.as_matrix([[factors[i] if i == j else 0.0 for j in range(gdim)] for i in range(gdim)])

    return (
        StateQuantity(POROSITY, lambda s: porosity_law(gap(s), eps0).value, "-", "vascular porosity ε_b",
                      requires=(SOLID_PRESSURE,)),
        StateQuantity("mixture.vascular_porosity", lambda s: s.quantity(POROSITY), "-", "ε_b",
                      requires=(POROSITY,), overrides=True),
        StateQuantity(DERIVATIVE, lambda s: porosity_law(gap(s), eps0).derivative, "1/Pa",
                      "C_ep = ∂ε_b/∂p_s", requires=(SOLID_PRESSURE,)),
        StateQuantity(MOBILITY, mobility, "m^2/(Pa s)", "k_b/μ_b (tensor if anisotropic)",
                      requires=(POROSITY,), optional=(FACTOR,)),
        StateQuantity(FLUX, lambda s: -s.quantity(MOBILITY) * ufl.grad(s.field("p_b")), "m/s",
                      "blood Darcy flux ε_b(v_b − v_s)", requires=(MOBILITY,)),
    )


def _terms() -> tuple[Term, ...]:
    def blood_mass(s):
        p, q, m = s.field("p_b"), s.test("p_b"), s.measures
        dp = s.quantity(INCREMENT) - (p - s.previous.field("p_b"))
        d = s.quantity(STRAIN) - s.previous.quantity(STRAIN)
        return (s.quantity(DERIVATIVE) * dp / m.dt * q * m.dx
                + ufl.dot(s.quantity(MOBILITY) * ufl.grad(p), ufl.grad(q)) * m.dx
                + s.quantity(POROSITY) * d / m.dt * q * m.dx)

    def into_if(s):
        return ufl.dot(s.quantity(MOBILITY) * ufl.grad(s.field("p_b")), ufl.grad(s.test("p_l"))) * s.measures.dx

    def into_momentum(s):
        return (-s.quantity(POROSITY) * (s.field("p_b") - s.quantity(SOLID_PRESSURE)) * ufl.div(s.test("u"))
                * s.measures.dx)

    return (
        Term("p_b", blood_mass, "blood mass", requires=(DERIVATIVE, INCREMENT, MOBILITY, POROSITY, STRAIN)),
        Term("p_l", into_if, "blood flux in the mixture volume balance", requires=(MOBILITY,)),
        Term("u", into_momentum, "blood pressure on the solid", requires=(POROSITY, SOLID_PRESSURE)),
    )


def _fixed_stress(degree: int, s):
    """(β_i α_j/(K_dr Δt)) p_j q_i for the pairs with p_b, lumped (see
    :mod:`poroframe_builtins.fixed_stress`): with the IF balance as the p_l row, α = β = 1 − ε_b
    for p_l and ε_b for p_b (the C_ep correction of α is left out); the IF phase adds (l, l)."""
    c = coefficient(s)
    if c is None:
        return None
    eb = s.quantity(POROSITY)
    pl, pb, ql, qb = s.trial("p_l"), s.trial("p_b"), s.test("p_l"), s.test("p_b")
    return c * (eb * (1.0 - eb) * (pb * ql + pl * qb) + eb * eb * pb * qb) * lumped(s.measures, degree)


def build(parameters, laws) -> Phase:
    """The vascular phase, whose porosity collapses and reopens with the pressure difference
    between the solid and the blood.

    Unknown: blood pressure p_b [Pa], Lagrange degree 1. Laws (chosen by name in the scenario;
    MODEL.md "State laws"): the vascular porosity ε_b(p_s − p_b) and its slope
    C_ep = ∂ε_b/∂p_s = −∂ε_b/∂p_b (slot ``porosity_law``, contract
    :class:`~poroframe_builtins.laws.contracts.PorosityLaw`: ``arctan`` or ``linear``), and the
    permeability k_b(ε_b) (slot ``permeability_law``, contract
    :class:`~poroframe_builtins.laws.contracts.PermeabilityLaw`: ``power``), times the diagonal
    anisotropy factors (x, y, z), and times the state quantity ``vascular.permeability_factor``
    [-] when a selected phase provides it (e.g. the vascular tone of plugin
    poroframe-vascular-tone; without one the forms are unchanged). Residual terms (test
    functions q_b, q_l, w), MODEL.md "Blood", "IF" and "Momentum"::

        p_b:  ∫ C_ep (Δp_s − Δp_b)/Δt q_b + ∫ (k_b/μ_b)∇p_b·∇q_b + ∫ ε_b (∇·Δu)/Δt q_b
        p_l:  ∫ (k_b/μ_b)∇p_b·∇q_l
        u:   −∫ ε_b (p_b − p_s) ∇·w     (with the solid's −∫ p_s ∇·w: −∫ ((1−ε_b)p_s + ε_b p_b)∇·w)

    For the block solver presets (linear system only): the row combination p_l −= p_b (the p_l
    row becomes the IF balance: the blood flux cancels from it) and the fixed-stress
    preconditioner terms of p_b.

    Δp_s is the state quantity ``interstitium.solid_pressure_increment`` (Δp_l, or
    Δp_l − C_state·Δp_lc with cells). Provides ``vascular.porosity``,
    ``vascular.porosity_derivative``, ``vascular.mobility``, ``vascular.darcy_flux`` and
    overrides ``mixture.vascular_porosity``. Outputs ``eps_b``, ``q_b`` (blood Darcy flux
    [m/s]), ``q_b_norm``, ``q_b_z_abs``.
    """
    return Phase(
        name="vascular",
        fields=(Field("p_b", "Pa", "blood pressure", parameters["degree"]),),
        quantities=_quantities(parameters, laws["porosity_law"], laws["permeability_law"]),
        terms=_terms(),
        initial=(Initial("p_b", parameters["initial_pressure"]),),
        outputs=OUTPUTS,
        parameters=parameters,
        row_combinations=(RowCombination("p_b", "p_l", -1.0, "the p_l row becomes the IF balance "
                                         "(mixture − blood): the blood flux leaves the p_l block"),),
        preconditioner_terms=(Term("p_b", partial(_fixed_stress, parameters["degree"]),
                                   "fixed-stress mass of the blood and its coupling to p_l",
                                   requires=(POROSITY,), optional=(DRAINED,)),),
    )


@hookimpl
def poroframe_register_laws(register):
    for law in (arctan_porosity, linear_porosity, power_permeability):
        register(law.LAW)


@hookimpl
def poroframe_register_phases(register):
    register(PhaseType("vascular", "blood in collapsible micro-vessels (second porous compartment)",
                       PARAMETERS, build, slots=SLOTS))
