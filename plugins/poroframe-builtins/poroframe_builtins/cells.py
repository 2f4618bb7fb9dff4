"""Phase ``cells``: the cells of the interstitium as a wetting fluid phase (biphasic interstitium)."""

from __future__ import annotations

import ufl

from poroframe.core import (Field, Initial, LawSlot, Output, Parameter, Phase, PhaseType, RowCombination,
                            StateQuantity, Term, hookimpl)

from poroframe_builtins.laws import arctan_saturation
from poroframe_builtins.laws.contracts import SATURATION_LAW, SaturationLaw

PARAMETERS = (
    Parameter("permeability", "m^2", 1e-14, "intrinsic permeability k_c of the cell phase", float,
              0.0, None, open_minimum=True),
    Parameter("viscosity", "Pa s", 1.0, "dynamic viscosity μ_c of the cell phase", float, 0.0, None,
              open_minimum=True),
    Parameter("initial_saturation", "-", 1.0 / 6.0, "initial cell saturation S_c0 = ε^c/ε", float,
              0.0, 1.0, open_minimum=True, open_maximum=True),
    Parameter("degree", "-", 1, "Lagrange degree of p_lc", int, 1, 3),
)
SLOTS = (LawSlot("saturation_law", SATURATION_LAW, "arctan", "cell saturation law", SaturationLaw),)
SATURATION, DSATURATION = "cells.saturation", "cells.saturation_derivative"
POROSITY, STRAIN, MOBILITY = "interstitium.porosity", "solid.volumetric_strain", "cells.mobility"
BLOOD_FLUX = "vascular.darcy_flux"

OUTPUTS = (
    Output("S_c", lambda s: s.quantity(SATURATION), "-", "cell saturation", requires=(SATURATION,)),
    Output("p_c", lambda s: s.field("p_l") - s.field("p_lc"), "Pa", "cell pressure"),
    Output("q_c", lambda s: s.quantity("cells.darcy_flux"), "m/s", "cell Darcy flux",
           requires=("cells.darcy_flux",)),
)


def c_state(s):
    """C_state = S_c + p_lc·dS_c/dp_lc [-]."""
    return s.quantity(SATURATION) + s.field("p_lc") * s.quantity(DSATURATION)


def _quantities(saturation_law: SaturationLaw, mobility: float) -> tuple[StateQuantity, ...]:
    return (
        StateQuantity(SATURATION, lambda s: saturation_law(s.field("p_lc")).value, "-", "cell saturation S_c"),
        StateQuantity(DSATURATION, lambda s: saturation_law(s.field("p_lc")).derivative, "1/Pa", "dS_c/dp_lc"),
        StateQuantity(MOBILITY, lambda s: mobility, "m^2/(Pa s)", "k_c/μ_c"),
        StateQuantity("cells.darcy_flux",
                      lambda s: -s.quantity(MOBILITY) * (ufl.grad(s.field("p_l")) - ufl.grad(s.field("p_lc"))),
                      "m/s", "Darcy flux of the cells −(k_c/μ_c)∇p_c", requires=(MOBILITY,)),
        StateQuantity("interstitium.cell_saturation", lambda s: s.quantity(SATURATION), "-", "S_c",
                      requires=(SATURATION,), overrides=True),
        StateQuantity("interstitium.solid_pressure",
                      lambda s: s.field("p_l") - s.quantity(SATURATION) * s.field("p_lc"),
                      "Pa", "p_s = p_l − S_c·p_lc", requires=(SATURATION,), overrides=True),
        StateQuantity("interstitium.solid_pressure_increment",
                      lambda s: (s.field("p_l") - s.previous.field("p_l"))
                      - c_state(s) * (s.field("p_lc") - s.previous.field("p_lc")),
                      "Pa", "Δp_s = Δp_l − C_state·Δp_lc", requires=(SATURATION, DSATURATION), overrides=True),
    )


def build(parameters, laws) -> Phase:
    """The cell phase, with its own mobility and a much longer time scale than the IF.

    Unknown: capillary pressure p_lc = p_l − p_c [Pa], Lagrange degree 1. The saturation law
    (slot ``saturation_law``, contract :class:`~poroframe_builtins.laws.contracts.SaturationLaw`,
    default ``arctan``) gives S_c(p_lc) and dS_c/dp_lc; C_state = S_c + p_lc·dS_c/dp_lc,
    C_mc = ε·dS_c/dp_lc. Residual terms (test functions q_c, q_l), MODEL.md "Cells" and "IF"::

        p_lc: ∫ C_mc Δp_lc/Δt q_c + ∫ (k_c/μ_c)∇p_l·∇q_c − ∫ (k_c/μ_c)∇p_lc·∇q_c + ∫ S_c (∇·Δu)/Δt q_c
              [+ ∫ S_c (k_b/μ_b)∇p_b·∇q_c  when a vascular phase is present]
        p_l:  ∫ (k_c/μ_c)∇p_l·∇q_l − ∫ (k_c/μ_c)∇p_lc·∇q_l

    Overrides (declared): ``interstitium.solid_pressure`` p_s = p_l − S_c·p_lc,
    ``interstitium.solid_pressure_increment`` Δp_s = Δp_l − C_state·Δp_lc,
    ``interstitium.cell_saturation`` S_c, and the initial p_l. Initial state from S_c0:
    p_lc0 = inverse(S_c0), p_l0 = S_c0·p_lc0, so that p_s0 = 0. For the block solver presets
    (linear system only): the row combination p_l −= p_lc. Outputs ``S_c``,
    ``p_c`` = p_l − p_lc, ``q_c``.
    """
    saturation_law = laws["saturation_law"]
    mobility = parameters["permeability"] / parameters["viscosity"]
    s0 = parameters["initial_saturation"]
    plc0 = saturation_law.inverse(s0)

    def cell_mass(s):
        plc, pl, q, m = s.field("p_lc"), s.field("p_l"), s.test("p_lc"), s.measures
        c_mc = s.quantity(POROSITY) * s.quantity(DSATURATION)
        d = s.quantity(STRAIN) - s.previous.quantity(STRAIN)
        form = (c_mc * (plc - s.previous.field("p_lc")) / m.dt * q * m.dx
                + s.quantity(MOBILITY) * ufl.dot(ufl.grad(pl) - ufl.grad(plc), ufl.grad(q)) * m.dx
                + s.quantity(SATURATION) * d / m.dt * q * m.dx)
        if s.has_quantity(BLOOD_FLUX):
            form -= s.quantity(SATURATION) * ufl.dot(s.quantity(BLOOD_FLUX), ufl.grad(q)) * m.dx
        return form

    def into_if(s):
        grad_pc = ufl.grad(s.field("p_l")) - ufl.grad(s.field("p_lc"))
        return s.quantity(MOBILITY) * ufl.dot(grad_pc, ufl.grad(s.test("p_l"))) * s.measures.dx

    return Phase(
        name="cells",
        fields=(Field("p_lc", "Pa", "capillary pressure p_l − p_c", parameters["degree"]),),
        quantities=_quantities(saturation_law, mobility),
        terms=(
            Term("p_lc", cell_mass, "cell mass", requires=(POROSITY, DSATURATION, MOBILITY, SATURATION, STRAIN),
                 optional=(BLOOD_FLUX,)),
            Term("p_l", into_if, "cell flux in the mixture volume balance", requires=(MOBILITY,)),
        ),
        initial=(Initial("p_lc", plc0), Initial("p_l", s0 * plc0, overrides=True)),
        outputs=OUTPUTS,
        parameters=parameters,
        row_combinations=(RowCombination("p_lc", "p_l", -1.0, "the cell flux leaves the p_l row "
                                         "(mixture − cells) for the block solver presets"),),
    )


@hookimpl
def poroframe_register_laws(register):
    register(arctan_saturation.LAW)


@hookimpl
def poroframe_register_phases(register):
    register(PhaseType("cells", "cells as the wetting phase of a biphasic interstitium", PARAMETERS,
                       build, slots=SLOTS))
