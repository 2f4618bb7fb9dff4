"""Laws, the swappable constitutive choices a phase offers through its slots, and their contracts."""

from __future__ import annotations

import dataclasses
import inspect
import re
import typing
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from poroframe.core.parameter import Parameter
from poroframe.errors import PluginError


@dataclass(frozen=True)
class LawSlot:
    """A phase parameter ``key`` whose value names a registered :class:`Law` of ``kind``.

    ``contract`` is a :class:`typing.Protocol` that what the chosen law's ``build`` returns must
    satisfy: its methods (``__call__`` for a callable), with their parameters and return types.
    The core checks it when the phase is built and ``poroframe schema`` prints it. A law kind
    names a choice (``vascular.porosity_law``), never a state quantity.
    """

    key: str
    kind: str
    default: str
    description: str
    contract: type | None = None


@dataclass(frozen=True)
class Law:
    """A swappable constitutive law of ``kind``, selected by ``name`` in a phase's slot.

    ``build(parameters)`` receives the phase's validated table (its own ``parameters``
    included) and returns what the slot's contract describes (for ``solid.stress``: a callable
    ``stress(u)`` -> UFL tensor [Pa]). The law's parameters join the phase's table; one with the
    name of a parameter of the phase or of another of its laws is an error at start-up.
    """

    kind: str
    name: str
    description: str
    parameters: tuple[Parameter, ...]
    build: Callable[[Mapping[str, Any]], Any]

    def __post_init__(self):
        if not (isinstance(self.kind, str) and isinstance(self.name, str) and callable(self.build)):
            raise TypeError(f"Law(kind, name, description, parameters, build) got {self.kind!r}, "
                            f"{self.name!r}, ...: a quantity other phases use by name is a "
                            "poroframe.core.StateQuantity (the old phase.Law)")


# ------------------------------------------------------------------ reading a contract
@dataclass(frozen=True)
class Member:
    """One method of a contract: its parameters (without ``self``), rendered signature, the
    resolved return type and the first paragraph of its docstring."""

    name: str
    parameters: tuple[str, ...]
    signature: str
    returns: Any
    doc: str


def _annotation(value) -> str:
    if value is inspect.Parameter.empty:
        return ""
    return value if isinstance(value, str) else getattr(value, "__name__", repr(value))


def _member(name: str, function) -> Member:
    signature = inspect.signature(function)
    params = list(signature.parameters.values())[1:]                # without self
    text = ", ".join(f"{p.name}: {_annotation(p.annotation)}" if p.annotation is not p.empty
                     else p.name for p in params)
    returns = _annotation(signature.return_annotation)
    try:
        resolved = typing.get_type_hints(function).get("return")
    except Exception:                                               # an unresolvable annotation
        resolved = None
    doc = inspect.getdoc(function) or ""
    return Member(name, tuple(p.name for p in params), f"({text})" + (f" -> {returns}" if returns else ""),
                  resolved, doc.split("\n\n")[0].replace("\n", " "))


def members(contract: type) -> tuple[Member, ...]:
    """The methods a contract protocol declares (``__call__`` and public ones), in order."""
    return tuple(_member(name, value) for name, value in vars(contract).items()
                 if inspect.isfunction(value) and (name == "__call__" or not name.startswith("_")))


_FIELD = re.compile(r"^\s+(\w+):\s*(.*)$")
_UNIT = re.compile(r"\[([^\]]*)\]")


def fields_of(result: type) -> tuple[tuple[str, str, str], ...]:
    """(name, unit, description) of a frozen dataclass result, the units read from the
    ``Attributes:`` section of its docstring (``name: description [unit]``)."""
    described: dict[str, str] = {}
    lines = (result.__doc__ or "").splitlines()
    if any(line.strip() == "Attributes:" for line in lines):
        start = next(i for i, line in enumerate(lines) if line.strip() == "Attributes:")
        current = None
        for line in lines[start + 1:]:
            match = _FIELD.match(line)
            if match and match.group(1) in {f.name for f in dataclasses.fields(result)}:
                current = match.group(1)
                described[current] = match.group(2).strip()
            elif current and line.strip():
                described[current] += " " + line.strip()
    out = []
    for f in dataclasses.fields(result):
        text = described.get(f.name, "")
        units = _UNIT.findall(text)
        unit = units[-1] if units else ""
        out.append((f.name, unit, _UNIT.sub("", text).strip().rstrip(".").strip()))
    return tuple(out)


def _result_type(member: Member):
    return member.returns if dataclasses.is_dataclass(member.returns) else None


# ------------------------------------------------------------------ checking a law against it
def problems(built: Any, contract: type) -> list[str]:
    """What ``built`` (a law's build result) lacks to satisfy ``contract``: missing methods and
    methods that cannot be called with the contract's arguments."""
    out = []
    for m in members(contract):
        target = built if m.name == "__call__" else getattr(built, m.name, None)
        call = f"{'law' if m.name == '__call__' else 'law.' + m.name}({', '.join(m.parameters)})"
        if target is None or not callable(target):
            out.append(f"it has no {call}" if m.name != "__call__" else f"it is not callable as {call}")
            continue
        try:
            inspect.signature(target).bind(*m.parameters)
        except TypeError as e:
            out.append(f"it cannot be called as {call}: {e}")
        except ValueError:                                          # no signature (a builtin)
            pass
    return out


class Checked:
    """What a law's build returned, with the dataclass return types of its contract checked on
    every call (a law that returns a tuple where the slot expects ``Porosity`` fails here,
    naming the law and the slot, rather than deep inside the phase)."""

    def __init__(self, built: Any, results: Mapping[str, type], who: str):
        self._built, self._results, self._who = built, dict(results), who

    def _check(self, name: str, value):
        expected = self._results[name]
        if not isinstance(value, expected):
            call = "law(...)" if name == "__call__" else f"law.{name}(...)"
            fields = ", ".join(f.name for f in dataclasses.fields(expected))
            raise PluginError(f"{self._who}: {call} returned {type(value).__name__}, but the contract "
                              f"returns {expected.__name__}({fields})")
        return value

    def __call__(self, *args, **kwargs):
        value = self._built(*args, **kwargs)
        return self._check("__call__", value) if "__call__" in self._results else value

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        attr = getattr(self._built, name)
        if name in self._results:
            return lambda *args, **kwargs: self._check(name, attr(*args, **kwargs))
        return attr


def build_law(law: Law, slot: LawSlot, phase: str, parameters: Mapping[str, Any]) -> Any:
    """``law.build(parameters)``, checked against ``slot.contract``.

    Raises:
        PluginError: naming the law, the slot and what the built object lacks.
    """
    built = law.build(parameters)
    if slot.contract is None:
        return built
    who = f"law {law.name!r} of kind {law.kind!r} (slot {slot.key!r} of phase {phase!r})"
    missing = problems(built, slot.contract)
    if missing:
        raise PluginError(f"{who} does not satisfy the contract {slot.contract.__name__}: "
                          + "; ".join(missing))
    results = {m.name: _result_type(m) for m in members(slot.contract) if _result_type(m)}
    return Checked(built, results, who) if results else built
