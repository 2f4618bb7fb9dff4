"""State laws: resolved in one place, then evaluated lazily through a restricted view.

:func:`resolve_laws` runs at start-up, before any mesh or form exists: it picks one provider per
law name (a declared override wins over the base law), and fails on a missing, duplicated or
circular law, naming the phases involved. :class:`State` is what every ``build`` callable of a
phase receives: it answers only the laws that callable declared in ``requires``.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Iterable, Mapping, Sequence

from poroframe.errors import PluginError
from poroframe.core.phase import Law, Phase


@dataclass(frozen=True)
class Provided:
    """The law chosen for a name and the phase it comes from."""

    law: Law
    phase: str


def _consumers(phases: Sequence[Phase], resolved: Mapping[str, Provided]):
    """(who, requires) for everything that will be built: chosen laws, terms, outputs, ..."""
    for name, provided in resolved.items():
        yield f"law {name!r} of phase {provided.phase!r}", provided.law.requires
    for phase in phases:
        for term in phase.terms:
            yield f"a term of equation {term.equation!r} in phase {phase.name!r}", term.requires
        for output in phase.outputs:
            yield f"output {output.name!r} of phase {phase.name!r}", output.requires
        for var in phase.internal:
            yield f"internal variable {var.name!r} of phase {phase.name!r}", var.requires


def resolve_laws(phases: Sequence[Phase], known_providers: Mapping[str, Iterable[str]] | None = None
                 ) -> Mapping[str, Provided]:
    """Choose one provider per state law and check that every requirement is met.

    Args:
        phases: the selected phases.
        known_providers: optional hint, law name -> phase types that could provide it, used in
            the message for a missing law.

    Raises:
        PluginError: listing every missing, duplicated, ambiguous-override or circular law.
    """
    by_name: dict[str, list[tuple[str, Law]]] = defaultdict(list)
    for phase in phases:
        for law in phase.laws:
            by_name[law.name].append((phase.name, law))

    problems: list[str] = []
    resolved: dict[str, Provided] = {}
    for name, providers in by_name.items():
        base = [p for p, law in providers if not law.overrides]
        over = [(p, law) for p, law in providers if law.overrides]
        if len(base) > 1:
            problems.append(f"state law {name!r} is provided by phases {' and '.join(map(repr, base))}; "
                            "exactly one may provide it, others must declare an override")
        elif len(over) > 1:
            problems.append(f"state law {name!r} is overridden by phases "
                            f"{' and '.join(repr(p) for p, _ in over)}; at most one may override it")
        elif over and not base:
            problems.append(f"phase {over[0][0]!r} overrides state law {name!r}, "
                            "but no selected phase provides it")
        else:
            phase, law = over[0] if over else next((p, l) for p, l in providers if not l.overrides)
            resolved[name] = Provided(law, phase)
    if problems:
        raise PluginError("; ".join(problems))

    for who, requires in _consumers(phases, resolved):
        for name in requires:
            if name not in resolved:
                hint = ""
                if known_providers and known_providers.get(name):
                    hint = f" (provided by phase {', '.join(sorted(known_providers[name]))})"
                problems.append(f"{who} requires state law {name!r}, which no selected phase "
                                f"provides{hint}")
    if problems:
        raise PluginError("; ".join(problems))

    # Circular laws: depth-first search over the chosen laws' requirements.
    WHITE, GREY, BLACK = 0, 1, 2
    colour = dict.fromkeys(resolved, WHITE)

    def visit(name: str, path: list[str]) -> None:
        colour[name] = GREY
        for dep in resolved[name].law.requires:
            if colour[dep] == GREY:
                cycle = path[path.index(dep):] + [dep] if dep in path else [name, dep]
                chain = " -> ".join(f"{n} ({resolved[n].phase})" for n in cycle)
                raise PluginError(f"circular state laws: {chain}")
            if colour[dep] == WHITE:
                visit(dep, path + [dep])
        colour[name] = BLACK

    for name in resolved:
        if colour[name] == WHITE:
            visit(name, [name])
    return MappingProxyType(resolved)


class State:
    """A read-only view of the discrete state for the ``build`` callables of phases.

    ``field(name)`` is the unknown (or internal variable) at the level of this view;
    ``previous`` is the same view at the previous time step; ``law(name)`` builds (once, then
    cached) the resolved law, and is refused for names the caller did not declare.
    """

    def __init__(self, *, fields: Mapping[str, Any], previous_fields: Mapping[str, Any],
                 laws: Mapping[str, Provided], tests: Mapping[str, Any], measures: Any,
                 allowed: frozenset[str] | None = None, level: str = "current",
                 cache: dict | None = None, who: str = "the core"):
        self._fields, self._previous_fields = fields, previous_fields
        self._laws, self._tests, self._measures = laws, tests, measures
        self._allowed, self._level, self._who = allowed, level, who
        self._cache = {} if cache is None else cache

    # --- what phases use -------------------------------------------------------------
    def field(self, name: str):
        try:
            return self._fields[name]
        except KeyError:
            raise PluginError(f"{self._who} asked for field {name!r}; fields present: "
                              f"{', '.join(sorted(self._fields))}") from None

    def has_law(self, name: str) -> bool:
        """Whether law ``name`` is provided in this run (for optional requirements)."""
        return name in self._laws

    def law(self, name: str):
        if self._allowed is not None and name not in self._allowed:
            raise PluginError(f"{self._who} uses state law {name!r} without declaring it in "
                              f"'requires' (declared: {', '.join(sorted(self._allowed)) or 'none'})")
        key = (self._level, name)
        if key not in self._cache:
            provided = self._laws[name]
            view = self._view(provided.law.requires, self._level, f"law {name!r} of phase {provided.phase!r}")
            self._cache[key] = provided.law.build(view)
        return self._cache[key]

    @property
    def previous(self) -> "State":
        if self._level == "previous":
            raise PluginError(f"{self._who} asked for the state before the previous step")
        return State(fields=self._previous_fields, previous_fields=self._previous_fields,
                     laws=self._laws, tests=self._tests, measures=self._measures,
                     allowed=self._allowed, level="previous", cache=self._cache, who=self._who)

    def test(self, name: str):
        return self._tests[name]

    @property
    def measures(self):
        """dx, ds(region), dt, time, x, n, gdim of the run (see :class:`poroframe.fem.problem.Measures`)."""
        return self._measures

    # --- what the core uses ----------------------------------------------------------
    def _view(self, requires: Iterable[str], level: str, who: str) -> "State":
        return State(fields=self._fields if level == "current" else self._previous_fields,
                     previous_fields=self._previous_fields, laws=self._laws, tests=self._tests,
                     measures=self._measures, allowed=frozenset(requires), level=level,
                     cache=self._cache, who=who)

    def restricted(self, requires: Iterable[str], who: str) -> "State":
        """The view handed to one build callable: only its declared laws."""
        return self._view(requires, self._level, who)

