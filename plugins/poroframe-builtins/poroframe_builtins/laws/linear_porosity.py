"""A linear vascular porosity law, floored so that the vessels never close completely."""

from __future__ import annotations

import math
from dataclasses import dataclass

import ufl

from poroframe.core import Law, Parameter

from poroframe_builtins.laws.contracts import POROSITY_LAW, Porosity

COMPRESSIBILITY = Parameter("compressibility", "Pa", 1000.0 * 2 / math.pi,
                            "vessel compressibility K, as written in the porosity law", float,
                            0.0, None, open_minimum=True)
FLOOR = Parameter("porosity_floor", "-", 1e-3, "smallest ε_b/ε_b0", float, 0.0, 1.0,
                  open_minimum=True, open_maximum=True)
PARAMETERS = (COMPRESSIBILITY, FLOOR)


@dataclass(frozen=True)
class LinearPorosity:
    """ε_b = max(ε_b0·(1 − (p_s − p_b)/K), f·ε_b0),
    C_ep = ∂ε_b/∂p_s = −ε_b0/K above the floor, 0 on it.

    Parameters: ``compressibility`` K [Pa], default 1000·2/π ≈ 636.6 Pa, K > 0;
    ``porosity_floor`` f [-], the smallest ε_b/ε_b0, default 1e-3, 0 < f < 1.
    """

    compressibility: float
    porosity_floor: float

    def __call__(self, gap, initial_porosity) -> Porosity:
        K, floor, eps0 = self.compressibility, self.porosity_floor, initial_porosity
        return Porosity(ufl.max_value(eps0 * (1 - gap / K), floor * eps0),
                        ufl.conditional(ufl.gt(eps0 * (1 - gap / K), floor * eps0), -eps0 / K, 0.0))


def build(parameters) -> LinearPorosity:
    return LinearPorosity(parameters["compressibility"], parameters["porosity_floor"])


LAW = Law(POROSITY_LAW, "linear", "ε_b0·(1 − (p_s − p_b)/K), floored at porosity_floor·ε_b0",
          PARAMETERS, build)
