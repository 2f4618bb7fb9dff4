"""Phase ``solid``: the solid scaffold and the quasi-static momentum balance of the mixture."""

from __future__ import annotations

import ufl

from poroframe.core import (VECTOR, Field, LawSlot, NaturalCondition, Output, Parameter, Phase, PhaseType,
                            StateQuantity, Term, hookimpl)

from poroframe_builtins.fixed_stress import DRAINED
from poroframe_builtins.laws.contracts import STRESS, StressLaw

PARAMETERS = (Parameter("degree", "-", 2, "Lagrange degree of the displacement", int, 1, 4),)
SLOTS = (LawSlot("stress_law", STRESS, "linear_elastic", "effective stress law of the scaffold", StressLaw),)
SOLID_PRESSURE = "interstitium.solid_pressure"


def build(parameters, laws) -> Phase:
    """The solid phase.

    Unknown: displacement u [m], vector Lagrange (degree 2 by default: Taylor–Hood with P1
    pressures). Residual (test function w), MODEL.md "Momentum" with the pore pressure terms
    that the present phases supply::

        ∫ σ_eff(u) : ∇w dΩ − ∫ p_s ∇·w dΩ + ∫_Γp p(t) n·w dΓ = 0

    σ_eff is the chosen stress law (slot ``stress_law``, contract
    :class:`~poroframe_builtins.laws.contracts.StressLaw`; default ``linear_elastic``); p_s [Pa]
    is the state quantity ``interstitium.solid_pressure`` (p_l in a mono-phasic interstitium).
    Other phases add their own momentum terms (e.g. the vascular compartment). Natural
    condition ``pressure`` on a boundary region: traction t = −p(t)·n [Pa]. Provides
    ``solid.volumetric_strain`` = ∇·u [-] and, when the stress law has E and ν,
    ``solid.drained_bulk_modulus`` K_dr = λ + 2μ/d [Pa] (for the fixed-stress preconditioner of
    the block solver presets); output ``stress_eff_trace`` [Pa].
    """
    stress = laws["stress_law"]

    def momentum(state):
        u, w, dx = state.field("u"), state.test("u"), state.measures.dx
        return ufl.inner(stress(u), ufl.grad(w)) * dx - state.quantity(SOLID_PRESSURE) * ufl.div(w) * dx

    def pressure(state, p, ds):
        return p * ufl.dot(state.measures.n, state.test("u")) * ds

    return Phase(
        name="solid",
        fields=(Field("u", "m", "displacement of the solid scaffold", parameters["degree"], VECTOR,
                      moves_mesh=True),),
        quantities=(StateQuantity("solid.volumetric_strain", lambda s: ufl.div(s.field("u")), "-",
                                  "volumetric strain ∇·u"),) + _drained(parameters),
        terms=(Term("u", momentum, "∫ σ_eff(u):∇w − ∫ p_s ∇·w", requires=(SOLID_PRESSURE,)),),
        natural_conditions=(NaturalCondition("pressure", "u", "Pa", "normal pressure p: traction "
                                             "t = −p·n on the region", pressure),),
        outputs=(Output("stress_eff_trace", lambda s: ufl.tr(stress(s.field("u"))), "Pa",
                        "trace of the effective stress"),),
        parameters=parameters,
    )


def _drained(parameters) -> tuple[StateQuantity, ...]:
    """K_dr = λ + 2μ/d [Pa] from the stress law's E [Pa] and ν [-] (small-strain limit), for the
    fixed-stress preconditioner of the block solver presets; none for a law without them."""
    if "E" not in parameters or "nu" not in parameters:
        return ()
    E, nu = parameters["E"], parameters["nu"]
    mu, lmbda = E / (2.0 * (1.0 + nu)), E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    return (StateQuantity(DRAINED, lambda s: lmbda + 2.0 * mu / s.measures.gdim, "Pa",
                          "drained bulk modulus K_dr = λ + 2μ/d (preconditioner of the block presets)"),)


@hookimpl
def poroframe_register_phases(register):
    register(PhaseType("solid", "solid scaffold, quasi-static momentum balance of the mixture",
                       PARAMETERS, build, slots=SLOTS))
