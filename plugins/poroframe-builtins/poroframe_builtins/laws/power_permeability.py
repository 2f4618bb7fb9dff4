"""The vascular phase's default permeability law: a power of the vascular porosity, floored."""

from __future__ import annotations

from dataclasses import dataclass

import ufl

from poroframe.core import Law, Parameter

from poroframe_builtins.laws.contracts import PERMEABILITY

EXPONENT = Parameter("exponent", "-", 3.0, "exponent α", float, 2.0, 20.0)
FLOOR = Parameter("permeability_floor", "-", 1e-12, "smallest k_b/k_b0 (keeps the blood equation "
                  "solvable when the vessels close)", float, 0.0, 1.0, open_minimum=True)
PARAMETERS = (EXPONENT, FLOOR)


@dataclass(frozen=True)
class PowerPermeability:
    """k_b = k_b0·max((ε_b/ε_b0)^α, f)  [m^2] (the phase multiplies it by its anisotropy factors).

    Parameters: ``exponent`` α [-], default 3, 2 ≤ α ≤ 20; ``permeability_floor`` f [-], the
    smallest k_b/k_b0, default 1e-12, 0 < f ≤ 1 (keeps the blood equation solvable when the
    vessels close).
    """

    exponent: float
    permeability_floor: float

    def __call__(self, porosity, initial_porosity, initial_permeability):
        return initial_permeability * ufl.max_value((porosity / initial_porosity) ** self.exponent,
                                                    self.permeability_floor)


def build(parameters) -> PowerPermeability:
    return PowerPermeability(parameters["exponent"], parameters["permeability_floor"])


LAW = Law(PERMEABILITY, "power", "k_b0·(ε_b/ε_b0)^α", PARAMETERS, build)
