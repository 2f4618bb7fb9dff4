"""Sphinx extension: writes the pages that come from the code into ``docs/_generated/`` when a
build starts — the scenario key reference, the phases' model equations and the examples."""

from __future__ import annotations

import re
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1]
ROOT = DOCS.parent
OUT = DOCS / "_generated"


def _write(path: Path, text: str) -> None:
    """Write only when the text changed (Sphinx then rebuilds only what changed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def scenario_keys(registry) -> str:
    from poroframe.core.schema import reference

    text = reference(registry)
    return text if text.lstrip().startswith("#") else "# Scenario reference\n\n```text\n" + text + "\n```\n"


def phases(registry) -> str:
    import importlib

    lines = ["# The model, phase by phase", "",
             "Each phase plugin states its equations, unknowns and parameters in its module docstring; "
             "this page collects them from the installed plugins (the parameters, with units, defaults "
             "and ranges, are in the [scenario reference](scenario_keys.md)).", ""]
    for name in sorted(registry.phases):
        phase = registry.phases[name]
        module = importlib.import_module(phase.build.__module__)
        lines += [f"## `{name}`", "", phase.description, "",
                  f"Module `{module.__name__}` (plugin `{registry.provider.get(('phase', name), '?')}`):", "",
                  "```text", (module.__doc__ or "(no docstring)").strip(), "```", ""]
    return "\n".join(lines)


_CELL = re.compile(r"^# %%(.*)$", re.M)


def example(path: Path) -> str:
    """A jupytext percent script as a MyST page: markdown cells as text, code cells as code."""
    text = path.read_text(encoding="utf-8")
    if text.startswith("# ---"):
        text = text.split("# ---", 2)[2]
    parts = _CELL.split(text)
    out = []
    for i in range(1, len(parts), 2):
        kind, body = parts[i].strip(), parts[i + 1].strip("\n")
        if kind.startswith("[markdown]"):
            out.append("\n".join(line[2:] if line.startswith("# ") else line.lstrip("#")
                                 for line in body.splitlines()))
        elif body.strip():
            out.append("```python\n" + body.strip() + "\n```")
    out.append(f"\n*Source: `examples/{path.name}` (open it as a notebook with jupytext, or run it "
               f"with `bin/fenicsx python3 examples/{path.name}`).*")
    return "\n\n".join(out) + "\n"


def generate(app) -> None:
    from poroframe.core.plugin import load_registry

    registry = load_registry()
    _write(OUT / "scenario_keys.md", scenario_keys(registry))
    _write(OUT / "phases.md", phases(registry))
    names = []
    for path in sorted((ROOT / "examples").glob("*.py")):
        _write(OUT / "examples" / f"{path.stem}.md", example(path))
        names.append(path.stem)
    _write(OUT / "examples" / "index.md", "# Examples\n\n```{toctree}\n:maxdepth: 1\n\n" + "\n".join(names) + "\n```\n")


def setup(app):
    app.connect("builder-inited", generate)
    return {"parallel_read_safe": True, "version": "1"}
