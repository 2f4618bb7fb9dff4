"""A compressible neo-Hookean stress law for poroframe's solid (law kind ``solid.stress``)."""

from __future__ import annotations

from dataclasses import dataclass

import ufl

from poroframe.core import REQUIRED, Law, Parameter, hookimpl

PARAMETERS = (
    Parameter("E", "Pa", REQUIRED, "Young's modulus (small-strain limit)", float, 0.0, None,
              open_minimum=True),
    Parameter("nu", "-", REQUIRED, "Poisson's ratio (small-strain limit)", float, -1.0, 0.5,
              open_minimum=True, open_maximum=True),
)


@dataclass(frozen=True)
class NeoHookean:
    """First Piola–Kirchhoff stress [Pa], with F = I + ∇u, J = det F, C = FᵀF::

        P(u) = μ (F − F⁻ᵀ) + λ ln(J) F⁻ᵀ,    μ = E/(2(1+ν)),  λ = Eν/((1+ν)(1−2ν))

    (strain energy ψ = μ/2 (tr C − 3) − μ ln J + λ/2 (ln J)²). It reduces to small-strain linear
    elasticity as ∇u → 0. Parameters: ``E`` [Pa], Young's modulus in the small-strain limit,
    required, E > 0; ``nu`` [-], Poisson's ratio, required, −1 < ν < 0.5. Select it with
    ``[phases.solid] stress_law = "neo_hookean"``. The solid phase's pore-pressure coupling stays
    small-strain: this law is meant for large solid deformation with a drained or slowly
    draining interstitium. It satisfies the slot's contract
    (:class:`poroframe_builtins.laws.contracts.StressLaw`): a callable ``stress(u)``.
    """

    mu: float
    lmbda: float

    def __call__(self, u):
        F = ufl.Identity(len(u)) + ufl.grad(u)
        F_inv_T = ufl.inv(F).T
        return self.mu * (F - F_inv_T) + self.lmbda * ufl.ln(ufl.det(F)) * F_inv_T


def neo_hookean(parameters) -> NeoHookean:
    E, nu = parameters["E"], parameters["nu"]
    return NeoHookean(E / (2 * (1 + nu)), E * nu / ((1 + nu) * (1 - 2 * nu)))


LAW = Law(kind="solid.stress", name="neo_hookean",
          description="compressible neo-Hookean (first Piola-Kirchhoff stress)",
          parameters=PARAMETERS, build=neo_hookean)


@hookimpl
def poroframe_register_laws(register):
    register(LAW)
