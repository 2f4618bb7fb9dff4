"""Geometry kind ``phalanx``: the indented mid-phalanx of the middle finger (MODEL.md scenario B),
generated with gmsh or read from a published mesh.

Mesh size: three sizes (``size_probe``, ``size_inlet``, ``size_far`` [m]; optionally ``size_edge``
on the probe's rim), all scaled by one factor chosen either by ``refinement = k`` (sizes / 2^(k/3):
about 2^k times the cells, × 1.7 per level at the default sizes growing to × 1.97 near 250k cells;
benchmarks/results/mesh_ladder.md) or by ``target_cells = N`` (a secant search on the gmsh cell
count, within ±10 %: 2–3 meshings, the first at the given sizes); without either the given sizes,
unscaled (the mesh of a scenario without these keys is the one it always was). ``algorithm =
"hxt"`` avoids the slivers gmsh's default mesher leaves across the 0.5 mm LDF layer at some sizes.
The build reports the sizes used (the geometry's ``facts``; run.json ``mesh``)."""

from __future__ import annotations

import logging
import math
from pathlib import Path
from types import MappingProxyType

from poroframe.errors import ScenarioError
from poroframe.core import msh
from poroframe.core.geometry import Geometry, GeometryType, Region
from poroframe.fem import from_gmsh_model
from poroframe.core.hookspecs import hookimpl
from poroframe.core.parameter import Parameter

from poroframe_builtins.geometry import (Gmsh, open_msh, refinement_factor, search_factor,
                                         with_facts)

log = logging.getLogger("poroframe")

MM = 1e-3
Y0 = 20 * MM
REGIONS = MappingProxyType({
    "Symmetry Bottom": Region("Symmetry Bottom", 2, 1), "Symmetry": Region("Symmetry", 2, 2),
    "Load_LDF": Region("Load_LDF", 2, 3), "top": Region("top", 2, 4), "left": Region("left", 2, 5),
    "right": Region("right", 2, 6), "bone": Region("bone", 2, 7), "up_cyl": Region("up_cyl", 2, 8),
    "Tissue": Region("Tissue", 3, 1), "LDF": Region("LDF", 3, 2)})

PARAMETERS = (
    Parameter("size_probe", "m", 0.5 * MM, "element size near the probe", float, 1e-5, 1e-2),
    Parameter("size_inlet", "m", 1.0 * MM, "element size near the inlet face z = 0", float, 1e-5, 1e-2),
    Parameter("size_far", "m", 1.5 * MM, "element size elsewhere", float, 1e-5, 1e-2),
    Parameter("refine_distance", "m", 1.5 * MM, "distance from the probe over which the size grows "
              "from size_probe to size_far", float, 0.0, 1e-1),
    Parameter("size_edge", "m", 0.0, "element size at the rim of the probe (the edge of the loaded half "
              "disk, where the load jumps), growing to size_far over refine_distance; 0: no extra "
              "refinement there (size_probe)", float, 0.0, 1e-2),
    Parameter("refinement", "-", 0, "refinement level k: the element sizes divided by 2^(k/3), about "
              "2^k times the cells; 0: the given sizes; not with target_cells", int, -3, 10),
    Parameter("target_cells", "-", 0, "about this many tetrahedra (within ±10 %): the element sizes "
              "scaled by the factor a secant search on the gmsh cell count finds; 0: not used "
              "(otherwise at least 500); not with refinement", int, 0, 5_000_000),
    Parameter("algorithm", "-", "delaunay", "gmsh's 3-D mesher: 'delaunay' (gmsh's default) or 'hxt' "
              "(no slivers in the thin LDF layer, about 10 % fewer cells; benchmarks/results/mesh_ladder.md)",
              str, choices=("delaunay", "hxt")),
    Parameter("mesh_file", "-", "", "read this gmsh .msh (e.g. the published phalanx_refined.msh) "
              "instead of generating; empty: generate", Path),
)
MIN_TARGET = 500
ALGORITHM_3D = MappingProxyType({"delaunay": 1, "hxt": 10})     # gmsh's Mesh.Algorithm3D
TOLERANCE = 0.10     # relative: target_cells is met within it (or the closest of TRIES meshings)
TRIES = 5
EXPONENT = 2.7       # cells ∝ factor^-EXPONENT between the default sizes and ~250k cells (calibrated)


def check_size_request(p, source) -> None:
    """At most one of ``refinement`` and ``target_cells``, only for a generated mesh (``p`` may
    hold only some keys: the others at their defaults)."""
    level, target = p.get("refinement", 0), p.get("target_cells", 0)
    if 0 < p.get("size_edge", 0.0) < 1e-5:
        raise ScenarioError(source, "geometry.size_edge", f"value {p['size_edge']!r} is out of range; "
                            "allowed: 0 (no rim refinement) or a float in [1e-05, 0.01] [m]")
    if 0 < target < MIN_TARGET:
        raise ScenarioError(source, "geometry.target_cells", f"value {target} is out of range; allowed: "
                            f"0 (not used) or an int in [{MIN_TARGET}, 5000000]")
    if level and target:
        raise ScenarioError(source, "geometry.target_cells", f"given with refinement = {level}; allowed: "
                            "one of refinement (a level) and target_cells (a cell count), not both")
    if p["mesh_file"] and (level or target):
        key = "refinement" if level else "target_cells"
        raise ScenarioError(source, f"geometry.{key}", "applies to a generated mesh but mesh_file is set; "
                            f"allowed: leave {key} out (or 0) with mesh_file")


def regions(p, source):
    check_size_request(p, source)
    if not p["mesh_file"]:
        return REGIONS
    found = msh.regions(Path(p["mesh_file"]), source, "geometry.mesh_file")
    missing = sorted(set(REGIONS) - set(found))
    if missing:
        raise ScenarioError(source, "geometry.mesh_file", f"{p['mesh_file']} lacks the phalanx regions "
                                                          f"{', '.join(missing)}")
    return found


def _classify(gmsh, dim, tag):
    """Name of a boundary face from its bounding box and centre of mass."""
    xmin, ymin, zmin, xmax, ymax, zmax = gmsh.model.getBoundingBox(dim, tag)
    cx, cy, cz = gmsh.model.occ.getCenterOfMass(dim, tag)
    eps = 1e-6                            # m; OCC bounding boxes are padded by ~1e-7 m
    top = Y0 + 7.5 * MM
    if abs(ymax - Y0) < eps and abs(ymin - Y0) < eps:
        return "Symmetry Bottom"
    if abs(xmax) < eps:
        return "Symmetry"
    if abs(zmax) < eps:
        return "left"
    if abs(zmin - 12 * MM) < eps:
        return "right"
    if abs(ymin - top) < eps and abs(ymax - top) < eps:
        return "Load_LDF" if xmax <= 2 * MM + eps and zmin >= 4 * MM - eps and zmax <= 8 * MM + eps else "top"
    if xmax <= 3.5 * MM + eps and ymax <= Y0 + 3.5 * MM + eps:
        return "bone"
    if ymax <= top - 0.5 * MM + eps and ymin >= top - 0.5 * MM - eps:
        return None                      # bottom of Ω_LDF: interior
    if math.hypot(cx, cz - 6 * MM) < 2 * MM + eps and ymin >= top - 0.5 * MM - eps:
        return None                      # side of Ω_LDF: interior
    return "up_cyl"


def _threshold(field, surfaces, size_min, size_max, dist_min, dist_max) -> int:
    """A gmsh size field: size_min within dist_min of ``surfaces``, growing to size_max at dist_max."""
    distance = field.add("Distance")
    field.setNumbers(distance, "SurfacesList", surfaces)
    threshold = field.add("Threshold")
    field.setNumber(threshold, "InField", distance)
    for key, value in (("SizeMin", size_min), ("SizeMax", size_max), ("DistMin", dist_min),
                       ("DistMax", dist_max)):
        field.setNumber(threshold, key, value)
    return threshold


def sizes(p, factor: float) -> dict[str, float]:
    """The element sizes [m] scaled by ``factor`` (unchanged at 1.0); ``size_edge`` only if set."""
    keys = ("size_probe", "size_inlet", "size_far") + (("size_edge",) if p["size_edge"] else ())
    return {key: p[key] * factor for key in keys}


def _rim(gmsh, faces) -> list[int]:
    """The curves bounding the probe face off the symmetry plane x = 0: its rim."""
    curves = gmsh.model.getBoundary([(2, t) for t in faces["Load_LDF"]], combined=True, oriented=False)
    return [tag for _, tag in curves if gmsh.model.getBoundingBox(1, tag)[3] > 1e-6]


def _rim_size(field, curves, size_edge, size_far, distance_max) -> int:
    """size_edge on the probe's rim, growing linearly to size_far at ``distance_max`` from it."""
    distance = field.add("Distance")
    field.setNumbers(distance, "CurvesList", curves)
    field.setNumber(distance, "Sampling", max(20, math.ceil(2 * math.pi * 2 * MM / size_edge)))
    threshold = field.add("Threshold")
    field.setNumber(threshold, "InField", distance)
    for key, value in (("SizeMin", size_edge), ("SizeMax", size_far), ("DistMin", 0.0),
                       ("DistMax", distance_max)):
        field.setNumber(threshold, key, value)
    return threshold


def _mesh_sizes(gmsh, faces, p, factor: float) -> None:
    """Fine near the probe, medium near the inlet, coarse elsewhere (sizes × ``factor``)."""
    field = gmsh.model.mesh.field
    h = sizes(p, factor)
    probe_size = _threshold(field, faces["Load_LDF"], h["size_probe"], h["size_far"],
                            0.5 * MM, 0.5 * MM + p["refine_distance"])
    inlet_size = _threshold(field, faces["left"], h["size_inlet"], h["size_far"], 0.5 * MM, 2 * MM)
    fields = [probe_size, inlet_size]
    if "size_edge" in h:
        fields.append(_rim_size(field, _rim(gmsh, faces), h["size_edge"], h["size_far"],
                                max(p["refine_distance"], 0.5 * MM)))
    smallest = field.add("Min")
    field.setNumbers(smallest, "FieldsList", fields)
    field.setAsBackgroundMesh(smallest)
    for option in ("Mesh.MeshSizeExtendFromBoundary", "Mesh.MeshSizeFromPoints",
                   "Mesh.MeshSizeFromCurvature"):
        gmsh.option.setNumber(option, 0)
    gmsh.option.setNumber("Mesh.Algorithm3D", ALGORITHM_3D[p["algorithm"]])   # set: gmsh may be shared


def _generate(gmsh, p, factor: float = 1.0) -> None:
    """The gmsh model of a quarter of the soft tissue of the mid-phalanx, meshed (rank 0); with
    ``mesh_file``, one of the published meshes is read instead (one line in a scenario).

    Cross-section (x–y, lengths in m): x ≥ 0 (symmetry plane), y ≥ y0 (plane through the bone axis);
    flat skin at y = y0 + 7.5 mm for 0 ≤ x ≤ 2.25 mm, then the circle of centre (−5.97, 13.75) mm and
    radius 16.02 mm down to y0 at x = 8.78 mm; the bone is the cylinder of radius 3.5 mm about
    (0, y0). Extruded along z ∈ [0, 12 mm] (the blood-flow direction). Probe: the half disk of radius
    2 mm centred at (x = 0, z = 6 mm) on the flat top; Ω_LDF: the tissue under it to a depth of 0.5 mm.

    Regions (as in ``phalanx_refined.msh``): faces ``Symmetry Bottom`` 1 (y = y0), ``Symmetry`` 2
    (x = 0), ``Load_LDF`` 3 (probe), ``top`` 4 (rest of the flat top), ``left`` 5 (z = 0), ``right`` 6
    (z = 12 mm), ``bone`` 7, ``up_cyl`` 8 (curved skin); volumes ``Tissue`` 1, ``LDF`` 2.
    Mesh size: ``size_probe`` within ``refine_distance`` of the probe, ``size_inlet`` near the inlet
    face z = 0, ``size_far`` elsewhere; with ``size_edge``, that size on the probe's rim growing to
    ``size_far`` over ``refine_distance``; each × ``factor``; meshed by ``algorithm``.
    """
    gmsh.model.add("phalanx")
    occ = gmsh.model.occ
    top = Y0 + 7.5 * MM
    cx, cy = -5.97 * MM, 13.75 * MM
    radius = math.hypot(2.25 * MM - cx, top - cy)   # 16.02 mm, through the flat top's end
    x_end = cx + math.sqrt(radius**2 - (Y0 - cy) ** 2)              # 8.78 mm
    pts = [occ.addPoint(0, Y0 + 3.5 * MM, 0), occ.addPoint(0, top, 0),
           occ.addPoint(2.25 * MM, top, 0), occ.addPoint(x_end, Y0, 0),
           occ.addPoint(3.5 * MM, Y0, 0)]
    centre_skin, centre_bone = occ.addPoint(cx, cy, 0), occ.addPoint(0, Y0, 0)
    curves = [occ.addLine(pts[0], pts[1]), occ.addLine(pts[1], pts[2]),
              occ.addCircleArc(pts[2], centre_skin, pts[3]), occ.addLine(pts[3], pts[4]),
              occ.addCircleArc(pts[4], centre_bone, pts[0])]
    face = occ.addPlaneSurface([occ.addCurveLoop(curves)])
    tissue = occ.extrude([(2, face)], 0, 0, 12 * MM)
    volume = [e for e in tissue if e[0] == 3][0]
    probe = occ.addCylinder(0, top - 0.5 * MM, 6 * MM, 0, 0.5 * MM, 0, 2 * MM)
    out, _ = occ.fragment([volume], [(3, probe)])
    occ.synchronize()
    ldf, rest = [], []
    for dim, tag in out:
        x, y, z = occ.getCenterOfMass(dim, tag)
        if x < 0:
            occ.remove([(dim, tag)], recursive=True)
        elif y > top - 0.5 * MM and math.hypot(x, z - 6 * MM) < 2 * MM:
            ldf.append(tag)
        else:
            rest.append(tag)
    occ.synchronize()
    faces: dict[str, list[int]] = {}
    for dim, tag in gmsh.model.getBoundary([(3, t) for t in ldf + rest], combined=True, oriented=False):
        name = _classify(gmsh, dim, tag)
        if name:
            faces.setdefault(name, []).append(tag)
    for name, tags in faces.items():
        gmsh.model.addPhysicalGroup(2, tags, REGIONS[name].tag, name=name)
    gmsh.model.addPhysicalGroup(3, rest, 1, name="Tissue")
    gmsh.model.addPhysicalGroup(3, ldf, 2, name="LDF")
    _mesh_sizes(gmsh, faces, p, factor)
    gmsh.model.mesh.generate(3)


def _cells(gmsh) -> int:
    return sum(len(tags) for tags in gmsh.model.mesh.getElements(3)[1])


def _meshed(gmsh, p) -> dict:
    """Generate the mesh the parameters ask for (rank 0); its facts: the factor and sizes used."""
    factor, meshings = refinement_factor(p["refinement"]), 1
    if p["target_cells"]:
        def count(s: float) -> int:
            gmsh.clear()
            _generate(gmsh, p, s)
            return _cells(gmsh)

        factor, cells, meshings = search_factor(count, p["target_cells"], EXPONENT, TOLERANCE, TRIES)
        if abs(cells / p["target_cells"] - 1) > TOLERANCE:
            log.warning("geometry.target_cells = %d: %d cells after %d meshings (size factor %.4g)",
                        p["target_cells"], cells, meshings, factor)
    else:
        _generate(gmsh, p, factor)
    return dict(sizes(p, factor), size_factor=factor, refinement=p["refinement"],
                target_cells=p["target_cells"], algorithm=p["algorithm"], meshings=meshings)


def build(comm, p) -> Geometry:
    """The phalanx mesh: ``mesh_file`` read, or generated (see :func:`_generate`) at the size
    factor of ``refinement`` or ``target_cells``; its facts (sizes used) attached."""
    check_size_request(p, "geometry")
    with Gmsh() as gmsh:
        if p["mesh_file"]:
            open_msh(gmsh, comm, p["mesh_file"], "geometry.mesh_file")
            facts = {"mesh_file": str(p["mesh_file"])}
        else:
            facts = comm.bcast(_meshed(gmsh, p) if comm.rank == 0 else None, root=0)
        return with_facts(from_gmsh_model(gmsh.model, comm, gdim=3), facts)


@hookimpl
def poroframe_register_geometries(register):
    register(GeometryType("phalanx", "quarter of the mid-phalanx soft tissue with the LDF probe "
                          "(generated, or a published mesh through mesh_file)", PARAMETERS, regions, build))
