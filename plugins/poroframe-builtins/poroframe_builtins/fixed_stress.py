"""What the built-in phases share to build the fixed-stress preconditioner of the block solver
presets (Lee, Mardal & Winther 2017; White, Castelletto & Tchelepi 2016).

The block presets precondition the pressure block with P_ij = J_ij + β_i α_j/(K_dr Δt)·M, a
lumped mass per pair of pressures i, j: α_j is the weight of p_j in the pressure on the solid
(the Biot coefficient of the pressure), β_i the coefficient of ∂(∇·u)/∂t in the balance tested
by q_i, K_dr [Pa] the solid's drained bulk modulus. The solid provides K_dr; each pressure phase
adds its own entries as preconditioner terms. The residual is not touched.
"""

from __future__ import annotations

DRAINED = "solid.drained_bulk_modulus"
VERTEX = {"quadrature_rule": "vertex", "quadrature_degree": 1}


def lumped(measures, degree: int):
    """The measure of a lumped mass matrix for Lagrange ``degree`` (the vertex rule is a lumped
    mass only for degree 1; higher degrees keep the consistent mass)."""
    return measures.dx(metadata=VERTEX) if degree == 1 else measures.dx


def coefficient(state):
    """1/(K_dr Δt) [1/(Pa s)], or None when no phase provides K_dr (the preconditioner terms then
    add nothing)."""
    if not state.has_quantity(DRAINED):
        return None
    return 1.0 / (state.quantity(DRAINED) * state.measures.dt)
