"""Geometry kind ``phalanx``: the indented mid-phalanx of the middle finger (MODEL.md scenario B),
generated with gmsh or read from a published mesh."""

from __future__ import annotations

import math
from pathlib import Path
from types import MappingProxyType

from poroframe.errors import ScenarioError
from poroframe.core import msh
from poroframe.core.geometry import GeometryType, Region
from poroframe.fem import from_gmsh_model
from poroframe.core.hookspecs import hookimpl
from poroframe.core.parameter import Parameter

from poroframe_builtins.geometry import Gmsh, open_msh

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
    Parameter("mesh_file", "-", "", "read this gmsh .msh (e.g. the published phalanx_refined.msh) "
              "instead of generating; empty: generate", Path),
)


def regions(p, source):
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


def _mesh_sizes(gmsh, faces, p) -> None:
    """Fine near the probe, medium near the inlet, coarse elsewhere."""
    field = gmsh.model.mesh.field
    probe_size = _threshold(field, faces["Load_LDF"], p["size_probe"], p["size_far"],
                            0.5 * MM, 0.5 * MM + p["refine_distance"])
    inlet_size = _threshold(field, faces["left"], p["size_inlet"], p["size_far"], 0.5 * MM, 2 * MM)
    both = field.add("Min")
    field.setNumbers(both, "FieldsList", [probe_size, inlet_size])
    field.setAsBackgroundMesh(both)
    for option in ("Mesh.MeshSizeExtendFromBoundary", "Mesh.MeshSizeFromPoints",
                   "Mesh.MeshSizeFromCurvature"):
        gmsh.option.setNumber(option, 0)


def _generate(gmsh, p) -> None:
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
    face z = 0, ``size_far`` elsewhere.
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
    _mesh_sizes(gmsh, faces, p)
    gmsh.model.mesh.generate(3)


def build(comm, p):
    """The phalanx mesh: ``mesh_file`` read, or generated (see :func:`_generate`)."""
    with Gmsh() as gmsh:
        if p["mesh_file"]:
            open_msh(gmsh, comm, p["mesh_file"], "geometry.mesh_file")
        elif comm.rank == 0:
            _generate(gmsh, p)
        return from_gmsh_model(gmsh.model, comm, gdim=3)


@hookimpl
def poroframe_register_geometries(register):
    register(GeometryType("phalanx", "quarter of the mid-phalanx soft tissue with the LDF probe "
                          "(generated, or a published mesh through mesh_file)", PARAMETERS, regions, build))
