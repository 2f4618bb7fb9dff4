"""Phase ``interstitial_fluid``: Darcy flow of the interstitial fluid (IF) in a mono-phasic
interstitium, with incompressible constituents (Biot coefficient 1, no storage).

Unknown: IF pressure p_l [Pa], Lagrange degree 1.

Residual (test function q_l), MODEL.md "IF" without the cell terms::

    ∫ (k_l/μ_l) ∇p_l·∇q_l dΩ + ∫ (∇·u − ∇·u_n)/Δt q_l dΩ = 0

Provides ``interstitium.solid_pressure`` p_s = p_l [Pa] (a cell phase overrides it with
p_l − S_c·p_lc), ``interstitial_fluid.mobility`` k_l/μ_l [m^2/(Pa s)] and
``interstitial_fluid.darcy_flux`` −(k_l/μ_l)∇p_l [m/s]. Requires ``solid.volumetric_strain``.
Unprescribed boundaries are impermeable (natural no-flux condition).
"""

from __future__ import annotations

import ufl

from poroframe.hookspecs import hookimpl
from poroframe.parameter import Parameter
from poroframe.phase import Field, Initial, Law, Output, Phase, PhaseType, Term

PARAMETERS = (
    Parameter("permeability", "m^2", 1e-14, "intrinsic permeability k_l of the interstitium",
              float, 0.0, None, open_minimum=True),
    Parameter("viscosity", "Pa s", 1.0, "dynamic viscosity μ_l of the IF", float, 0.0, None,
              open_minimum=True),
    Parameter("initial_pressure", "Pa", 0.0, "initial IF pressure p_l0", float),
    Parameter("degree", "-", 1, "Lagrange degree of p_l", int, 1, 3),
)
STRAIN = "solid.volumetric_strain"
MOBILITY = "interstitial_fluid.mobility"


def build(parameters, laws) -> Phase:
    mobility = parameters["permeability"] / parameters["viscosity"]

    def mass(state):
        p, q, m = state.field("p_l"), state.test("p_l"), state.measures
        rate = (state.law(STRAIN) - state.previous.law(STRAIN)) / m.dt
        return state.law(MOBILITY) * ufl.dot(ufl.grad(p), ufl.grad(q)) * m.dx + rate * q * m.dx

    return Phase(
        name="interstitial_fluid",
        fields=(Field("p_l", "Pa", "interstitial fluid pressure", parameters["degree"]),),
        laws=(
            Law("interstitium.solid_pressure", lambda s: s.field("p_l"), "Pa",
                "pressure acting on the solid: p_s = p_l in a mono-phasic interstitium"),
            Law(MOBILITY, lambda s: mobility, "m^2/(Pa s)", "hydraulic conductivity k_l/μ_l"),
            Law("interstitial_fluid.darcy_flux",
                lambda s: -s.law(MOBILITY) * ufl.grad(s.field("p_l")), "m/s",
                "Darcy flux of the IF relative to the solid", requires=(MOBILITY,)),
        ),
        terms=(Term("p_l", mass, "∫ (k_l/μ_l)∇p_l·∇q + ∫ ∂(∇·u)/∂t q", requires=(STRAIN, MOBILITY)),),
        initial=(Initial("p_l", parameters["initial_pressure"]),),
        outputs=(
            Output("p_s", lambda s: s.law("interstitium.solid_pressure"), "Pa", "solid pressure",
                   requires=("interstitium.solid_pressure",)),
            Output("q_l", lambda s: s.law("interstitial_fluid.darcy_flux"), "m/s", "IF Darcy flux",
                   requires=("interstitial_fluid.darcy_flux",)),
        ),
        parameters=parameters,
    )


@hookimpl
def poroframe_register_phases(register):
    register(PhaseType("interstitial_fluid", "interstitial fluid, Darcy flow (mono-phasic interstitium)",
                       PARAMETERS, build))
