"""Declared parameters: name, unit, default, valid range, description; validation of values."""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from poroframe.errors import PluginError, ScenarioError

REQUIRED = object()  # sentinel default: the scenario must give a value


@dataclass(frozen=True)
class Parameter:
    """A scalar or string parameter a plugin declares.

    Attributes:
        name: key in the scenario table.
        unit: SI unit, e.g. ``"Pa"``, ``"m^2"``, ``"-"``.
        default: value used when the scenario omits the key; :data:`REQUIRED` if none.
        description: one line for the generated reference.
        kind: ``float``, ``int``, ``str``, ``bool`` or ``Path`` (an existing file; relative
            to the scenario file's folder).
        minimum, maximum: bounds (``None`` for unbounded).
        open_minimum, open_maximum: exclude the bound itself (``k > 0`` rather than ``k >= 0``).
        choices: for strings, the allowed values.
    """

    name: str
    unit: str
    default: Any
    description: str
    kind: type = float
    minimum: float | None = None
    maximum: float | None = None
    open_minimum: bool = False
    open_maximum: bool = False
    choices: tuple[str, ...] | None = None

    def allowed(self) -> str:
        """Human-readable statement of the valid values."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind is bool:
            return "true or false"
        if self.kind is Path:
            return ("an existing file (a relative path is taken from the scenario file's folder, "
                    "or from the current folder when given with --set)")
        if self.minimum is None and self.maximum is None:
            return f"any {self.kind.__name__}"
        lo = "-inf" if self.minimum is None else f"{self.minimum:g}"
        hi = "inf" if self.maximum is None else f"{self.maximum:g}"
        left = "(" if self.open_minimum or self.minimum is None else "["
        right = ")" if self.open_maximum or self.maximum is None else "]"
        return f"a {self.kind.__name__} in {left}{lo}, {hi}{right}"

    def example(self) -> Any:
        """The default, or for a required parameter some valid value (for introspection)."""
        if self.default is not REQUIRED:
            return self.default
        if self.choices:
            return self.choices[0]
        lo = self.minimum if self.minimum is not None else (self.maximum - 1 if self.maximum is not None else 0)
        hi = self.maximum if self.maximum is not None else lo + 2
        return self.kind((lo + hi) / 2) if self.kind in (int, float) else self.kind()

    def validate(self, value: Any, source: str, where: str) -> Any:
        """Return ``value`` converted to ``kind``, or raise :class:`ScenarioError`."""
        def bad(why: str) -> ScenarioError:
            unit = f" [{self.unit}]" if self.unit not in ("", "-") else ""
            return ScenarioError(source, where, f"{why}; allowed: {self.allowed()}{unit} "
                                                f"({self.description})")

        if self.kind is bool:
            if not isinstance(value, bool):
                raise bad(f"expected true or false, got {value!r}")
            return value
        if self.kind is Path:
            if value == "" and self.default == "":
                return ""                      # an optional file left out
            if not isinstance(value, str) or not value:
                raise bad(f"expected a file path, got {value!r}")
            path = Path(value).expanduser()
            if not path.is_absolute() and Path(source).is_file():
                path = Path(source).parent / path
            if not path.is_file():
                raise bad(f"no such file {str(path)!r}")
            return str(path)
        if self.kind is str:
            if not isinstance(value, str):
                raise bad(f"expected a string, got {value!r}")
            if self.choices is not None and value not in self.choices:
                raise bad(f"unknown value {value!r}{did_you_mean(value, self.choices)}")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad(f"expected a number, got {value!r}")
        if self.kind is int:
            if isinstance(value, float) and not value.is_integer():
                raise bad(f"expected an integer, got {value!r}")
            value = int(value)
        else:
            value = float(value)
        if not math.isfinite(value):
            raise bad(f"value {value!r} is not finite")
        if self.minimum is not None and (value < self.minimum or (self.open_minimum and value == self.minimum)):
            raise bad(f"value {value!r} is out of range")
        if self.maximum is not None and (value > self.maximum or (self.open_maximum and value == self.maximum)):
            raise bad(f"value {value!r} is out of range")
        return value


def did_you_mean(name: str, options) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``options``, or an empty string."""
    hint = difflib.get_close_matches(name, list(options), n=1)
    return f" (did you mean {hint[0]!r}?)" if hint else ""


def unknown_key(source: str, where: str, key: str, allowed) -> ScenarioError:
    """The error for a key that is not in ``allowed``, with a did-you-mean suggestion."""
    allowed = sorted(allowed)
    listing = ", ".join(allowed) if allowed else "none"
    return ScenarioError(source, where, f"unknown key {key!r}{did_you_mean(key, allowed)}; "
                                        f"allowed keys: {listing}")


def validate_table(parameters: tuple[Parameter, ...], table: Mapping[str, Any], source: str,
                   where: str, extra: tuple[str, ...] = ()) -> Mapping[str, Any]:
    """Validate a TOML table against ``parameters``; fill defaults; reject unknown keys.

    ``extra`` names keys that are handled by the caller and passed through unchanged.
    Returns a read-only mapping.
    """
    by_name = {p.name: p for p in parameters}
    if len(by_name) != len(parameters):        # the second one's value would silently win
        twice = sorted({p.name for p in parameters if sum(q.name == p.name for q in parameters) > 1})
        raise PluginError(f"[{where}]: parameters declared twice: {', '.join(twice)}")
    for key in table:
        if key not in by_name and key not in extra:
            raise unknown_key(source, where, key, list(by_name) + list(extra))
    values: dict[str, Any] = {}
    for p in parameters:
        key_where = f"{where}.{p.name}" if where else p.name
        if p.name in table:
            values[p.name] = p.validate(table[p.name], source, key_where)
        elif p.default is REQUIRED:
            raise ScenarioError(source, key_where, f"missing required key; allowed: {p.allowed()} "
                                                   f"[{p.unit}] ({p.description})")
        else:
            values[p.name] = p.default
    for key in extra:
        if key in table:
            values[key] = table[key]
    return MappingProxyType(values)
