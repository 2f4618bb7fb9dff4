"""The house as drawn from the code: no import cycles, no package importing a higher layer, and
DOLFINx/PETSc imported only by ``poroframe/fem`` (environment.py reads their versions)."""

from __future__ import annotations

import re

from benchmarks import architecture as arch

DOLFINX = re.compile(r"^\s*(?:import|from)\s+(dolfinx|petsc4py|adios4dolfinx|basix)\b", re.M)


def graph():
    mods = arch.sources()
    known = set(mods)
    return mods, {m: arch.imports_of(m, p, known) for m, p in mods.items()}


def test_no_cycles_and_no_upward_imports():
    mods, g = graph()
    assert arch.cycles(g) == []
    outside = sorted({arch.room(m) for m in mods if arch.layer(m) is None})
    assert outside == [], f"packages outside benchmarks.architecture.LAYERS: {outside}"
    upward = [(m, t) for m, ts in g.items() for t in ts if arch.layer(t) > arch.layer(m)]
    assert upward == []


def test_the_core_never_imports_a_plugin_nor_names_the_ldf_experiment():
    mods, g = graph()
    core = [m for m in mods if m == "poroframe" or m.startswith("poroframe.")]
    assert not [(m, t) for m in core for t in g[m] if not (t == "poroframe" or t.startswith("poroframe."))]
    assert not [m for m in core if re.search(r"\bLDF\b|laser.Doppler", mods[m].read_text())]


def test_only_the_fem_package_imports_dolfinx_or_petsc():
    mods, _ = graph()
    offenders = [m for m, p in mods.items() if m.startswith("poroframe.") and not m.startswith("poroframe.fem")
                 and m != "poroframe.environment" and DOLFINX.search(p.read_text())]
    assert offenders == []


def test_every_module_says_what_it_is_for():
    import ast

    mods, _ = graph()
    missing = [m for m, p in mods.items() if not ast.get_docstring(ast.parse(p.read_text()))]
    assert missing == []
