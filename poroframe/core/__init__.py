"""The physics-free core, whose plugin-facing contract a plugin imports from here
(``from poroframe.core import Phase, Law, ...``)."""

from poroframe.core.geometry import GeometryType, Region
from poroframe.core.hookspecs import hookimpl
from poroframe.core.law import Law, LawSlot
from poroframe.core.parameter import REQUIRED, Parameter
from poroframe.core.phase import (SCALAR, VECTOR, Field, Initial, InternalVariable, NaturalCondition, Output,
                                  Phase, PhaseType, RowCombination, StateQuantity, Term)

__all__ = ["hookimpl", "Parameter", "REQUIRED", "PhaseType", "Phase", "Field", "SCALAR", "VECTOR",
           "StateQuantity", "Term", "NaturalCondition", "Initial", "InternalVariable", "Output", "Law",
           "LawSlot", "GeometryType", "Region", "RowCombination"]
