"""Phase ``cells``: the cells of the interstitium as a wetting fluid phase (biphasic
interstitium), with their own mobility and a much longer time scale than the IF.

Unknown: capillary pressure p_lc = p_l − p_c [Pa], Lagrange degree 1.

Saturation law (slot ``saturation_law``, kind ``cells.saturation``; default ``arctan``):
S_c = 1 − (2/π)·atan(p_lc/a), dS_c/dp_lc = −(2/(aπ))/(1 + (p_lc/a)²); C_state = S_c + p_lc·dS_c/dp_lc,
C_mc = ε·dS_c/dp_lc.

Residual terms (test functions q_c, q_l), MODEL.md "Cells" and "IF"::

    p_lc: ∫ C_mc Δp_lc/Δt q_c + ∫ (k_c/μ_c)∇p_l·∇q_c − ∫ (k_c/μ_c)∇p_lc·∇q_c + ∫ S_c (∇·Δu)/Δt q_c
          [+ ∫ S_c (k_b/μ_b)∇p_b·∇q_c  when a vascular phase is present]
    p_l:  ∫ (k_c/μ_c)∇p_l·∇q_l − ∫ (k_c/μ_c)∇p_lc·∇q_l

Overrides (declared): ``interstitium.solid_pressure`` p_s = p_l − S_c·p_lc,
``interstitium.solid_pressure_increment`` Δp_s = Δp_l − C_state·Δp_lc,
``interstitium.cell_saturation`` S_c, and the initial p_l. Initial state from S_c0:
p_lc0 = a·tan(π/2·(1 − S_c0)), p_l0 = S_c0·p_lc0, so that p_s0 = 0.
Outputs ``S_c``, ``p_c`` = p_l − p_lc.
"""

from __future__ import annotations

import math

import ufl

from poroframe.core.hookspecs import hookimpl
from poroframe.core.parameter import Parameter
from poroframe.core.phase import ConstitutiveLaw, Field, Initial, Law, LawSlot, Output, Phase, PhaseType, Term

PARAMETERS = (
    Parameter("permeability", "m^2", 1e-14, "intrinsic permeability k_c of the cell phase", float,
              0.0, None, open_minimum=True),
    Parameter("viscosity", "Pa s", 1.0, "dynamic viscosity μ_c of the cell phase", float, 0.0, None,
              open_minimum=True),
    Parameter("initial_saturation", "-", 1.0 / 6.0, "initial cell saturation S_c0 = ε^c/ε", float,
              0.0, 1.0, open_minimum=True, open_maximum=True),
    Parameter("degree", "-", 1, "Lagrange degree of p_lc", int, 1, 3),
)
SATURATION, DSATURATION = "cells.saturation", "cells.saturation_derivative"
POROSITY, STRAIN, MOBILITY = "interstitium.porosity", "solid.volumetric_strain", "cells.mobility"
BLOOD_FLUX = "vascular.darcy_flux"


def arctan_saturation(p):
    a = p["capillary_scale"]

    def saturation(plc):
        return (2 / math.pi) * ufl.atan2(a, plc)          # = 1 − (2/π)·atan(plc/a)

    def derivative(plc):
        return -(2 / (a * math.pi)) / (1 + (plc / a) ** 2)

    def inverse(s):                                       # p_lc with S_c(p_lc) = s
        return a * math.tan(math.pi / 2 * (1 - s))

    return saturation, derivative, inverse


def build(parameters, laws) -> Phase:
    saturation, derivative, inverse = laws["saturation_law"]
    mobility = parameters["permeability"] / parameters["viscosity"]
    s0 = parameters["initial_saturation"]
    plc0 = inverse(s0)

    def c_state(s):
        return s.law(SATURATION) + s.field("p_lc") * s.law(DSATURATION)

    def cell_mass(s):
        plc, pl, q, m = s.field("p_lc"), s.field("p_l"), s.test("p_lc"), s.measures
        c_mc = s.law(POROSITY) * s.law(DSATURATION)
        d = s.law(STRAIN) - s.previous.law(STRAIN)
        form = (c_mc * (plc - s.previous.field("p_lc")) / m.dt * q * m.dx
                + s.law(MOBILITY) * ufl.dot(ufl.grad(pl) - ufl.grad(plc), ufl.grad(q)) * m.dx
                + s.law(SATURATION) * d / m.dt * q * m.dx)
        if s.has_law(BLOOD_FLUX):
            form -= s.law(SATURATION) * ufl.dot(s.law(BLOOD_FLUX), ufl.grad(q)) * m.dx
        return form

    def into_if(s):
        grad_pc = ufl.grad(s.field("p_l")) - ufl.grad(s.field("p_lc"))
        return s.law(MOBILITY) * ufl.dot(grad_pc, ufl.grad(s.test("p_l"))) * s.measures.dx

    return Phase(
        name="cells",
        fields=(Field("p_lc", "Pa", "capillary pressure p_l − p_c", parameters["degree"]),),
        laws=(
            Law(SATURATION, lambda s: saturation(s.field("p_lc")), "-", "cell saturation S_c"),
            Law(DSATURATION, lambda s: derivative(s.field("p_lc")), "1/Pa", "dS_c/dp_lc"),
            Law(MOBILITY, lambda s: mobility, "m^2/(Pa s)", "k_c/μ_c"),
            Law("cells.darcy_flux",
                lambda s: -s.law(MOBILITY) * (ufl.grad(s.field("p_l")) - ufl.grad(s.field("p_lc"))),
                "m/s", "Darcy flux of the cells −(k_c/μ_c)∇p_c", requires=(MOBILITY,)),
            Law("interstitium.cell_saturation", lambda s: s.law(SATURATION), "-", "S_c",
                requires=(SATURATION,), overrides=True),
            Law("interstitium.solid_pressure", lambda s: s.field("p_l") - s.law(SATURATION) * s.field("p_lc"),
                "Pa", "p_s = p_l − S_c·p_lc", requires=(SATURATION,), overrides=True),
            Law("interstitium.solid_pressure_increment",
                lambda s: (s.field("p_l") - s.previous.field("p_l"))
                - c_state(s) * (s.field("p_lc") - s.previous.field("p_lc")),
                "Pa", "Δp_s = Δp_l − C_state·Δp_lc", requires=(SATURATION, DSATURATION), overrides=True),
        ),
        terms=(
            Term("p_lc", cell_mass, "cell mass", requires=(POROSITY, DSATURATION, MOBILITY, SATURATION, STRAIN),
                 optional=(BLOOD_FLUX,)),
            Term("p_l", into_if, "cell flux in the mixture volume balance", requires=(MOBILITY,)),
        ),
        initial=(Initial("p_lc", plc0), Initial("p_l", s0 * plc0, overrides=True)),
        outputs=(
            Output("S_c", lambda s: s.law(SATURATION), "-", "cell saturation", requires=(SATURATION,)),
            Output("p_c", lambda s: s.field("p_l") - s.field("p_lc"), "Pa", "cell pressure"),
            Output("q_c", lambda s: s.law("cells.darcy_flux"), "m/s", "cell Darcy flux",
                   requires=("cells.darcy_flux",)),
        ),
        parameters=parameters,
    )


@hookimpl
def poroframe_register_laws(register):
    register(ConstitutiveLaw("cells.saturation", "arctan", "S_c = 1 − (2/π)·atan(p_lc/a)",
                             (Parameter("capillary_scale", "Pa", 600.0, "pressure scale a of the "
                                        "saturation law", float, 0.0, None, open_minimum=True),),
                             arctan_saturation))


@hookimpl
def poroframe_register_phases(register):
    register(PhaseType("cells", "cells as the wetting phase of a biphasic interstitium", PARAMETERS,
                       build, slots=(LawSlot("saturation_law", "cells.saturation", "arctan",
                                             "cell saturation law"),)))
