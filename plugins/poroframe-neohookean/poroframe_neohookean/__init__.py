"""A compressible neo-Hookean stress law for poroframe's solid (kind ``solid.stress``).

First Piola–Kirchhoff stress [Pa], with F = I + ∇u, J = det F, C = FᵀF::

    P(u) = μ (F − F⁻ᵀ) + λ ln(J) F⁻ᵀ,    μ = E/(2(1+ν)),  λ = Eν/((1+ν)(1−2ν))

(strain energy ψ = μ/2 (tr C − 3) − μ ln J + λ/2 (ln J)²). It reduces to small-strain linear
elasticity as ∇u → 0. Select it in a scenario with ``[phases.solid] stress_law = "neo_hookean"``.
The solid phase's pore-pressure coupling stays small-strain: this law is meant for large solid
deformation with a drained or slowly draining interstitium.
"""

from __future__ import annotations

import ufl

from poroframe.core.hookspecs import hookimpl
from poroframe.core.parameter import REQUIRED, Parameter
from poroframe.core.phase import ConstitutiveLaw

PARAMETERS = (
    Parameter("E", "Pa", REQUIRED, "Young's modulus (small-strain limit)", float, 0.0, None,
              open_minimum=True),
    Parameter("nu", "-", REQUIRED, "Poisson's ratio (small-strain limit)", float, -1.0, 0.5,
              open_minimum=True, open_maximum=True),
)


def neo_hookean(parameters):
    E, nu = parameters["E"], parameters["nu"]
    mu, lmbda = E / (2 * (1 + nu)), E * nu / ((1 + nu) * (1 - 2 * nu))

    def stress(u):
        F = ufl.Identity(len(u)) + ufl.grad(u)
        F_inv_T = ufl.inv(F).T
        return mu * (F - F_inv_T) + lmbda * ufl.ln(ufl.det(F)) * F_inv_T

    return stress


@hookimpl
def poroframe_register_laws(register):
    register(ConstitutiveLaw(kind="solid.stress", name="neo_hookean",
                             description="compressible neo-Hookean (first Piola-Kirchhoff stress)",
                             parameters=PARAMETERS, build=neo_hookean))
