"""The solid's default stress law: small-strain isotropic linear elasticity."""

from __future__ import annotations

from dataclasses import dataclass

import ufl

from poroframe.core import REQUIRED, Law, Parameter

from poroframe_builtins.laws.contracts import STRESS

YOUNG = Parameter("E", "Pa", REQUIRED, "Young's modulus of the drained solid", float, 0.0, None,
                  open_minimum=True)
POISSON = Parameter("nu", "-", REQUIRED, "Poisson's ratio of the drained solid", float, -1.0, 0.5,
                    open_minimum=True, open_maximum=True)
PARAMETERS = (YOUNG, POISSON)


def lame(E: float, nu: float) -> tuple[float, float]:
    """(μ, λ) [Pa] from Young's modulus E [Pa] and Poisson's ratio ν [-]."""
    return E / (2.0 * (1.0 + nu)), E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))


@dataclass(frozen=True)
class LinearElastic:
    """σ_eff(u) = 2 μ ε(u) + λ tr(ε(u)) I  [Pa],  ε(u) = sym(∇u),
    μ = E / (2 (1 + ν)),  λ = E ν / ((1 + ν)(1 − 2ν)).

    Parameters: ``E`` [Pa], Young's modulus of the drained solid, required, E > 0;
    ``nu`` [-], its Poisson's ratio, required, −1 < ν < 0.5.
    """

    mu: float
    lmbda: float

    def __call__(self, u):
        eps = ufl.sym(ufl.grad(u))
        return 2.0 * self.mu * eps + self.lmbda * ufl.tr(eps) * ufl.Identity(len(u))


def build(parameters) -> LinearElastic:
    return LinearElastic(*lame(parameters["E"], parameters["nu"]))


LAW = Law(STRESS, "linear_elastic", "small-strain isotropic linear elasticity (Lamé from E, ν)",
          PARAMETERS, build)
