"""State quantities: one provider chosen per name at start-up, then built lazily through
restricted views."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Iterable, Mapping, Sequence

from poroframe.errors import PluginError
from poroframe.core.phase import Phase, StateQuantity


@dataclass(frozen=True)
class Provided:
    """The state quantity chosen for a name and the phase it comes from."""

    quantity: StateQuantity
    phase: str


def _consumers(phases: Sequence[Phase], resolved: Mapping[str, Provided]):
    """(who, requires) for everything that will be built: chosen quantities, terms, outputs, ..."""
    for name, provided in resolved.items():
        yield f"state quantity {name!r} of phase {provided.phase!r}", provided.quantity.requires
    for phase in phases:
        for term in phase.terms:
            yield f"a term of equation {term.equation!r} in phase {phase.name!r}", term.requires
        for output in phase.outputs:
            yield f"output {output.name!r} of phase {phase.name!r}", output.requires
        for var in phase.internal:
            yield f"internal variable {var.name!r} of phase {phase.name!r}", var.requires


def _choose(phases: Sequence[Phase]) -> dict[str, Provided]:
    """One provider per name: the only one, or the one that declares an override."""
    by_name: dict[str, list[tuple[str, StateQuantity]]] = defaultdict(list)
    for phase in phases:
        for quantity in phase.quantities:
            by_name[quantity.name].append((phase.name, quantity))
    problems: list[str] = []
    resolved: dict[str, Provided] = {}
    for name, providers in by_name.items():
        base = [p for p, q in providers if not q.overrides]
        over = [(p, q) for p, q in providers if q.overrides]
        if len(base) > 1:
            problems.append(f"state quantity {name!r} is provided by phases {' and '.join(map(repr, base))}; "
                            "exactly one may provide it, others must declare an override")
        elif len(over) > 1:
            problems.append(f"state quantity {name!r} is overridden by phases "
                            f"{' and '.join(repr(p) for p, _ in over)}; at most one may override it")
        elif over and not base:
            problems.append(f"phase {over[0][0]!r} overrides state quantity {name!r}, "
                            "but no selected phase provides it")
        else:
            phase, quantity = over[0] if over else next((p, q) for p, q in providers if not q.overrides)
            resolved[name] = Provided(quantity, phase)
    if problems:
        raise PluginError("; ".join(problems))
    return resolved


def _check_requirements(phases: Sequence[Phase], resolved: Mapping[str, Provided],
                        known_providers: Mapping[str, Iterable[str]] | None) -> None:
    problems = []
    for who, requires in _consumers(phases, resolved):
        for name in requires:
            if name not in resolved:
                hint = ""
                if known_providers and known_providers.get(name):
                    names = sorted(known_providers[name])
                    hint = (f" (provided by phase {', '.join(names)}): add "
                            f"{' or '.join(f'[phases.{n}]' for n in names)} to the scenario")
                problems.append(f"{who} requires state quantity {name!r}, which no selected phase "
                                f"provides{hint}")
    if problems:
        raise PluginError("; ".join(problems))


def _check_cycles(resolved: Mapping[str, Provided]) -> None:
    """Depth-first search over the chosen quantities' requirements."""
    WHITE, GREY, BLACK = 0, 1, 2
    colour = dict.fromkeys(resolved, WHITE)

    def visit(name: str, path: list[str]) -> None:
        colour[name] = GREY
        quantity = resolved[name].quantity
        for dep in quantity.requires + tuple(n for n in quantity.optional if n in resolved):
            if colour[dep] == GREY:
                cycle = path[path.index(dep):] + [dep] if dep in path else [name, dep]
                chain = " -> ".join(f"{n} ({resolved[n].phase})" for n in cycle)
                raise PluginError(f"circular state quantities: {chain}")
            if colour[dep] == WHITE:
                visit(dep, path + [dep])
        colour[name] = BLACK

    for name in resolved:
        if colour[name] == WHITE:
            visit(name, [name])


def resolve_quantities(phases: Sequence[Phase], known_providers: Mapping[str, Iterable[str]] | None = None
                       ) -> Mapping[str, Provided]:
    """Choose one provider per state quantity and check that every requirement is met.

    Runs at start-up, before any mesh or form exists.

    Args:
        phases: the selected phases.
        known_providers: optional hint, quantity name -> phase types that could provide it, used
            in the message for a missing quantity.

    Raises:
        PluginError: listing every missing, duplicated, ambiguous-override or circular quantity,
            naming the phases involved.
    """
    resolved = _choose(phases)
    _check_requirements(phases, resolved, known_providers)
    _check_cycles(resolved)
    return MappingProxyType(resolved)


resolve_laws = resolve_quantities   # the former name


COMBINED, OLDER = "previous (combined)", "older"   # levels of a multistep scheme's previous view


class State:
    """A read-only view of the discrete state for the ``build`` callables of phases.

    ``field(name)`` is the unknown (or internal variable) at the level of this view;
    ``previous`` is the same view at the previous time step; ``quantity(name)`` builds (once,
    then cached) the resolved state quantity, and is refused for names the caller did not
    declare in ``requires``.

    With ``history`` = (older fields, (a, b)) — a multistep scheme such as BDF2, a and b two
    constants — ``previous`` combines two time levels: ``previous.field(n)`` is
    a·X_n + b·X_{n−1} and ``previous.quantity(n)`` is a·Q(w_n) + b·Q(w_{n−1}) (the quantities
    combined, not Q of the combined fields, so that (Q − previous Q)/Δt stays a second-order
    derivative for a Q nonlinear in the fields). A field given as the same object at both
    levels (an internal variable) is returned as it is (a + b = 1). Without it (backward Euler)
    ``previous`` is the previous level itself, as it always was.
    """

    def __init__(self, *, fields: Mapping[str, Any], previous_fields: Mapping[str, Any],
                 quantities: Mapping[str, Provided] | None = None, tests: Mapping[str, Any],
                 measures: Any, allowed: frozenset[str] | None = None, level: str = "current",
                 cache: dict | None = None, who: str = "the core", laws: Mapping[str, Provided] | None = None,
                 trials: Mapping[str, Any] | None = None, history: tuple[Mapping[str, Any], tuple] | None = None):
        self._fields, self._previous_fields = fields, previous_fields
        self._history = history
        self._trials = trials or {}
        self._quantities = quantities if quantities is not None else (laws or {})   # laws=: former name
        self._tests, self._measures = tests, measures
        self._allowed, self._level, self._who = allowed, level, who
        self._cache = {} if cache is None else cache

    # --- what phases use -------------------------------------------------------------
    def field(self, name: str):
        if self._level == COMBINED:
            return self._combine(self._get(self._previous_fields, name), self._get(self._history[0], name))
        return self._get(self._fields, name)

    def _get(self, fields: Mapping[str, Any], name: str):
        try:
            return fields[name]
        except KeyError:
            raise PluginError(f"{self._who} asked for field {name!r}; fields present: "
                              f"{', '.join(sorted(fields))}") from None

    def _combine(self, at_previous, at_older):
        """a·(value at t_n) + b·(value at t_{n−1}); the value itself if both are the same object."""
        if at_previous is at_older:
            return at_previous
        a, b = self._history[1]
        return a * at_previous + b * at_older

    def has_quantity(self, name: str) -> bool:
        """Whether state quantity ``name`` is provided in this run (for optional requirements)."""
        return name in self._quantities

    def quantity(self, name: str):
        """The state quantity ``name`` at the level of this view (declared in ``requires``)."""
        if self._allowed is not None and name not in self._allowed:
            raise PluginError(f"{self._who} uses state quantity {name!r} without declaring it in "
                              f"'requires' (declared: {', '.join(sorted(self._allowed)) or 'none'})")
        key = (self._level, name)
        if key not in self._cache and self._level == COMBINED:
            self._cache[key] = self._combine(*(self._view(self._allowed, level, self._who).quantity(name)
                                               for level in ("previous", OLDER)))
        if key not in self._cache:
            provided = self._quantities[name]
            q = provided.quantity
            present = tuple(n for n in q.optional if n in self._quantities)
            view = self._view(q.requires + present, self._level,
                              f"state quantity {name!r} of phase {provided.phase!r}")
            self._cache[key] = provided.quantity.build(view)
        return self._cache[key]

    law, has_law = quantity, has_quantity     # the former names

    @property
    def previous(self) -> "State":
        if self._level != "current":
            raise PluginError(f"{self._who} asked for the state before the previous step")
        if self._history is not None:
            return self._view(self._allowed, COMBINED, self._who)
        return State(fields=self._previous_fields, previous_fields=self._previous_fields,
                     quantities=self._quantities, tests=self._tests, measures=self._measures,
                     allowed=self._allowed, level="previous", cache=self._cache, who=self._who,
                     trials=self._trials)

    def test(self, name: str):
        return self._tests[name]

    def trial(self, name: str):
        """The trial function of field ``name`` (for the bilinear preconditioner terms)."""
        try:
            return self._trials[name]
        except KeyError:
            raise PluginError(f"{self._who} asked for the trial function of {name!r}; trial functions "
                              "exist only for preconditioner terms") from None

    def with_trials(self, trials: Mapping[str, Any]) -> "State":
        """This view with the trial functions of the fields (what preconditioner terms build with)."""
        return State(fields=self._fields, previous_fields=self._previous_fields, quantities=self._quantities,
                     tests=self._tests, measures=self._measures, allowed=self._allowed, level=self._level,
                     cache=self._cache, who=self._who, trials=trials, history=self._history)

    @property
    def measures(self):
        """dx, ds(region), dt, time, x, n, gdim of the run (see :class:`poroframe.fem.problem.Measures`)."""
        return self._measures

    # --- what the core uses ----------------------------------------------------------
    def _view(self, requires: Iterable[str], level: str, who: str) -> "State":
        fields = self._fields if level == "current" else (self._history[0] if level == OLDER
                                                          else self._previous_fields)
        return State(fields=fields, previous_fields=self._previous_fields, quantities=self._quantities,
                     tests=self._tests, measures=self._measures,
                     allowed=None if requires is None else frozenset(requires), level=level,
                     cache=self._cache, who=who, trials=self._trials, history=self._history)

    def restricted(self, requires: Iterable[str], who: str) -> "State":
        """The view handed to one build callable: only its declared quantities."""
        return self._view(requires, self._level, who)
