"""The mesh ladder of the phalanx (issue 18), meshing only: generated meshes from the default
sizes (~2k cells) up by refinement levels (each divides the three sizes by 2^(1/3), about twice
the cells) to ≥ 250k cells, with gmsh's default 3-D mesher (``algorithm = "delaunay"``, what
``refinement = k`` alone gives), with ``algorithm = "hxt"``, and with hxt and the probe's rim
refined (``size_edge``); the accuracy of ``target_cells``; the published coarse and refined
meshes for reference.

    bin/fenicsx python3 -m benchmarks.mesh_ladder [--levels 0 1 ... 9] [--rim-ratio 2]
        [--targets 2000 5000 ...] [--max-seconds 300]

Per mesh: cells, vertices, edges, the unknowns of P2/P1/P1 (u, p_l, p_b: 3(V+E) + 2V) and with
oxygen P2/P1/P1/P1 (+ V), the cells in the LDF volume, the cell quality (radius ratio
3·r_in/r_circ, 1 for the regular tetrahedron: minimum and median) and the build time (gmsh
generation and the DOLFINx mesh: what a run pays; for the published meshes, reading them).
A rung whose build takes more than ``--max-seconds`` is the last one. No solves. Writes
``benchmarks/results/mesh_ladder.{md,csv}``.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np
from mpi4py import MPI

from poroframe.core.plugin import load_registry
from poroframe_builtins.geometry import radius_ratio

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
MESHES = ROOT / "data" / "meshes"
COLUMNS = ("mesh", "algorithm", "level", "size_factor", "size_probe_mm", "cells", "ratio", "vertices", "edges",
           "unknowns_u_pl_pb", "unknowns_with_o2", "ldf_cells", "quality_min", "quality_median", "build_s")


def facts(geometry, build_s: float) -> dict:
    """The counts and the quality of a built geometry (serial)."""
    m = geometry.mesh
    m.topology.create_entities(1)
    cells, vertices, edges = (m.topology.index_map(d).size_global for d in (3, 0, 1))
    quality = radius_ratio(m.geometry.x[m.geometry.dofmap])
    return {"cells": cells, "vertices": vertices, "edges": edges,
            "unknowns_u_pl_pb": 3 * (vertices + edges) + 2 * vertices,
            "unknowns_with_o2": 3 * (vertices + edges) + 3 * vertices,
            "ldf_cells": len(geometry.cell_tags.find(geometry.regions["LDF"].tag)),
            "quality_min": round(float(quality.min()), 3), "quality_median": round(float(np.median(quality)), 3),
            "build_s": round(build_s, 2)}


def timed_build(kind, params) -> tuple:
    t0 = time.perf_counter()
    geometry = kind.build(MPI.COMM_SELF, params)
    return geometry, time.perf_counter() - t0


def ladder(phalanx, base: dict, levels, label: str, max_seconds: float) -> list[dict]:
    """One row per refinement level, stopping after a rung slower than ``max_seconds``."""
    rows = []
    for level in levels:
        geometry, seconds = timed_build(phalanx, dict(base, refinement=level))
        f = geometry.facts
        row = dict(mesh=label, algorithm=f["algorithm"], level=level, size_factor=round(f["size_factor"], 4),
                   size_probe_mm=round(f["size_probe"] * 1e3, 4), **facts(geometry, seconds))
        row["ratio"] = round(row["cells"] / rows[-1]["cells"], 3) if rows else ""
        rows.append(row)
        print(label, level, row["cells"], row["build_s"], "s", flush=True)
        if seconds > max_seconds:
            print(f"{label}: level {level} took {seconds:.0f} s > {max_seconds:g} s: the last rung", flush=True)
            break
    return rows


def published(registry) -> list[dict]:
    rows = []
    for name in ("phalanx_coarse", "phalanx_refined"):
        path = MESHES / f"{name}.msh"
        if path.is_file():
            geometry, seconds = timed_build(registry.geometries["file"], {"path": str(path), "dim": 0})
            rows.append(dict(mesh=f"published {name}.msh", algorithm="", level="", size_factor="", size_probe_mm="",
                             ratio="", **facts(geometry, seconds)))
    return rows


def accuracy(phalanx, base: dict, targets) -> list[dict]:
    """target_cells: the cells got, the relative error, the meshings the search needed."""
    rows = []
    for target in targets:
        geometry, seconds = timed_build(phalanx, dict(base, target_cells=target))
        cells = geometry.mesh.topology.index_map(3).size_global
        rows.append({"algorithm": base["algorithm"], "target_cells": target, "cells": cells, "error_pct": round(100 * (cells / target - 1), 1),
                     "size_factor": round(geometry.facts["size_factor"], 4),
                     "meshings": geometry.facts["meshings"], "build_s": round(seconds, 2)})
        print("target", target, cells, rows[-1]["meshings"], flush=True)
    return rows


def table(rows: list[dict], columns) -> list[str]:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    return lines + ["| " + " | ".join(str(r.get(c, "")) for c in columns) + " |" for r in rows]


def _ladder_line(mesh: str, algorithm: str, rungs: list[dict]) -> str:
    ratios = [r["ratio"] for r in rungs if r["ratio"] != ""]
    big = next((r for r in rungs if r["cells"] >= 250_000), None)
    reached = f"level {big['level']} ({big['cells']:,} cells)" if big else "not reached"
    slivers = ", ".join(f"level {r['level']} ({r['quality_min']})" for r in rungs if r["quality_min"] < 0.1)
    ldf = 100 * rungs[-1]["ldf_cells"] / rungs[-1]["cells"]
    return (f"- {mesh}, {algorithm}: {rungs[0]['cells']:,} to {rungs[-1]['cells']:,} cells; cells per rung "
            f"× {min(ratios, default=0):.2f} to × {max(ratios, default=0):.2f} (toward 2 as the sizes shrink); "
            f"≥ 250k cells: {reached}; LDF volume {ldf:.1f} % of the cells (finest); slivers (quality < 0.1): "
            f"{slivers or 'none'}.")


def findings(rows: list[dict], targets: list[dict]) -> list[str]:
    """What the tables say, computed from them."""
    generated = [r for r in rows if r["level"] != ""]
    lines = [_ladder_line(mesh, algorithm, [r for r in generated if (r["mesh"], r["algorithm"]) == (mesh, algorithm)])
             for mesh, algorithm in dict.fromkeys((r["mesh"], r["algorithm"]) for r in generated)]
    lines += [f"- {r['mesh']}: {r['cells']:,} cells, {100 * r['ldf_cells'] / r['cells']:.1f} % in the LDF "
              f"volume, quality ≥ {r['quality_min']}." for r in rows if r["level"] == ""]
    for algorithm in dict.fromkeys(t["algorithm"] for t in targets):
        mine = [t for t in targets if t["algorithm"] == algorithm]
        meshings = [t["meshings"] for t in mine]
        lines.append(f"- `target_cells` ({algorithm}): within ±{max(abs(t['error_pct']) for t in mine):.1f} % "
                     f"over {len(mine)} targets (the search stops inside ±10 %), {min(meshings)}–{max(meshings)} "
                     "meshings each (the first at the given sizes: the cheap probe).")
    return lines


def write(rows: list[dict], targets: list[dict], rim_ratio: float, machine: str) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / "mesh_ladder.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    text = ["# Mesh ladder of the phalanx (meshing only)", "",
            "Generated by `bin/fenicsx python3 -m benchmarks.mesh_ladder` (see its docstring). `level`: "
            "`[geometry] refinement`; the three sizes are the defaults (size_probe 0.5, size_inlet 1.0, "
            "size_far 1.5 mm) × `size_factor` = 2^(-level/3). `ratio`: cells / the previous rung's. "
            f"`rim`: the hxt levels with `size_edge = size_probe / {rim_ratio:g}` (the probe's rim refined). "
            "Unknowns: P2/P1/P1 (u, p_l, p_b) = 3(V+E) + 2V; with oxygen (P1) + V. Quality: radius ratio "
            "3·r_in/r_circ (1: regular tetrahedron). `build_s`: gmsh generation + DOLFINx mesh (published: "
            f"reading), {machine}: compare within this table only.", ""]
    text += ["## Findings", ""] + findings(rows, targets) + ["", "## Meshes", ""]
    text += table(rows, COLUMNS) + ["", "## `target_cells` accuracy", ""]
    text += table(targets, ("algorithm", "target_cells", "cells", "error_pct", "size_factor", "meshings", "build_s"))
    (RESULTS / "mesh_ladder.md").write_text("\n".join(text) + "\n")


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--levels", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("--rim-ratio", type=float, default=2.0, help="size_probe / size_edge of the rim ladder "
                        "(0: no rim ladder)")
    parser.add_argument("--targets", type=int, nargs="*", default=[2000, 5000, 12000, 30000, 80000, 250000])
    parser.add_argument("--max-seconds", type=float, default=300.0)
    parser.add_argument("--machine", default="shared 2-core machine (other jobs running)")
    args = parser.parse_args(argv)
    registry = load_registry()
    phalanx = registry.geometries["phalanx"]
    base = {p.name: p.default for p in phalanx.parameters}
    hxt = dict(base, algorithm="hxt")
    rows = ladder(phalanx, base, args.levels, "generated", args.max_seconds)
    rows += ladder(phalanx, hxt, args.levels, "generated", args.max_seconds)
    if args.rim_ratio:
        rim = dict(hxt, size_edge=base["size_probe"] / args.rim_ratio)
        rows += ladder(phalanx, rim, args.levels, "generated, rim", args.max_seconds)
    rows += published(registry)
    targets = accuracy(phalanx, base, args.targets) + accuracy(phalanx, hxt, args.targets)
    write(rows, targets, args.rim_ratio, args.machine)
    return rows


if __name__ == "__main__":
    main()
