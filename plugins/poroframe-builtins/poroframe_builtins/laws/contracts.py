"""The contracts of the built-in phases' law slots: what the chosen law's build must return."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from ufl.core.expr import Expr

STRESS = "solid.stress"                      # the solid's stress_law
POROSITY_LAW = "vascular.porosity_law"       # the vascular phase's porosity_law
PERMEABILITY = "vascular.permeability"       # the vascular phase's permeability_law
SATURATION_LAW = "cells.saturation_law"      # the cells' saturation_law


class StressLaw(Protocol):
    """The solid's effective stress law: a callable of the displacement."""

    def __call__(self, u: Expr) -> Expr:
        """σ_eff(u): the effective stress tensor [Pa] of the displacement u [m]."""


@dataclass(frozen=True)
class Porosity:
    """The vascular porosity at a pressure gap p_s − p_b, and its slope.

    Attributes:
        value: vascular porosity ε_b [-].
        derivative: C_ep = ∂ε_b/∂p_s = −∂ε_b/∂p_b [1/Pa].
    """

    value: Expr
    derivative: Expr


class PorosityLaw(Protocol):
    """The vascular porosity law: ε_b and its slope from the pressure gap between solid and blood."""

    def __call__(self, gap: Expr, initial_porosity: float) -> Porosity:
        """ε_b and C_ep at the gap p_s − p_b [Pa], for the initial porosity ε_b0 [-]."""


class PermeabilityLaw(Protocol):
    """The vascular permeability law: k_b from the vascular porosity."""

    def __call__(self, porosity: Expr, initial_porosity: float, initial_permeability: float) -> Expr:
        """k_b [m^2] at the vascular porosity ε_b [-], from ε_b0 [-] and k_b0 [m^2] (positive)."""


@dataclass(frozen=True)
class Saturation:
    """The cell saturation at a capillary pressure, and its slope.

    Attributes:
        value: cell saturation S_c [-].
        derivative: dS_c/dp_lc [1/Pa].
    """

    value: Expr
    derivative: Expr


class SaturationLaw(Protocol):
    """The cells' saturation law: S_c and its slope from the capillary pressure, and its inverse."""

    def __call__(self, capillary_pressure: Expr) -> Saturation:
        """S_c and dS_c/dp_lc at the capillary pressure p_lc = p_l − p_c [Pa]."""

    def inverse(self, saturation: float) -> float:
        """The capillary pressure p_lc [Pa] at which S_c equals ``saturation`` [-] (initial state)."""
