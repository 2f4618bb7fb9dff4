"""The vascular phase's default porosity law: an arctan collapse of the vessels, positive for any
pressures."""

from __future__ import annotations

import math
from dataclasses import dataclass

import ufl

from poroframe.core import Law, Parameter

from poroframe_builtins.laws.contracts import POROSITY_LAW, Porosity

COMPRESSIBILITY = Parameter("compressibility", "Pa", 1000.0 * 2 / math.pi,
                            "vessel compressibility K, as written in the porosity law", float,
                            0.0, None, open_minimum=True)
PARAMETERS = (COMPRESSIBILITY,)


@dataclass(frozen=True)
class ArctanPorosity:
    """ε_b = ε_b0·(1 − (2/π)·atan((p_s − p_b)/K)),
    C_ep = ∂ε_b/∂p_s = −(2 ε_b0/(π K)) / (1 + ((p_s − p_b)/K)²).

    ε_b is evaluated as ε_b0·(2/π)·atan2(K, p_s − p_b), the same value, which stays positive and
    exact when the vessels are nearly closed (p_s − p_b ≫ K).

    Parameter: ``compressibility`` K [Pa], default 1000·2/π ≈ 636.6 Pa, K > 0: the vessel
    compressibility *as it appears in this formula*. The published column used K = 1000·2/π Pa
    (linearised slope ε_b0/1000 Pa⁻¹); the published phalanx runs used K = 1000·π/2 Pa for the
    value written "K = 10³" in the paper's tables.
    """

    compressibility: float

    def __call__(self, gap, initial_porosity) -> Porosity:
        K, eps0 = self.compressibility, initial_porosity
        return Porosity(eps0 * (2 / math.pi) * ufl.atan2(K, gap),
                        -(2 * eps0 / (math.pi * K)) / (1 + (gap / K) ** 2))


def build(parameters) -> ArctanPorosity:
    return ArctanPorosity(parameters["compressibility"])


LAW = Law(POROSITY_LAW, "arctan", "ε_b0·(1 − (2/π)·atan((p_s − p_b)/K)): positive for any pressures",
          PARAMETERS, build)
