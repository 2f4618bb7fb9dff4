"""How well the command line handles bad input, by input class: cases tried and handled well.

Each case builds a malformed input in a fresh folder (generated from the shipped scenarios and
data by rule — truncations at random points, random bytes, a removed column... — not a fixed set
of files), runs one ``poroframe`` command on it in a subprocess and judges the outcome. A case is
*handled well* when the command exits 2, prints no Python traceback, names the offending file or
key in its message, and creates or changes nothing on disk (its output folder does not appear;
the inputs and any folder the user owns are unchanged).

    bin/fenicsx python3 -m benchmarks.input_boundary [--seed 0] [--out benchmarks/results/input_boundary.md]

``--root`` runs the commands of another checkout (the code under test), e.g. a worktree of an
earlier commit, to compare before and after.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


@dataclass
class Case:
    klass: str
    name: str
    argv: list[str]
    names: list[str]                         # one of these must be in the message
    fresh: list[Path] = field(default_factory=list)     # must not be created
    keep: list[Path] = field(default_factory=list)      # must stay unchanged
    timeout: float = 120.0


def tree_hash(path: Path) -> str:
    h = hashlib.sha256()
    if path.is_file():
        h.update(path.read_bytes())
    elif path.is_dir():
        for p in sorted(path.rglob("*")):
            h.update(str(p.relative_to(path)).encode())
            if p.is_file():
                h.update(p.read_bytes())
    else:
        h.update(b"<absent>")
    return h.hexdigest()


def cli(*args) -> list[str]:
    return [sys.executable, "-m", "poroframe.cli", *map(str, args)]


# ------------------------------------------------------------------------------------ builders
def scenario_text(root: Path, name: str) -> str:
    return (root / "scenarios" / name).read_text()


def with_geometry(text: str, geometry: str) -> str:
    """``text`` with its [geometry] table replaced by ``geometry``."""
    return re.sub(r"\[geometry\]\n(?:(?!\n\[).)*", geometry.strip(), text, count=1, flags=re.S)


def numbers(root: Path, tmp: Path, rng) -> list[Case]:
    base = root / "scenarios" / "terzaghi_column.toml"
    bad = ["nan", "inf", "-inf"]
    keys = ["boundary.top.p_l", "boundary.bottom.u_y", "phases.solid.E", "time.dt",
            "probes.p_bottom.relative_to_time", "solver.petsc.ksp_rtol"]
    cases = []
    for key in keys:
        value = rng.choice(bad)
        out = tmp / f"num_{key.replace('.', '_')}"
        cases.append(Case("numbers (NaN/inf)", f"--set {key}={value}",
                          cli("run", base, "--out", out, "--quiet", "--set", f"{key}={value}"),
                          [key.split(".")[-1]], fresh=[out]))
    text = scenario_text(root, "terzaghi_column.toml")
    for label, new in (("curve point", "points = [[0.0, 0.0], [10.0, nan], [15.0, 200.0]]"),
                       ("curve time", "points = [[0.0, 0.0], [inf, 0.0], [15.0, 200.0]]")):
        path = tmp / f"curve_{label.replace(' ', '_')}.toml"
        path.write_text(re.sub(r"points = \[\[0\.0, 0\.0\], \[10\.0, 0\.0\], \[15\.0, 200\.0\]\]", new, text))
        out = tmp / f"out_{path.stem}"
        cases.append(Case("numbers (NaN/inf)", label, cli("run", path, "--out", out, "--quiet"),
                          ["points", "curves.load"], fresh=[out]))
    path = tmp / "scale_inf.toml"
    path.write_text(text.replace('pressure = "load"', 'pressure = { curve = "load", scale = inf }'))
    out = tmp / "out_scale"
    cases.append(Case("numbers (NaN/inf)", "{curve, scale = inf}", cli("run", path, "--out", out, "--quiet"),
                      ["scale", "pressure"], fresh=[out]))
    return cases


def meshes(root: Path, tmp: Path, rng) -> list[Case]:
    good = (root / "data" / "meshes" / "column.msh")
    if not good.exists():
        good = root.parent / "shared" / "data" / "meshes" / "column.msh"
    raw = good.read_bytes()
    text = scenario_text(root, "terzaghi_column.toml")
    variants = {
        "empty": b"",
        "truncated": raw[: rng.randint(len(raw) // 10, len(raw) * 9 // 10)],
        "truncated in $Nodes": raw[: raw.index(b"$Nodes") + rng.randint(20, 400)],
        "text": ("a text file, not a mesh\n" * rng.randint(1, 50)).encode(),
        "binary": bytes(rng.getrandbits(8) for _ in range(rng.randint(64, 4096))),
        "names without nodes": raw[: raw.index(b"$EndPhysicalNames") + len(b"$EndPhysicalNames\n")],
        "malformed $PhysicalNames": raw.replace(b"$PhysicalNames\n5\n", b"$PhysicalNames\nfive\n", 1)
        if b"$PhysicalNames\n5\n" in raw else re.sub(rb"\$PhysicalNames\n\d+\n", b"$PhysicalNames\nx\n", raw, 1),
        "region missing": raw.replace(b'"top"', b'"lid"', 1),
    }
    cases = []
    for label, data in variants.items():
        mesh = tmp / f"mesh_{label.replace(' ', '_').replace('$', '')}.msh"
        mesh.write_bytes(data)
        path = tmp / f"scenario_{mesh.stem}.toml"
        path.write_text(with_geometry(text, f'[geometry]\nkind = "file"\npath = "{mesh}"\n'))
        out = tmp / f"out_{mesh.stem}"
        cases.append(Case("mesh files", label, cli("run", path, "--out", out, "--quiet"),
                          [mesh.name, "top" if label == "region missing" else mesh.name],
                          fresh=[out], keep=[mesh]))
    path = tmp / "scenario_mesh_dim.toml"
    path.write_text(with_geometry(text, f'[geometry]\nkind = "file"\npath = "{good}"\ndim = 3\n'))
    out = tmp / "out_mesh_dim"
    cases.append(Case("mesh files", "wrong dimension", cli("run", path, "--out", out, "--quiet"),
                      ["dim", good.name], fresh=[out]))
    path = tmp / "scenario_mesh_absent.toml"
    path.write_text(with_geometry(text, f'[geometry]\nkind = "file"\npath = "{tmp / "absent.msh"}"\n'))
    out = tmp / "out_mesh_absent"
    cases.append(Case("mesh files", "no such file", cli("run", path, "--out", out, "--quiet"),
                      ["absent.msh"], fresh=[out]))
    return cases


def petsc(root: Path, tmp: Path, rng) -> list[Case]:
    base = root / "scenarios" / "terzaghi_column.toml"
    cases = []
    for label, item, name in (("unknown option", "solver.petsc.ksp_typo_rtol=1e-3", "ksp_typo_rtol"),
                              ("bad type name", 'solver.petsc.ksp_type="no_such_krylov"', "ksp_type"),
                              ("text for a number", 'solver.petsc.ksp_rtol="abc"', "ksp_rtol"),
                              ("bad PC", 'solver.petsc.pc_type="nope"', "pc_type")):
        out = tmp / f"petsc_{name}"
        cases.append(Case("raw PETSc options", label, cli("run", base, "--out", out, "--quiet", "--set", item),
                          [name], fresh=[out]))
    return cases


def ldf_data(root: Path, tmp: Path, rng) -> list[Case]:
    source = root / "data" / "ldf"
    if not source.exists():
        source = root.parent / "shared" / "data" / "ldf"
    cases = []

    def folder(label: str, change) -> None:
        d = tmp / f"ldf_{re.sub(r'[^a-z]+', '_', label)}"
        shutil.copytree(source, d)
        named = change(d)
        out = tmp / f"out_{d.name}"
        cases.append(Case("experiment data", label, cli("experiment", d, "--out", out), named,
                          fresh=[out], keep=[d]))

    def recording(d: Path) -> Path:
        return sorted(d.glob("subject*.csv"))[rng.randrange(44)]

    def drop_index_column(d):
        lines = (d / "index.csv").read_text().splitlines()
        header = lines[0].split(",")
        k = header.index(rng.choice(["sex", "file", "baseline_pu", "subject"]))
        (d / "index.csv").write_text("\n".join(",".join(v for i, v in enumerate(l.split(",")) if i != k)
                                                for l in lines) + "\n")
        return ["index.csv", header[k]]

    def drop_recording_column(d):
        f = recording(d)
        lines = f.read_text().splitlines()
        f.write_text("\n".join(",".join(l.split(",")[:1] + l.split(",")[2:]) for l in lines) + "\n")
        return [f.name]

    def ragged(d):
        f = recording(d)
        lines = f.read_text().splitlines()
        i = rng.randrange(2, len(lines))
        lines[i] = lines[i] + ",1.0,2.0"
        f.write_text("\n".join(lines) + "\n")
        return [f.name, str(i + 1)]

    def text_value(d):
        f = recording(d)
        lines = f.read_text().splitlines()
        i = rng.randrange(2, len(lines))
        cells = lines[i].split(",")
        cells[2] = "abc"
        lines[i] = ",".join(cells)
        f.write_text("\n".join(lines) + "\n")
        return [f.name, str(i + 1)]

    def empty(d):
        f = recording(d)
        f.write_text("")
        return [f.name]

    def missing(d):
        f = recording(d)
        f.unlink()
        return [f.name]

    def no_index(d):
        (d / "index.csv").unlink()
        return ["index.csv"]

    def one_subject(d):
        lines = (d / "index.csv").read_text().splitlines()
        first = lines[1].split(",")[0]
        (d / "index.csv").write_text("\n".join([lines[0]] + [l for l in lines[1:] if l.split(",")[0] == first][:1]) + "\n")
        return ["index.csv", "subject"]

    def extra_index_column(d):
        lines = (d / "index.csv").read_text().splitlines()
        (d / "index.csv").write_text("\n".join([lines[0] + ",note"] + [l + ",x" for l in lines[1:]]) + "\n")
        return ["index.csv", "note"]

    for label, change in (("index.csv missing", no_index), ("index column missing", drop_index_column),
                          ("extra index column", extra_index_column), ("recording missing", missing),
                          ("recording empty", empty), ("recording column missing", drop_recording_column),
                          ("ragged row", ragged), ("text in a number", text_value),
                          ("too few subjects", one_subject)):
        folder(label, change)
    return cases


STUDY = """[study]
name = "s"
scenario = "{scenario}"
method = "{method}"
samples = 2
seed = 1
jobs = 1
set = ["time.end=20.0", "output.fields=[]", "output.plot=false"]

[parameters.E]
key = "{key}"
minimum = {minimum}
maximum = 1e4

[quantities.p]
probe = "{probe}"
reduce = "mean"
"""


def studies(root: Path, tmp: Path, rng) -> list[Case]:
    scenario = root / "scenarios" / "terzaghi_column.toml"
    good = dict(scenario=scenario, method="study", key="phases.solid.E", minimum=1e3, probe="p_bottom")
    cases = []
    for label, change, names, extra in (
            ("parameter key not in the scenario", {"key": "phases.solid.EE"}, ["EE"], ()),
            ("bounds outside the allowed range", {"key": "phases.solid.nu", "minimum": 0.3}, ["nu"], ()),
            ("quantity not a probe", {"probe": "p_botom"}, ["p_botom"], ()),
            ("unknown method", {"method": "sobolll"}, ["sobolll"], ()),
            ("--only out of range", {}, ["--only"], ("--only", "99999")),
            ("--analyse-only without runs", {}, ["--analyse-only"], ("--analyse-only",))):
        path = tmp / f"study_{re.sub(r'[^a-z]+', '_', label)}.toml"
        path.write_text(STUDY.format(**dict(good, **change)))
        out = tmp / f"out_{path.stem}"
        cases.append(Case("studies and calibrations", label, cli("sensitivity", path, "--out", out, *extra),
                          names, fresh=[out], keep=[path], timeout=180))
    return cases


def setup_run(tmp: Path, *args) -> Path:
    """A results directory the cases start from (a run that must succeed)."""
    p = subprocess.run(cli("run", *args), capture_output=True, text=True, timeout=300, cwd=tmp)
    if p.returncode != 0:
        raise RuntimeError(f"set-up run failed: {' '.join(map(str, args))}\n{p.stderr[-2000:]}")
    return Path(args[args.index("--out") + 1])


def resume(root: Path, tmp: Path, rng) -> list[Case]:
    base = root / "scenarios" / "terzaghi_column.toml"
    done = setup_run(tmp, base, "--out", tmp / "resume_base", "--quiet", "--set", "time.end=20",
                     "--set", "checkpoint.every_steps=10", "--set", "output.fields=[]")
    cases = []
    shapes = {"a list": "[1, 2, 3]", "wrong types": '{"step": "ten", "time": [], "files": 3}',
              "not JSON": "{{{ no", "empty": "", "missing keys": '{"step": 10}'}
    for label, text in shapes.items():
        d = tmp / f"resume_{re.sub(r'[^a-z]+', '_', label)}"
        shutil.copytree(done, d)
        info = d / "run.json"
        info.write_text(info.read_text().replace('"completed"', '"interrupted"'))
        for manifest in d.glob("checkpoints/*/checkpoint.json"):
            manifest.write_text(text)
        cases.append(Case("resume", f"checkpoint.json {label}", cli("run", "--resume", d, "--quiet"),
                          ["checkpoint"], keep=[]))
    d = setup_run(tmp, base, "--out", tmp / "resume_none", "--quiet", "--set", "time.end=5",
                  "--set", "output.fields=[]")
    (d / "run.json").write_text((d / "run.json").read_text().replace('"completed"', '"failed"'))
    cases.append(Case("resume", "no checkpoint", cli("run", "--resume", d, "--quiet"), ["checkpoint"],
                      keep=[d]))
    return cases


def outputs(root: Path, tmp: Path, rng) -> list[Case]:
    base = root / "scenarios" / "terzaghi_column.toml"
    cases = []
    user = tmp / "my_thesis"
    user.mkdir()
    (user / "chapter1.tex").write_text("\\chapter{Intro}\n")
    cases.append(Case("output directories", "--out a folder of the user's",
                      cli("run", base, "--out", user, "--quiet", "--set", "time.end=2"), [str(user.name)],
                      keep=[user]))
    done = setup_run(tmp, base, "--out", tmp / "finished", "--quiet", "--set", "time.end=2",
                     "--set", "output.fields=[]")
    cases.append(Case("output directories", "--out a completed run (no --overwrite)",
                      cli("run", base, "--out", done, "--quiet", "--set", "time.end=2"), ["--overwrite"],
                      keep=[done]))
    cases.append(Case("output directories", "--out ''", cli("run", base, "--out", "", "--quiet"), ["--out"]))
    cases.append(Case("output directories", "metadata.name escapes results/",
                      cli("run", base, "--quiet", "--set", 'metadata.name="../../escaped"'), ["name"],
                      fresh=[tmp.parent / "escaped", Path.cwd().parent / "escaped"]))
    return cases


CLASSES = (numbers, meshes, petsc, ldf_data, studies, resume, outputs)


def judge(case: Case, cwd: Path) -> tuple[bool, str]:
    before = {p: tree_hash(p) for p in case.keep}
    t0 = time.perf_counter()
    try:
        p = subprocess.run(case.argv, capture_output=True, text=True, timeout=case.timeout, cwd=cwd,
                           env=dict(os.environ, PYTHONUNBUFFERED="1"))
    except subprocess.TimeoutExpired:
        return False, f"still running after {case.timeout:.0f} s"
    said = (p.stderr + p.stdout)
    why = []
    if p.returncode != 2:
        why.append(f"exit {p.returncode}")
    if "Traceback" in said:
        why.append("traceback")
    if not any(n.lower() in said.lower() for n in case.names):
        why.append(f"names none of {case.names}")
    if any(f.exists() for f in case.fresh):
        why.append("wrote output")
    if any(tree_hash(k) != before[k] for k in case.keep):
        why.append("changed/deleted a user's file")
    said = said.replace(str(cwd) + "/", "")                  # the case folder: reported relative
    last = [line for line in said.strip().splitlines() if line.strip()][-1:] or [""]
    return not why, ("ok" if not why else ", ".join(why)) + f" ({time.perf_counter() - t0:.1f} s): {last[0][:160]}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=HERE, help="checkout whose scenarios and data to use")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="Markdown table to write")
    parser.add_argument("--only", default="", help="comma-separated classes to run (numbers,meshes,petsc,ldf_data,studies,resume,outputs)")
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    rows, counts = [], defaultdict(lambda: [0, 0])
    with tempfile.TemporaryDirectory(prefix="boundary-") as t:
        tmp = Path(t) / "work"
        tmp.mkdir()
        for make in CLASSES:
            if args.only and make.__name__ not in args.only.split(","):
                continue
            for case in make(args.root.resolve(), tmp, rng):
                ok, why = judge(case, tmp)
                counts[case.klass][0] += 1
                counts[case.klass][1] += ok
                rows.append((case.klass, case.name, ok, why))
                print(f"{'ok ' if ok else 'BAD'} {case.klass:26s} {case.name:40s} {why}", flush=True)
    table = ["| input class | cases tried | handled well |", "|---|---:|---:|"]
    table += [f"| {k} | {n} | {ok} |" for k, (n, ok) in counts.items()]
    total = [sum(v[0] for v in counts.values()), sum(v[1] for v in counts.values())]
    table.append(f"| **all** | **{total[0]}** | **{total[1]}** |")
    detail = ["", "| class | case | handled well | outcome |", "|---|---|---|---|"]
    detail += [f"| {k} | {n} | {'yes' if ok else 'no'} | {w.replace('|', '/')} |" for k, n, ok, w in rows]
    text = "\n".join(table + detail) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
