"""The phase contract: the plain data a phase plugin declares (a PhaseType) and contributes to a
run (a Phase)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from poroframe.core.law import Law, LawSlot
from poroframe.core.parameter import Parameter

ConstitutiveLaw = Law   # the former name of a law (a state quantity was then called "Law")

SCALAR, VECTOR = "scalar", "vector"
COMPONENTS = ("x", "y", "z")


@dataclass(frozen=True)
class Field:
    """An unknown a phase adds to the mixed problem.

    Attributes:
        name: unique across phases, e.g. ``"u"``, ``"p_l"``; also the equation name of the
            residual terms tested with its test function.
        unit: SI unit of the unknown.
        degree: Lagrange degree.
        shape: ``"scalar"`` or ``"vector"`` (one component per space dimension).
        family: basix family name.
        moves_mesh: with ``[geometry] motion = "updated"`` the mesh is moved by this field's
            increment after each step (a displacement) [m].
    """

    name: str
    unit: str
    description: str
    degree: int = 1
    shape: str = SCALAR
    family: str = "Lagrange"
    moves_mesh: bool = False


@dataclass(frozen=True)
class StateQuantity:
    """A named state quantity: a UFL expression that phases share by name.

    ``build(state)`` returns the expression; ``state`` (a :class:`poroframe.core.state.State`)
    answers ``field``, ``quantity`` (only for the names in ``requires``), ``previous``, ``test``
    and ``measures``. ``overrides`` declares that this quantity replaces another phase's of the
    same name (e.g. the cells redefine the solid pressure); without it, two providers of one
    name are an error. A quantity's name is never the kind of a law. ``optional`` (as for
    :class:`Term`): the quantities it uses when some selected phase provides them
    (``state.has_quantity(name)`` tells); their absence is not an error.
    """

    name: str
    build: Callable[[Any], Any]
    unit: str
    description: str
    requires: tuple[str, ...] = ()
    overrides: bool = False
    optional: tuple[str, ...] = ()


@dataclass(frozen=True)
class Term:
    """A residual term ``build(state) -> ufl.Form`` of the equation tested by field ``equation``.

    ``requires`` names the state quantities it uses; ``optional`` those it uses when some
    selected phase provides them (``state.has_quantity(name)`` tells); their absence is not an
    error.
    """

    equation: str
    build: Callable[[Any], Any]
    description: str
    requires: tuple[str, ...] = ()
    optional: tuple[str, ...] = ()


@dataclass(frozen=True)
class RowCombination:
    """For the linear solves only: equation ``source`` is also tested with ``factor`` times the
    test function of ``target`` (the test-function substitution q_source -> q_source +
    factor·q_target), so that the ``target`` row of the linear system becomes target +
    factor·source. A constant, invertible row operation: the Newton iterates do not change, but
    a block preconditioner sees better blocks (e.g. the interstitial-fluid balance = mixture −
    blood as the p_l row, instead of the mixture balance whose p_l block the blood flux makes
    indefinite). Used by the solver presets that ask for it (``fieldsplit``); both fields must
    have the same element.
    """

    source: str
    target: str
    factor: float
    description: str


@dataclass(frozen=True)
class NaturalCondition:
    """A boundary condition that enters the weak form (a traction, a flux).

    The scenario writes ``[boundary.REGION] NAME = value``; the core turns the value (number or
    curve) into a time-dependent constant ``g`` and adds ``build(state, g, ds_region)`` to the
    residual.
    """

    name: str
    equation: str
    unit: str
    description: str
    build: Callable[[Any, Any, Any], Any]


@dataclass(frozen=True)
class Initial:
    """Initial value of a field [its unit], a constant. ``overrides`` as for :class:`StateQuantity`."""

    field: str
    value: float
    overrides: bool = False


@dataclass(frozen=True)
class InternalVariable:
    """A variable stored between steps and updated after each converged step.

    During a step ``state.field(name)`` is the value after the previous step; after the step the
    core interpolates ``update(state)`` (built with the new unknowns) into it. Discretised as
    discontinuous Lagrange of ``degree``. ``quantity`` is the state quantity through which the
    phase exposes it: the core creates the variable only when that quantity (or the variable
    itself, as a probe or output) is used by the run, so a scene pays for no internal state it
    does not need.
    """

    name: str
    unit: str
    description: str
    initial: float
    update: Callable[[Any], Any]
    quantity: str
    requires: tuple[str, ...] = ()
    degree: int = 0


@dataclass(frozen=True)
class Output:
    """A named output for probes and field output, built from the state.

    ``requires`` names the state quantities it uses. ``rate``: the output is a rate over the
    step that uses the previous state (a storage term of a balance); its probes are evaluated
    after the solve and before the state advances (same mesh, same previous state as the
    residual), so that balances close to the Newton tolerance.
    ``quadrature``: form metadata for the integrals of its probes (e.g. the vertex rule of a
    lumped term), so that they integrate exactly as the residual does.
    """

    name: str
    build: Callable[[Any], Any]
    unit: str
    description: str
    requires: tuple[str, ...] = ()
    rate: bool = False
    quadrature: Mapping[str, Any] | None = None


@dataclass(frozen=True)
class Phase:
    """What one selected phase contributes to a run (built from validated parameters)."""

    name: str
    fields: tuple[Field, ...] = ()
    quantities: tuple[StateQuantity, ...] = ()
    terms: tuple[Term, ...] = ()
    natural_conditions: tuple[NaturalCondition, ...] = ()
    initial: tuple[Initial, ...] = ()
    internal: tuple[InternalVariable, ...] = ()
    outputs: tuple[Output, ...] = ()
    parameters: Mapping[str, Any] = field(default_factory=dict)
    row_combinations: tuple[RowCombination, ...] = ()
    """how the phase's equations are combined in the linear system (see :class:`RowCombination`)"""
    preconditioner_terms: tuple[Term, ...] = ()
    """bilinear forms ``build(state)`` (with ``state.trial(name)``) added to the Jacobian to make
    the preconditioning matrix of the block presets (e.g. the fixed-stress mass of a pressure)"""


@dataclass(frozen=True)
class PhaseType:
    """What a plugin registers: ``build(parameters, laws) -> Phase``.

    Once the scenario is validated the core calls ``build`` with the phase's ``parameters``
    (plus the chosen laws' own parameters) and ``laws``, which maps each slot key to what the
    chosen :class:`Law`'s ``build`` returned (checked against the slot's contract). The
    :class:`Phase` it returns is plain data: fields, state quantities (provided, and required
    by each build callable), residual terms, natural conditions, initial values, internal
    variables and outputs. Nothing here touches DOLFINx: the UFL is built later by the core,
    through the ``build`` callables, each of which receives a
    :class:`poroframe.core.state.State` restricted to the quantities it declared in
    ``requires``.
    """

    name: str
    description: str
    parameters: tuple[Parameter, ...]
    build: Callable[[Mapping[str, Any], Mapping[str, Any]], Phase]
    slots: tuple[LawSlot, ...] = ()
    check: Callable[[Mapping[str, Any]], list[tuple[str, str]]] = lambda parameters: []
    """``check(parameters)`` -> [(key, what is wrong)] for constraints between parameters."""

