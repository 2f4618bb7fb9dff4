"""Phase ``vascular``: blood in the micro-vessels, a second porous compartment whose porosity
collapses and reopens with the pressure difference between the solid and the blood.

Unknown: blood pressure p_b [Pa], Lagrange degree 1.

State laws (chosen by name in the scenario; MODEL.md "State laws"):
- vascular porosity ε_b(p_s − p_b), slot ``porosity_law`` (kind ``vascular.porosity``):
  ``arctan``: ε_b = ε_b0·(1 − (2/π)·atan((p_s − p_b)/K)), evaluated as ε_b0·(2/π)·atan2(K, p_s − p_b)
  so that it stays positive and exact when the vessels are nearly closed;
  ``linear``: ε_b = ε_b0·(1 − (p_s − p_b)/K), floored at ``porosity_floor``·ε_b0.
  K [Pa] is the vessel compressibility *as it appears in these formulas*. The published column
  used K = 1000·2/π Pa (linearised slope ε_b0/1000 Pa⁻¹); the published phalanx runs used
  K = 1000·π/2 Pa for the value written "K = 10³" in the paper's tables.
  C_ep = ∂ε_b/∂p_s = −∂ε_b/∂p_b.
- permeability, slot ``permeability_law`` (kind ``vascular.permeability``): ``power``:
  k_b = k_b0·max((ε_b/ε_b0)^α, floor), times the diagonal anisotropy factors (x, y, z).

Residual terms (test functions q_b, q_l, w), MODEL.md "Blood", "IF" and "Momentum"::

    p_b:  ∫ C_ep (Δp_s − Δp_b)/Δt q_b + ∫ (k_b/μ_b)∇p_b·∇q_b + ∫ ε_b (∇·Δu)/Δt q_b
    p_l:  ∫ (k_b/μ_b)∇p_b·∇q_l
    u:   −∫ ε_b (p_b − p_s) ∇·w            (with the solid's −∫ p_s ∇·w: −∫ ((1−ε_b)p_s + ε_b p_b)∇·w)

Δp_s is the law ``interstitium.solid_pressure_increment`` (Δp_l, or Δp_l − C_state·Δp_lc with
cells). Provides ``vascular.porosity``, ``vascular.porosity_derivative``, ``vascular.mobility``,
``vascular.darcy_flux`` and overrides ``mixture.vascular_porosity``. Outputs ``eps_b``, ``q_b``
(blood Darcy flux [m/s]).
"""

from __future__ import annotations

import math

import ufl

from poroframe.core.hookspecs import hookimpl
from poroframe.core.parameter import Parameter
from poroframe.core.phase import (ConstitutiveLaw, Field, Initial, Law, LawSlot, Output, Phase,
                             PhaseType, Term)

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
COMPRESSIBILITY = Parameter("compressibility", "Pa", 1000.0 * 2 / math.pi,
                            "vessel compressibility K, as written in the porosity law", float,
                            0.0, None, open_minimum=True)

SOLID_PRESSURE = "interstitium.solid_pressure"
INCREMENT = "interstitium.solid_pressure_increment"
STRAIN = "solid.volumetric_strain"
POROSITY, DERIVATIVE = "vascular.porosity", "vascular.porosity_derivative"
MOBILITY, FLUX = "vascular.mobility", "vascular.darcy_flux"


# ---------------------------------------------------------------- constitutive laws
def arctan_porosity(p):
    K = p["compressibility"]

    def porosity(gap, eps0):          # gap = p_s − p_b [Pa]
        return eps0 * (2 / math.pi) * ufl.atan2(K, gap)

    def derivative(gap, eps0):        # ∂ε_b/∂p_s
        return -(2 * eps0 / (math.pi * K)) / (1 + (gap / K) ** 2)

    return porosity, derivative


def linear_porosity(p):
    K, floor = p["compressibility"], p["porosity_floor"]

    def porosity(gap, eps0):
        return ufl.max_value(eps0 * (1 - gap / K), floor * eps0)

    def derivative(gap, eps0):
        return ufl.conditional(ufl.gt(eps0 * (1 - gap / K), floor * eps0), -eps0 / K, 0.0)

    return porosity, derivative


def power_permeability(p):
    alpha, floor = p["exponent"], p["permeability_floor"]

    def permeability(eps_b, eps0, k0):
        return k0 * ufl.max_value((eps_b / eps0) ** alpha, floor)

    return permeability


# ---------------------------------------------------------------- the phase
def build(parameters, laws) -> Phase:
    porosity_of, derivative_of = laws["porosity_law"]
    permeability_of = laws["permeability_law"]
    eps0, k0, mu = parameters["initial_porosity"], parameters["permeability"], parameters["viscosity"]
    factors = [parameters[f"anisotropy_{c}"] for c in "xyz"]

    def gap(s):
        return s.law(SOLID_PRESSURE) - s.field("p_b")

    def mobility(s):
        k = permeability_of(s.law(POROSITY), eps0, k0) / mu
        if all(f == 1.0 for f in factors):
            return k
        gdim = s.measures.gdim
        return k * ufl.as_matrix([[factors[i] if i == j else 0.0 for j in range(gdim)] for i in range(gdim)])

    def blood_mass(s):
        p, q, m = s.field("p_b"), s.test("p_b"), s.measures
        dp = s.law(INCREMENT) - (p - s.previous.field("p_b"))
        d = s.law(STRAIN) - s.previous.law(STRAIN)
        return (s.law(DERIVATIVE) * dp / m.dt * q * m.dx
                + ufl.dot(s.law(MOBILITY) * ufl.grad(p), ufl.grad(q)) * m.dx
                + s.law(POROSITY) * d / m.dt * q * m.dx)

    def into_if(s):
        return ufl.dot(s.law(MOBILITY) * ufl.grad(s.field("p_b")), ufl.grad(s.test("p_l"))) * s.measures.dx

    def into_momentum(s):
        return -s.law(POROSITY) * (s.field("p_b") - s.law(SOLID_PRESSURE)) * ufl.div(s.test("u")) * s.measures.dx

    return Phase(
        name="vascular",
        fields=(Field("p_b", "Pa", "blood pressure", parameters["degree"]),),
        laws=(
            Law(POROSITY, lambda s: porosity_of(gap(s), eps0), "-", "vascular porosity ε_b",
                requires=(SOLID_PRESSURE,)),
            Law("mixture.vascular_porosity", lambda s: s.law(POROSITY), "-", "ε_b",
                requires=(POROSITY,), overrides=True),
            Law(DERIVATIVE, lambda s: derivative_of(gap(s), eps0), "1/Pa", "C_ep = ∂ε_b/∂p_s",
                requires=(SOLID_PRESSURE,)),
            Law(MOBILITY, mobility, "m^2/(Pa s)", "k_b/μ_b (tensor if anisotropic)",
                requires=(POROSITY,)),
            Law(FLUX, lambda s: -s.law(MOBILITY) * ufl.grad(s.field("p_b")), "m/s",
                "blood Darcy flux ε_b(v_b − v_s)", requires=(MOBILITY,)),
        ),
        terms=(
            Term("p_b", blood_mass, "blood mass", requires=(DERIVATIVE, INCREMENT, MOBILITY, POROSITY, STRAIN)),
            Term("p_l", into_if, "blood flux in the mixture volume balance", requires=(MOBILITY,)),
            Term("u", into_momentum, "blood pressure on the solid", requires=(POROSITY, SOLID_PRESSURE)),
        ),
        initial=(Initial("p_b", parameters["initial_pressure"]),),
        outputs=(
            Output("eps_b", lambda s: s.law(POROSITY), "-", "vascular porosity", requires=(POROSITY,)),
            Output("q_b", lambda s: s.law(FLUX), "m/s", "blood Darcy flux", requires=(FLUX,)),
            Output("q_b_norm", lambda s: ufl.sqrt(ufl.dot(s.law(FLUX), s.law(FLUX))), "m/s",
                   "|ε_b(v_b − v_s)|, whose integral over the LDF volume is the LDF signal",
                   requires=(FLUX,)),
            Output("q_b_z_abs", lambda s: abs(s.law(FLUX)[s.measures.gdim - 1]), "m/s",
                   "|blood flux along the last axis| (z in 3D; the published LDF used √2 times it)",
                   requires=(FLUX,)),
        ),
        parameters=parameters,
    )


@hookimpl
def poroframe_register_laws(register):
    register(ConstitutiveLaw("vascular.porosity", "arctan",
                             "ε_b0·(1 − (2/π)·atan((p_s − p_b)/K)): positive for any pressures",
                             (COMPRESSIBILITY,), arctan_porosity))
    register(ConstitutiveLaw("vascular.porosity", "linear",
                             "ε_b0·(1 − (p_s − p_b)/K), floored at porosity_floor·ε_b0",
                             (COMPRESSIBILITY,
                              Parameter("porosity_floor", "-", 1e-3, "smallest ε_b/ε_b0", float,
                                        0.0, 1.0, open_minimum=True, open_maximum=True)),
                             linear_porosity))
    register(ConstitutiveLaw("vascular.permeability", "power", "k_b0·(ε_b/ε_b0)^α",
                             (Parameter("exponent", "-", 3.0, "exponent α", float, 2.0, 20.0),
                              Parameter("permeability_floor", "-", 1e-12,
                                        "smallest k_b/k_b0 (keeps the blood equation solvable "
                                        "when the vessels close)", float, 0.0, 1.0,
                                        open_minimum=True)),
                             power_permeability))


@hookimpl
def poroframe_register_phases(register):
    register(PhaseType("vascular", "blood in collapsible micro-vessels (second porous compartment)",
                       PARAMETERS, build,
                       slots=(LawSlot("porosity_law", "vascular.porosity", "arctan", "vascular porosity law"),
                              LawSlot("permeability_law", "vascular.permeability", "power",
                                      "vascular permeability law"))))
