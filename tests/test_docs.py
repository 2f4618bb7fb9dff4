"""The documentation cannot drift from the code: the site builds without warnings, every scenario is
listed in the README, every path the README and docs name exists, every command they show parses."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import ROOT

README = ROOT / "README.md"
PAGES = [README] + sorted((ROOT / "docs").glob("*.md")) + sorted(ROOT.glob("plugins/*/README.md")) \
    + sorted(ROOT.glob("data/*/README.md"))
TOP = ("scenarios", "docs", "benchmarks", "data", "plugins", "poroframe", "tests", "examples", "bin")
GENERATED = ("results/", "benchmarks/results/", "docs/_build", "docs/_generated")


def expand(text: str) -> list[str]:
    """``a{1,2}b`` -> ``[a1b, a2b]`` (shell brace expansion, one level)."""
    m = re.search(r"\{([^{}]*,[^{}]*)\}", text)
    if not m:
        return [text]
    return [x for part in m.group(1).split(",") for x in expand(text[:m.start()] + part + text[m.end():])]


def code_spans(text: str) -> list[str]:
    return re.findall(r"`([^`\n]+)`", text)


def named_paths(page: Path) -> list[str]:
    """Repository paths in code spans: start with a top-level folder, no spaces, no placeholders."""
    found = []
    for span in code_spans(page.read_text(encoding="utf-8")):
        for token in span.split():
            token = token.strip("(),;:'\"").split("=", 1)[-1]
            if not token.startswith(tuple(t + "/" for t in TOP)) or token.startswith(GENERATED):
                continue
            if re.search(r"[*<>]|NAME|NNN|XXX|\.\.\.|/THINGS|\bDIR\b|\bFILE\b", token):
                continue
            found += expand(token.rstrip("/."))
    return found


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_path_named_exists(page):
    missing = [p for p in named_paths(page) if not (ROOT / p).exists()
               and not (ROOT / "plugins" / "poroframe-builtins" / p).exists()]
    assert not missing, f"{page.relative_to(ROOT)} names paths that do not exist: {missing}"


def test_every_scenario_is_listed_in_the_readme():
    listed = {p for span in code_spans(README.read_text(encoding="utf-8")) for t in span.split()
              for p in expand(t)}
    scenarios = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "scenarios").rglob("*.toml"))
    missing = [s for s in scenarios if s not in listed]
    assert not missing, f"scenarios not listed in README.md: {missing}"


def shell_commands(page: Path) -> list[list[str]]:
    """The commands of the page's ``sh`` code blocks, as argument lists (comments dropped)."""
    out = []
    for block in re.findall(r"```(?:sh|bash|console)\n(.*?)```", page.read_text(encoding="utf-8"), re.S):
        for line in block.splitlines():
            line = line.split(" #", 1)[0].strip().rstrip("&").strip()
            if line and not line.startswith("#") and "$" not in line:   # shell variables: a template
                out.append(shlex.split(line.replace("\\", "")))
    return out


def poroframe_commands():
    cases = []
    for page in PAGES:
        for argv in shell_commands(page):
            env = [a for a in argv if re.match(r"^[A-Z_]+=", a)]
            argv = argv[len(env):]
            if argv[:1] == ["bin/fenicsx"]:
                argv = argv[1:]
            if argv[:1] in (["poroframe"], ["make"]) or argv[:2] == ["python3", "-m"] \
                    and len(argv) > 2 and argv[2].startswith("benchmarks."):
                cases.append((page.relative_to(ROOT), tuple(env), tuple(argv)))
    return cases


@pytest.mark.parametrize("page,env,argv", poroframe_commands(), ids=lambda v: " ".join(map(str, v))
                         if isinstance(v, tuple) else str(v))
def test_every_command_shown_parses(page, env, argv):
    where = f"{page}: {' '.join(argv)}"
    if argv[0] == "make":
        targets = re.findall(r"^([a-z-]+):", (ROOT / "Makefile").read_text(), re.M)
        assert all(t in targets for t in argv[1:] if "=" not in t), where
        for e in env:
            key, value = e.split("=", 1)
            if key == "SCENARIO":
                assert (ROOT / value).is_file(), where
        return
    if argv[0] == "python3":
        module = ROOT / argv[2].replace(".", "/")           # a module, or a package run by its __main__
        assert module.with_suffix(".py").is_file() or (module / "__main__.py").is_file(), where
        if (module / "cli.py").is_file():                   # a package's parser: the arguments must parse
            import importlib
            try:
                importlib.import_module(argv[2] + ".cli").parser().parse_args(list(argv[3:]))
            except SystemExit as e:
                pytest.fail(f"{where}: does not parse (exit {e.code})")
        return
    from poroframe.cli import build_parser

    parser = build_parser()
    try:
        args = parser.parse_args(list(argv[1:]))
    except SystemExit as e:
        pytest.fail(f"{where}: does not parse (exit {e.code})")
    scenario = getattr(args, "file", None)
    if argv[1] in ("run", "check") and scenario and not getattr(args, "resume", None):
        sets = [a for s in (getattr(args, "set", None) or []) for a in ("--set", s)]
        p = subprocess.run([sys.executable, "-m", "poroframe.cli", "check", scenario, *sets], cwd=ROOT,
                           capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, f"{where}: poroframe check says {p.stderr.strip()}"


def test_docs_site_builds_without_warnings(tmp_path):
    p = subprocess.run([sys.executable, "-m", "sphinx", "-q", "-W", "--keep-going", "-b", "html",
                        "-d", str(tmp_path / "doctrees"), str(ROOT / "docs"), str(tmp_path / "html")],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-5000:]
    assert (tmp_path / "html" / "_generated" / "scenario_keys.html").is_file()
    assert (tmp_path / "html" / "api.html").is_file()
