"""Geometry kinds ``column`` (the confined-compression column of MODEL.md scenario A, generated
with gmsh) and ``file`` (any gmsh ``.msh`` with physical names); and what generated geometries share:
gmsh in a ``with`` block, the size factor of a refinement level or of a target cell count, and the
facts a generator reports of the mesh it built."""

from __future__ import annotations

import dataclasses

import math
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping

from poroframe.errors import ScenarioError
from poroframe.core import msh
from poroframe.core.geometry import Geometry, GeometryType, Region
from poroframe.fem import from_gmsh_model
from poroframe.core.hookspecs import hookimpl
from poroframe.core.parameter import REQUIRED, Parameter

COLUMN_REGIONS = MappingProxyType({
    "bottom": Region("bottom", 1, 1), "left": Region("left", 1, 2), "right": Region("right", 1, 3),
    "top": Region("top", 1, 4), "Column": Region("Column", 2, 100)})

COLUMN = (
    Parameter("height", "m", 100e-6, "height of the column", float, 0.0, None, open_minimum=True),
    Parameter("width", "m", 20e-6, "width of the column", float, 0.0, None, open_minimum=True),
    Parameter("cells_y", "-", 20, "cells along the height", int, 1, 10000),
    Parameter("cells_x", "-", 2, "cells along the width", int, 1, 10000),
)
FILE = (
    Parameter("path", "-", REQUIRED, "gmsh .msh file with physical names", Path),
    Parameter("dim", "-", 0, "space dimension (0: the highest dimension of its physical groups)",
              int, 0, 3),
)


class Gmsh:
    """gmsh initialised for the duration of a ``with`` block (and finalised if we started it)."""

    def __enter__(self):
        import gmsh

        self.gmsh, self.started = gmsh, not gmsh.isInitialized()
        if self.started:
            gmsh.initialize(interruptible=False)
        gmsh.option.setNumber("General.Terminal", 0)
        return gmsh

    def __exit__(self, *exc):
        if self.started:
            self.gmsh.finalize()
        else:
            self.gmsh.clear()


def with_facts(geometry: Geometry, facts: Mapping[str, Any]) -> Geometry:
    """``geometry`` with the generator's ``facts`` (see :class:`poroframe.core.geometry.Geometry`)."""
    return dataclasses.replace(geometry, facts=MappingProxyType(dict(facts)))


def refinement_factor(level: int, dim: int = 3) -> float:
    """The size factor of refinement ``level``: sizes divided by 2^(level/dim), so that a mesh
    of ``dim`` dimensions has about 2^level times the cells (exactly 1.0 at level 0)."""
    return 1.0 if level == 0 else 2.0 ** (-level / dim)


def search_factor(count: Callable[[float], int], target: int, exponent: float, tolerance: float = 0.1,
                  tries: int = 5) -> tuple[float, int, int]:
    """The size factor ``s`` whose mesh has about ``target`` cells, as ``(s, cells, meshings)``.

    ``count(s)`` meshes with the sizes scaled by ``s`` and returns its cell count; the last call
    is the mesh of the returned factor. Starts at ``s = 1`` (the given sizes: the cheap probe),
    steps by the power law cells ∝ s^-``exponent`` (calibrated), then by secants of log(cells)
    against log(s) through the last two meshes, until the count is within ``tolerance`` (relative)
    or after ``tries`` meshings (then the closest, meshed once more if it was not the last)."""
    trials: list[tuple[float, int]] = []
    s = 1.0
    for _ in range(tries):
        trials.append((s, count(s)))
        n = trials[-1][1]
        if abs(n / target - 1.0) <= tolerance:
            return s, n, len(trials)
        slope = exponent
        if len(trials) > 1 and trials[-2][1] != n and trials[-2][0] != s:
            slope = min(max(math.log(n / trials[-2][1]) / math.log(trials[-2][0] / s), 1.0), 4.0)
        s *= (n / target) ** (1.0 / slope)
    best = min(trials, key=lambda t: abs(math.log(t[1] / target)))
    if best is not trials[-1]:
        count(best[0])
    return best[0], best[1], len(trials) + (best is not trials[-1])


def radius_ratio(x):
    """Cell quality 3·r_in/r_circ of tetrahedra with vertex coordinates ``x`` (n, 4, 3) [m]:
    1 for the regular tetrahedron, 0 for a flat one (a sliver)."""
    import numpy as np

    a, b, c = (x[:, i] - x[:, 0] for i in (1, 2, 3))
    volume = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c))) / 6
    area = sum(np.linalg.norm(np.cross(x[:, j] - x[:, i], x[:, k] - x[:, i]), axis=1) / 2
               for i, j, k in ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)))
    length = lambda i, j: np.linalg.norm(x[:, i] - x[:, j], axis=1)
    p, q, r = length(0, 1) * length(2, 3), length(0, 2) * length(1, 3), length(0, 3) * length(1, 2)
    r_circ = np.sqrt(np.clip((p + q + r) * (p + q - r) * (p - q + r) * (-p + q + r), 0.0, None)) / (24 * volume)
    return 3 * (3 * volume / area) / r_circ


def build_column(comm, p):
    with Gmsh() as gmsh:
        if comm.rank == 0:
            gmsh.model.add("column")
            geo = gmsh.model.geo
            H, W = p["height"], p["width"]
            a, b, c, d = (geo.addPoint(0, 0, 0), geo.addPoint(W, 0, 0), geo.addPoint(W, H, 0),
                          geo.addPoint(0, H, 0))
            bottom, right, top, left = (geo.addLine(a, b), geo.addLine(b, c), geo.addLine(c, d),
                                        geo.addLine(d, a))
            surface = geo.addPlaneSurface([geo.addCurveLoop([bottom, right, top, left])])
            for line, n in ((bottom, p["cells_x"]), (top, p["cells_x"]), (left, p["cells_y"]),
                            (right, p["cells_y"])):
                geo.mesh.setTransfiniteCurve(line, n + 1)
            geo.mesh.setTransfiniteSurface(surface)
            geo.synchronize()
            for name, line in (("bottom", bottom), ("left", left), ("right", right), ("top", top)):
                r = COLUMN_REGIONS[name]
                gmsh.model.addPhysicalGroup(1, [line], r.tag, name=name)
            gmsh.model.addPhysicalGroup(2, [surface], 100, name="Column")
            gmsh.model.mesh.generate(2)
        return from_gmsh_model(gmsh.model, comm, gdim=2)


def file_regions(p, source):
    """The named regions of the ``path`` mesh, its structure and ``dim`` checked (no gmsh)."""
    regions = msh.regions(Path(p["path"]), source, "geometry.path")
    highest = max(r.dim for r in regions.values())
    if p["dim"] and p["dim"] != highest:
        raise ScenarioError(source, "geometry.dim", f"dim = {p['dim']} but the physical groups of "
                            f"{p['path']} are at most {highest}-dimensional; allowed: 0 (the mesh's) "
                            f"or {highest}")
    return regions


def open_msh(gmsh, comm, path: str, where: str) -> None:
    """gmsh reads ``path`` on rank 0; a file it cannot read (or one without nodes) is a
    ScenarioError naming it on every rank (collective over ``comm``)."""
    error = None
    if comm.rank == 0:
        try:
            gmsh.open(path)
            if not len(gmsh.model.mesh.getNodes()[0]):
                raise ValueError("no nodes")
        except Exception as e:          # gmsh raises bare Exceptions with its log line
            error = ScenarioError(path, where, f"gmsh cannot read this mesh: {e}")
    error = comm.bcast(error, root=0)
    if error is not None:
        raise error


def build_file(comm, p):
    gdim = p["dim"] or max(r.dim for r in file_regions(p, "geometry").values())
    with Gmsh() as gmsh:
        open_msh(gmsh, comm, p["path"], "geometry.path")
        return from_gmsh_model(gmsh.model, comm, gdim=gdim)


@hookimpl
def poroframe_register_geometries(register):
    register(GeometryType("column", "rectangle of height × width, structured triangles; edges "
                          "bottom, left, right, top; surface Column", COLUMN,
                          lambda p, source: COLUMN_REGIONS, build_column))
    register(GeometryType("file", "a gmsh .msh file (MSH 2.2 or 4.1) with physical names", FILE,
                          file_regions, build_file))
