"""The cells' default saturation law: an arctan of the capillary pressure."""

from __future__ import annotations

import math
from dataclasses import dataclass

import ufl

from poroframe.core import Law, Parameter

from poroframe_builtins.laws.contracts import SATURATION_LAW, Saturation

SCALE = Parameter("capillary_scale", "Pa", 600.0, "pressure scale a of the saturation law", float,
                  0.0, None, open_minimum=True)
PARAMETERS = (SCALE,)


@dataclass(frozen=True)
class ArctanSaturation:
    """S_c = 1 − (2/π)·atan(p_lc/a),  dS_c/dp_lc = −(2/(a π)) / (1 + (p_lc/a)²),
    inverse p_lc = a·tan(π/2·(1 − S_c)).

    S_c is evaluated as (2/π)·atan2(a, p_lc), the same value. Parameter: ``capillary_scale``
    a [Pa], default 600 Pa, a > 0.
    """

    capillary_scale: float

    def __call__(self, capillary_pressure) -> Saturation:
        a, plc = self.capillary_scale, capillary_pressure
        return Saturation((2 / math.pi) * ufl.atan2(a, plc), -(2 / (a * math.pi)) / (1 + (plc / a) ** 2))

    def inverse(self, saturation: float) -> float:
        return self.capillary_scale * math.tan(math.pi / 2 * (1 - saturation))


def build(parameters) -> ArctanSaturation:
    return ArctanSaturation(parameters["capillary_scale"])


LAW = Law(SATURATION_LAW, "arctan", "S_c = 1 − (2/π)·atan(p_lc/a)", PARAMETERS, build)
