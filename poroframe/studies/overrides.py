"""The ``--set TABLE.KEY=VALUE`` overrides a study gives each run of its scenario."""

from __future__ import annotations

from typing import Any, Mapping, Sequence

from poroframe.core import scenario as sc
from poroframe.errors import ScenarioError


def literal(value: Any) -> str:
    """``value`` as a TOML literal (a float as its repr, a table inline)."""
    return sc.toml_value(value)


def override(key: str, value: Any) -> str:
    """The override ``key=VALUE`` of one dotted scenario key."""
    return f"{key}={literal(value)}"


def at_point(sets: Sequence[str], ranges, values: Sequence[float]) -> list[str]:
    """The study's own overrides ``sets``, then each parameter range's key at its value."""
    return list(sets) + [override(r.key, float(v)) for r, v in zip(ranges, values)]


def set_list(table: Mapping[str, Any], source: str, where: str, key: str = "set") -> tuple[str, ...]:
    """A study table's ``set`` list (or another list of overrides, ``key``), checked:
    ``TABLE.KEY=VALUE`` strings."""
    sets = table.get(key, [])
    if not isinstance(sets, list) or not all(isinstance(s, str) and "=" in s for s in sets):
        raise ScenarioError(source, f"{where}.{key}", "expected a list of \"TABLE.KEY=VALUE\" strings")
    return tuple(sets)
