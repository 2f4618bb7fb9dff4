"""The space–time driver's modules (benchmarks/space_time/): each listed once, each importing only
the modules listed before it, so that the package has no cycle and each layer reads alone."""

import ast
from pathlib import Path

from benchmarks import space_time

PACKAGE = Path(space_time.__file__).parent


def relative_imports(path: Path) -> set[str]:
    return {node.module for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module}


def test_every_module_is_listed_once():
    files = {p.stem for p in PACKAGE.glob("*.py")} - {"__init__", "__main__"}
    assert sorted(space_time.MODULES) == sorted(files)
    assert len(set(space_time.MODULES)) == len(space_time.MODULES)


def test_each_module_imports_only_the_modules_above_it():
    order = {m: i for i, m in enumerate(space_time.MODULES)}
    upward = [(m, dep) for m in space_time.MODULES for dep in relative_imports(PACKAGE / f"{m}.py")
              if order[dep] >= order[m]]
    assert upward == []
    assert relative_imports(PACKAGE / "report.py") >= {"analysis", "convergence"}    # the check sees imports
