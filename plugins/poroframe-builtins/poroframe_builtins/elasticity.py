"""Small-strain linear elasticity, the default stress law of the solid (kind ``solid.stress``).

    σ_eff(u) = 2 μ ε(u) + λ tr(ε(u)) I,   ε(u) = sym(∇u),
    μ = E / (2 (1 + ν)),   λ = E ν / ((1 + ν)(1 − 2ν))    [Pa]
"""

from __future__ import annotations

import ufl

from poroframe.core.hookspecs import hookimpl
from poroframe.core.parameter import REQUIRED, Parameter
from poroframe.core.phase import ConstitutiveLaw

YOUNG = Parameter("E", "Pa", REQUIRED, "Young's modulus of the drained solid", float, 0.0, None,
                  open_minimum=True)
POISSON = Parameter("nu", "-", REQUIRED, "Poisson's ratio of the drained solid", float, -1.0, 0.5,
                    open_minimum=True, open_maximum=True)


def lame(E: float, nu: float) -> tuple[float, float]:
    """(μ, λ) [Pa] from Young's modulus E [Pa] and Poisson's ratio ν [-]."""
    return E / (2.0 * (1.0 + nu)), E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))


def linear_elastic(parameters):
    mu, lmbda = lame(parameters["E"], parameters["nu"])

    def stress(u):
        eps = ufl.sym(ufl.grad(u))
        return 2.0 * mu * eps + lmbda * ufl.tr(eps) * ufl.Identity(len(u))

    return stress


@hookimpl
def poroframe_register_laws(register):
    register(ConstitutiveLaw(kind="solid.stress", name="linear_elastic",
                             description="small-strain isotropic linear elasticity (Lamé from E, ν)",
                             parameters=(YOUNG, POISSON), build=linear_elastic))
